"""What the scripted reasoner knows at one call: memory as its context shows it.

Built only from a context's structured twins (reasoning/contexts.py), never from the
agent's graph: the index entries (refs, floors, tied refs, counts, knowledge; positions
when the index shows geometry), the knowledge consolidated earlier (`facts`: the scripted
EKM's own sentences, read back), the current views (the robot's pose, the detections
and their world points), the retrieved records and what each retrieved image shows,
the cumulative BEV of the entities inspected in this decision, a shown BEV and the
visited-places list. Whatever geometry is not among them is unknown: asking for it
(`position`, `path`) notes a need, the retrieval request that would answer it.

World frame: Habitat's (y up, metres); yaws radians.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from navprobe.core.geometry import Pose, heading_to
from navprobe.mapping.overlays import BevTwin
from navprobe.memory.evidence_images import EvidenceImage
from navprobe.memory.evidence_records import (
    EdgeRecord,
    KeyFramesRecord,
    LandmarkRecord,
    NodeDetectionsRecord,
    NodeRecord,
    Record,
    ground_distance,
)
from navprobe.memory.index import MemoryIndex
from navprobe.reasoning.contexts import PlaceMark, PlaceViews

Vec3 = tuple[float, float, float]
Need = tuple[str, tuple[str, ...]]  # (ref, fields in order of preference)
EDGE_PATH_FIELDS = ("trajectory", "movement_rgb", "rgb")

# the scripted EKM's facts (reasoning/scripted/ekm.py), read back from the index
POSITION_KEY = "position (x, z) m:"
_XZ = r"\((-?\d+(?:\.\d+)?), (-?\d+(?:\.\d+)?)\)"
_POSITION = re.compile(rf"^{re.escape(POSITION_KEY)} {_XZ}")
_MOVE = re.compile(
    rf"^move (n\d+)->(n\d+): .*?\(([+-]?\d+) deg from \1's heading\), (\d+(?:\.\d+)?) m, "
    rf"from {_XZ} to {_XZ}"
)


@dataclass(frozen=True)
class Seen:
    """A detection made at a place: the landmark ref, the view index and the score."""

    landmark_id: str
    view: int
    score: float


@dataclass
class KnownNode:
    """A visited place: floor, base position and heading when shown, detections when
    shown (the current views, a retrieved record)."""

    node_id: str
    floor: int = 0
    position: Vec3 | None = None
    heading: float | None = None
    detections: tuple[Seen, ...] = ()
    landmarks: tuple[str, ...] = ()  # tied refs of the index

    @property
    def pose(self) -> Pose | None:
        if self.position is None:
            return None
        return Pose(self.position, self.heading if self.heading is not None else 0.0)


@dataclass
class KnownEdge:
    """A move: its places and relation; its path (poses) when shown; `turn_deg` and
    `length` when a consolidated fact states them."""

    edge_id: str
    source: str
    target: str
    relation: str = "move"
    path: tuple[Pose, ...] | None = None
    length: float | None = None
    turn_deg: float | None = None
    start_yaw: float | None = None  # the source's heading, from the move's record


@dataclass
class KnownLandmark:
    """A landmark: class, detections, the places it was seen from; its mean position
    and kept sightings ((node, view, score)) when shown; `estimate` is a position read
    from a current view's depth (one detection, not the mean). `where` it is: what the
    current views show first (a fresh sighting, as every role sees it), else the mean."""

    landmark_id: str
    category: str
    count: int = 1
    nodes: tuple[str, ...] = ()
    frames: int = 0  # kept sightings (the index's rgb frames)
    position: Vec3 | None = None
    estimate: Vec3 | None = None
    sightings: tuple[tuple[str, int, float], ...] | None = None

    @property
    def where(self) -> Vec3 | None:
        return self.estimate if self.estimate is not None else self.position


@dataclass
class Known:
    """Nodes, edges and landmarks in creation order, as far as they are shown; `needs`
    collects the retrievals that would show what was asked for and is unknown."""

    nodes: dict[str, KnownNode] = field(default_factory=dict)
    edges: dict[str, KnownEdge] = field(default_factory=dict)
    landmarks: dict[str, KnownLandmark] = field(default_factory=dict)
    trail_points: tuple[Vec3, ...] = ()  # a shown BEV's trail of poses
    needs: dict[str, tuple[str, ...]] = field(default_factory=dict)
    retrieved: frozenset[str] = frozenset()  # refs whose records are shown now
    consolidated: set[str] = field(default_factory=set)  # refs whose facts the index holds

    # -- look-ups that note needs -------------------------------------------------------------
    def need(self, ref: str, fields: tuple[str, ...]) -> None:
        self.needs.setdefault(ref, fields)

    def position(self, ref: str, ask: bool = True) -> Vec3 | None:
        """A landmark's position (`KnownLandmark.where`); unknown: None, and (with
        `ask`) the need for its record."""
        lm = self.landmarks.get(ref)
        if lm is None:
            return None
        if lm.where is None and ask:
            self.need(ref, ("rgb",))
        return lm.where

    def path(self, ref: str, ask: bool = True) -> tuple[Pose, ...] | None:
        """An edge's poses; unknown: None, and (with `ask`) the need for its trajectory."""
        edge = self.edges[ref]
        if edge.path is None:
            ends = [self.nodes[n].pose for n in (edge.source, edge.target)]
            if all(p is not None for p in ends) and edge.length is not None:
                return _straight(ends[0], ends[1])  # the consolidated move: its two ends
            if ask:
                self.need(ref, EDGE_PATH_FIELDS)
            return None
        return edge.path

    def order(self, node_id: str) -> int:
        return list(self.nodes).index(node_id)


