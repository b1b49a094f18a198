"""The compact memory index I_t: what the executive reads at every decision.

Per entity, as the authors keep it: its ref, its floor, the refs it is tied to (an
edge's endpoints, a node's landmarks, a landmark's category and the places it was
detected from), its knowledge and its retrievable fields with counts and record
references (the ids the retrieval tool renders). The current node's own views are
marked as already provided. Geometry comes back only through retrieval (trajectories,
the cumulative BEV, images).

With `geometry` (the `index_geometry` option, off by default) each summary also gives
metric geometry: positions world (x, z) metres, headings world yaws in degrees, edge
lengths in metres, distances and bearings from the current node (bearing 0 = its front,
positive = to the left).
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from itertools import groupby

from navprobe.core.geometry import heading_to, wrap_angle
from navprobe.core.observation import DIRECTIONS
from navprobe.memory.evidence_records import (
    fmt_deg,
    fmt_xz,
    ground_distance,
    key_frames,
    path_length,
    path_points,
)
from navprobe.memory.graph import (
    EntityKind,
    EpisodicGraph,
    Landmark,
    PlaceNode,
    TransitionEdge,
)
from navprobe.memory.knowledge import EntityKnowledge, KnowledgeItem
from navprobe.memory.view_projection import best_path_view

FIELDS: dict[EntityKind, tuple[str, ...]] = {
    "node": ("rgb", "landmarks"),
    "edge": ("rgb", "trajectory", "movement_rgb"),
    "landmark": ("rgb",),
}
Knowledge = tuple[KnowledgeItem, ...]
SECTIONS: dict[EntityKind, str] = {"node": "Places", "edge": "Transitions", "landmark": "Landmarks"}


@dataclass(frozen=True)
class ContextSize:
    """Size of a model context: text characters, attached images and their pixels."""

    chars: int
    images: int
    pixels: int = 0


@dataclass(frozen=True)
class FieldInfo:
    """A retrievable field: image count and unit, the record ids it renders, a short
    detail, and whether it is already in the model's context."""

    name: str
    count: int
    unit: str
    records: tuple[str, ...] = ()
    detail: str = ""
    provided: bool = False

    def text(self) -> str:
        unit = self.unit if self.count == 1 or self.unit == "BEV" else f"{self.unit}s"
        amount = unit if self.unit == "BEV" else f"{self.count} {unit}"
        extra = [f": {self.detail}" if self.detail else "", ", already provided" * self.provided]
        return f"{self.name} ({amount}{''.join(extra)})"


@dataclass(frozen=True)
class IndexEntry:
    """One entity of the index; `missing` names each unavailable field with the reason.

    Beside its text (`summary`, knowledge, fields) the entry holds, as data, what that
    text shows: the `floor`; the refs it is tied to (an edge's `source`, `target` and
    `relation`; a node's `landmarks`; a landmark's `category` and the `nodes` it was
    detected from); `count` (a landmark's detections, an edge's traversals); `current`
    for the node the index is taken at. `position` (world x, y, z) and `heading`
    (radians) only when the index shows geometry."""

    ref: str
    kind: EntityKind
    summary: str
    knowledge: Knowledge
    fields: dict[str, FieldInfo]
    missing: dict[str, str] = field(default_factory=dict)
    floor: int = 0
    source: str | None = None
    target: str | None = None
    relation: str | None = None
    landmarks: tuple[str, ...] = ()
    category: str | None = None
    nodes: tuple[str, ...] = ()
    count: int = 1
    current: bool = False
    position: tuple[float, float, float] | None = None
    heading: float | None = None

    def text(self) -> str:
        lines = [self.summary]
        lines += [f"  [{k.knowledge_id}] {k.content}" for k in self.knowledge]
        fields = ", ".join(f.text() for f in self.fields.values()) or "none"
        return "\n".join([*lines, f"  fields: {fields}"])

    def retrievable(self) -> list[str]:
        """Fields that can be requested (available and not already provided)."""
        return [f.name for f in self.fields.values() if not f.provided]


@dataclass(frozen=True)
class MemoryIndex:
    """The index at one decision, taken at `current_node` (None before the first place)."""

    entries: dict[str, IndexEntry]
    current_node: str | None
    geometry: bool = False

    def text(self) -> str:
        """The deterministic index text, entities grouped by type in creation order."""
        here = self.current_node or "the start"
        units = (f" (positions (x, z) m; headings world yaw deg; distance/bearing from "
                 f"{here}, bearing + = left)") if self.geometry else ""  # fmt: skip
        lines = [f"Memory index at {here}{units}"]
        for kind, title in SECTIONS.items():
            entries = [e for e in self.entries.values() if e.kind == kind]
            if entries:
                lines += [f"{title}:", *(e.text() for e in entries)]
        return "\n".join(lines)

    def size(self) -> ContextSize:
        """The index is text only: its characters, no images."""
        return ContextSize(len(self.text()), 0)

    def retrievable(self) -> bool:
        """Whether any entity has a field left to retrieve."""
        return any(e.retrievable() for e in self.entries.values())


def build_index(
    graph: EpisodicGraph,
    knowledge: EntityKnowledge,
    current_node: str | None,
    key_frame_m: float = 0.8,
    key_frame_deg: float = 45.0,
    geometry: bool = False,
) -> MemoryIndex:
    """The index of every entity; move key frames are >= `key_frame_m` metres or
    >= `key_frame_deg` degrees apart; `geometry` adds metric geometry to the summaries."""
    here = graph.nodes[current_node] if current_node is not None else None
    entries = {}
    for ref, node in graph.nodes.items():
        entries[ref] = _node_entry(node, here, knowledge.items(ref), geometry)
    for ref, edge in graph.edges.items():
        keys = (key_frame_m, math.radians(key_frame_deg))
        entries[ref] = _edge_entry(graph, edge, knowledge.items(ref), keys, geometry)
    for ref, lm in graph.landmarks.items():
        entries[ref] = _landmark_entry(graph, lm, here, knowledge.items(ref), geometry)
    return MemoryIndex(entries, current_node, geometry)


def ref_ranges(refs: Iterable[str]) -> str:
    """Refs as runs per prefix, prefixes in first-seen order: `n0-n7, e0-e6, landmark_2`."""
    groups: dict[str, set[int]] = {}
    for ref in refs:
        prefix, number = re.fullmatch(r"(.*?)(\d+)", ref).groups()
        groups.setdefault(prefix, set()).add(int(number))
    runs = []
    for prefix, numbers in groups.items():
        for _, run in groupby(enumerate(sorted(numbers)), key=lambda kv: kv[1] - kv[0]):
            values = [v for _, v in run]
            tail = f"-{prefix}{values[-1]}" if len(values) > 1 else ""
            runs.append(f"{prefix}{values[0]}{tail}")
    return ", ".join(runs) or "none"


def _where(position, here: PlaceNode | None) -> str:
    """Distance (metres) and bearing (degrees, + left) of a world point from `here`."""
    if here is None:
        return ""
    if here.pose.position == tuple(position):
        return ", here"
    bearing = wrap_angle(heading_to(here.pose.xyz, position) - here.pose.yaw)
    dist = ground_distance(position, here.pose.position)
    return f", {dist:.1f} m at {fmt_deg(bearing)} deg"