# -- building ---------------------------------------------------------------------------------
def from_index(index: MemoryIndex) -> Known:
    """The refs, ties, counts and consolidated facts of the index."""
    k = Known()
    for e in index.entries.values():
        if e.kind == "node":
            k.nodes[e.ref] = KnownNode(e.ref, e.floor, e.position, e.heading,
                                       landmarks=e.landmarks)  # fmt: skip
        elif e.kind == "edge":
            k.edges[e.ref] = KnownEdge(e.ref, e.source, e.target, e.relation or "move")
        else:
            frames = e.fields["rgb"].count if "rgb" in e.fields else 0
            k.landmarks[e.ref] = KnownLandmark(e.ref, e.category or "", e.count, e.nodes,
                                               frames, e.position)  # fmt: skip
    for e in index.entries.values():
        for item in e.knowledge:
            _read_fact(k, e.ref, item.content)
    return k


def _read_fact(k: Known, ref: str, content: str) -> None:
    if ref in k.landmarks and (m := _POSITION.match(content)):
        k.consolidated.add(ref)
        lm = k.landmarks[ref]
        if lm.position is None:
            y = lm.estimate[1] if lm.estimate is not None else 0.0
            lm.position = (float(m[1]), y, float(m[2]))
    elif ref in k.edges and (m := _MOVE.match(content)):
        k.consolidated.add(ref)
        edge = k.edges[ref]
        edge.turn_deg, edge.length = float(m[3]), float(m[4])
        ends = []
        for node, x, z in ((m[1], m[5], m[6]), (m[2], m[7], m[8])):
            ends.append((float(x), 0.0, float(z)))
            if node in k.nodes and k.nodes[node].position is None:
                k.nodes[node].position = ends[-1]
        if ground_distance(*ends) >= 0.3:  # the source's heading: travel minus the turn
            edge.start_yaw = heading_to(ends[0], ends[1]) - math.radians(edge.turn_deg)


def add_views(k: Known, views: PlaceViews) -> None:
    """The current views: the robot's pose at the place, its detections and their world
    points (a landmark without a known mean position gets the view's estimate)."""
    node = k.nodes.setdefault(views.node_id, KnownNode(views.node_id, views.floor))
    node.position, node.heading = views.pose.position, views.pose.yaw
    node.floor = views.floor
    node.detections = tuple(Seen(o.ref, o.view, o.score) for o in views.objects)
    points: dict[str, list[Vec3]] = {}
    for o in views.objects:
        lm = k.landmarks.setdefault(o.ref, KnownLandmark(o.ref, o.category, nodes=(views.node_id,)))
        points.setdefault(o.ref, []).append(o.position)
        if lm.category == "":
            lm.category = o.category
    for ref, pts in points.items():
        mean = [float(sum(p[i] for p in pts) / len(pts)) for i in range(3)]
        k.landmarks[ref].estimate = (mean[0], mean[1], mean[2])
    for ref, _, p in views.marks:
        if ref in k.nodes and k.nodes[ref].position is None:
            k.nodes[ref].position = p


def add_places(k: Known, places: Sequence[PlaceMark]) -> None:
    """The visited-places list: every place's floor and position."""
    for p in places:
        node = k.nodes.setdefault(p.ref, KnownNode(p.ref, p.floor))
        node.floor = p.floor
        node.position = node.position or p.position