def _node_entry(node: PlaceNode, here: PlaceNode | None, know: Knowledge,
                geometry: bool) -> IndexEntry:  # fmt: skip
    current = here is not None and here.node_id == node.node_id
    summary = f"{node.node_id}{' (current)' * current}: floor {node.floor}"
    if geometry:
        summary += (f", at {fmt_xz(node.pose.position)}, heading {fmt_deg(node.pose.yaw)}"
                    f"{'' if current else _where(node.pose.position, here)}")  # fmt: skip
    fields = {"rgb": FieldInfo("rgb", len(node.obs_ids), "view", node.obs_ids, provided=current)}
    missing = {}
    views = sorted({d.view for d in node.detections})
    if views:
        lms = ref_ranges({d.landmark_id for d in node.detections})
        obs = tuple(node.obs_ids[v] for v in views)
        fields["landmarks"] = FieldInfo("landmarks", len(views), "view", obs, lms)
    else:
        missing["landmarks"] = f"no landmark was detected at {node.node_id}"
    lms = tuple(dict.fromkeys(d.landmark_id for d in node.detections))
    geo = {"position": tuple(node.pose.position), "heading": node.pose.yaw} if geometry else {}
    return IndexEntry(node.node_id, "node", summary, know, fields, missing, floor=node.floor,
                      landmarks=lms, current=current, **geo)  # fmt: skip


def _edge_entry(graph: EpisodicGraph, edge: TransitionEdge, know: Knowledge,
                keys: tuple[float, float], geometry: bool) -> IndexEntry:  # fmt: skip
    """`keys`: the key-frame spacing, metres and radians."""
    a, b = edge.path[0], edge.path[-1]
    floor = graph.nodes[edge.source].floor
    summary = f"{edge.edge_id}: {edge.source}->{edge.target} {edge.relation}, floor {floor}"
    if geometry:
        summary += (f", {path_length(edge):.1f} m, heading {fmt_deg(a.yaw)} -> "
                    f"{fmt_deg(b.yaw)}")  # fmt: skip
    summary += f", traversed {edge.traversals}x" if edge.traversals > 1 else ""
    ties = {"floor": floor, "source": edge.source, "target": edge.target,
            "relation": edge.relation, "count": edge.traversals}  # fmt: skip
    fields, missing = {}, {}
    if len(path_points(edge)) < 2:
        missing["rgb"] = missing["trajectory"] = f"{edge.edge_id} did not change position"
    else:
        view, seen = best_path_view(graph, edge)
        if seen:
            obs = (graph.nodes[edge.source].obs_ids[view],)
            detail = f"{edge.source} {DIRECTIONS[view]}, {seen} path points"
            fields["rgb"] = FieldInfo("rgb", 1, "view", obs, detail)
        else:
            missing["rgb"] = f"the path is outside every view of {edge.source}"
        fields["trajectory"] = FieldInfo("trajectory", 1, "BEV")
    poses = [graph.store.frame_pose(f) for f in edge.frame_ids]
    frames = tuple(edge.frame_ids[i] for i in key_frames(poses, *keys))
    if frames:
        fields["movement_rgb"] = FieldInfo("movement_rgb", len(frames), "key frame", frames)
    else:
        missing["movement_rgb"] = f"no frames were recorded on {edge.edge_id}"
    return IndexEntry(edge.edge_id, "edge", summary, know, fields, missing, **ties)


def _landmark_entry(graph: EpisodicGraph, lm: Landmark, here: PlaceNode | None,
                    know: Knowledge, geometry: bool) -> IndexEntry:  # fmt: skip
    where = f" at {fmt_xz(lm.position)}{_where(lm.position, here)}" if geometry else ""
    floor = graph.nodes[lm.nodes[0]].floor
    summary = (f"{lm.landmark_id}: {lm.category}{where}, floor {floor}, detected "
               f"{lm.count}x from {', '.join(lm.nodes)}")  # fmt: skip
    obs = tuple(s.obs_id for s in lm.sightings)
    fields = {"rgb": FieldInfo("rgb", len(obs), "frame", obs)}
    geo = {"position": tuple(lm.position)} if geometry else {}
    ties = {"floor": floor, "category": lm.category, "nodes": tuple(lm.nodes), "count": lm.count}
    return IndexEntry(lm.landmark_id, "landmark", summary, know, fields, **ties, **geo)