def add_bev(k: Known, bev: BevTwin | None) -> None:
    """What a shown BEV draws: places, paths, landmarks, the trail."""
    if bev is None:
        return
    for ref, p in bev.nodes:
        node = k.nodes.setdefault(ref, KnownNode(ref))
        node.position = node.position or p
    for e in bev.edges:
        edge = k.edges.setdefault(e.ref, KnownEdge(e.ref, e.source, e.target))
        if edge.path is None and len(e.path) >= 2:
            edge.path = _poses(e.path)
    for ref, category, p in bev.landmarks:
        lm = k.landmarks.setdefault(ref, KnownLandmark(ref, category))
        lm.category = lm.category or category
        lm.position = lm.position or p
    if bev.trail:
        k.trail_points = bev.trail


def add_records(k: Known, records: Iterable[Record], images: Iterable[EvidenceImage] = ()) -> None:
    """Retrieved records and what their images show (paths, maps)."""
    seen = set()
    for r in records:
        seen.add(r.ref)
        if isinstance(r, NodeRecord):
            node = k.nodes.setdefault(r.ref, KnownNode(r.ref, r.floor))
            node.position, node.heading = r.pose.position, r.pose.yaw
        elif isinstance(r, NodeDetectionsRecord):
            node = k.nodes.setdefault(r.ref, KnownNode(r.ref))
            node.detections = tuple(Seen(d.ref, d.view, d.score) for d in r.detections)
            for d in r.detections:
                lm = k.landmarks.setdefault(d.ref, KnownLandmark(d.ref, d.category))
                lm.position = d.position
        elif isinstance(r, EdgeRecord):
            edge = k.edges.setdefault(r.ref, KnownEdge(r.ref, r.source, r.target, r.relation))
            edge.length, edge.start_yaw = r.length, r.start.yaw
            for ref, pose in ((r.source, r.start), (r.target, None)):
                node = k.nodes.setdefault(ref, KnownNode(ref))
                if pose is not None and node.heading is None:
                    node.position, node.heading = pose.position, pose.yaw
            if edge.path is None:
                edge.path = (r.start, r.end)
            elif len(edge.path) >= 2:  # the record's poses carry the true headings
                edge.path = (r.start, *edge.path[1:-1], r.end)
        elif isinstance(r, KeyFramesRecord):
            edge = k.edges.get(r.ref)
            if edge is not None and len(r.frames) >= 2:
                edge.path = tuple(f.pose for f in r.frames)
        elif isinstance(r, LandmarkRecord):
            lm = k.landmarks.setdefault(r.ref, KnownLandmark(r.ref, r.category))
            lm.category, lm.position, lm.count, lm.nodes = r.category, r.position, r.count, r.nodes
            lm.sightings = tuple((s.node, s.view, s.score) for s in r.sightings)
            lm.frames = len(r.sightings)
    for im in images:
        seen.add(im.ref)
        if im.field == "trajectory" and im.ref in k.edges and len(im.shows.path) >= 2:
            edge = k.edges[im.ref]
            known = edge.path or ()
            start = known[0] if known else None
            poses = _poses(im.shows.path)
            if start is not None:  # keep the record's start heading
                poses = (start, *poses[1:])
            edge.path = poses
        if im.shows.bev is not None:
            add_bev(k, im.shows.bev)
    k.retrieved = k.retrieved | frozenset(seen)


def _straight(a: Pose, b: Pose, step_m: float = 0.5) -> tuple[Pose, ...]:
    """A consolidated move as a straight walk from `a` to `b`, a pose every `step_m`."""
    n = max(1, math.ceil(ground_distance(a.position, b.position) / step_m))
    pts = [tuple(a.position[i] + (b.position[i] - a.position[i]) * j / n for i in range(3))
           for j in range(n + 1)]  # fmt: skip
    return _poses(pts)


def _poses(points: Sequence[Vec3]) -> tuple[Pose, ...]:
    """Poses along a drawn path, each heading towards the next point (the last keeps
    the previous heading)."""
    out, yaw = [], 0.0
    for i, p in enumerate(points):
        if i + 1 < len(points) and ground_distance(p, points[i + 1]) > 1e-6:
            yaw = heading_to(p, points[i + 1])
        out.append(Pose(tuple(float(v) for v in p), float(yaw)))
    return tuple(out)


def fmt_position(p: Sequence[float]) -> str:
    """The consolidated position fact of a landmark."""
    return f"{POSITION_KEY} ({p[0]:.1f}, {p[2]:.1f})"


def from_shown(
    places: Sequence[PlaceMark] = (), bev: BevTwin | None = None, views: PlaceViews | None = None
) -> Known:
    """Memory as the skill policy or the grounder is shown it: the visited-places list,
    the BEV (places, landmarks, trail) and the current views."""
    k = Known()
    add_places(k, places)
    add_bev(k, bev)
    if views is not None:
        add_views(k, views)
    return k
