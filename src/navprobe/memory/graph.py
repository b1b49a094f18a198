"""The episodic graph: place nodes, transition edges and landmark entities.

Frames: world positions are Habitat's (y up, metres), yaws radians about +y. Images
live in the `RecordStore`; entities hold only their record ids. Ids are sequential
and never reused: nodes `n<k>`, edges `e<k>`, landmarks `landmark_<i>`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import DIRECTIONS, Detection, MoveOutcome, View
from navprobe.memory.records import RecordStore

RELATIONS = ("move", "stairs_up", "stairs_down")
Relation = Literal["move", "stairs_up", "stairs_down"]
EntityKind = Literal["node", "edge", "landmark"]
Box = tuple[int, int, int, int]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class NodeDetection:
    """A detection made at a place: the landmark it joined, its view index (0-3),
    pixel box (x0, y0, x1, y1) and score."""

    landmark_id: str
    view: int
    box: Box
    score: float


@dataclass(frozen=True)
class PlaceNode:
    """A visited place: the 0-deg view's agent pose, the 4 observation ids (front, left,
    back, right), the agent's floor level and the detections made there."""

    node_id: str
    pose: Pose
    obs_ids: tuple[str, ...]
    floor: int
    detections: tuple[NodeDetection, ...]


@dataclass(frozen=True)
class TransitionEdge:
    """An executed move between places.

    `path`: agent poses from the source node's pose to the end of the move; `frame_ids`:
    the move frames recorded on the way (every 2nd action); `traversals`: how often this
    (source, target, relation) was executed. A repeated traversal keeps the first
    traversal's path and frames, the records its knowledge was built on.
    """

    edge_id: str
    source: str
    target: str
    relation: Relation
    path: tuple[Pose, ...]
    frame_ids: tuple[str, ...]
    traversals: int = 1


@dataclass(frozen=True)
class Sighting:
    """A kept detection of a landmark: where it was seen (observation, node, view index),
    its pixel box and score, world position (metres) and a global order (recency)."""

    obs_id: str
    node_id: str
    view: int
    box: Box
    score: float
    position: Vec3
    order: int


@dataclass(frozen=True)
class Landmark:
    """A landmark entity: class, mean world position (metres) of all `count` merged
    detections, the best kept sightings (score, then recency) and the nodes it was
    seen from, in order."""

    landmark_id: str
    category: str
    position: Vec3
    count: int
    sightings: tuple[Sighting, ...]
    nodes: tuple[str, ...]


Entity = PlaceNode | TransitionEdge | Landmark


class EpisodicGraph:
    """Places, transitions and landmarks of one episode, backed by a record store.

    A detection merges into the nearest landmark of its class whose mean position is
    within `merge_radius` metres, else it creates a new landmark; each landmark keeps
    at most `max_sightings` detections.
    """

    def __init__(self, store: RecordStore, merge_radius: float = 1.0, max_sightings: int = 4):
        self.store = store
        self.merge_radius, self.max_sightings = merge_radius, max_sightings
        self.nodes: dict[str, PlaceNode] = {}
        self.edges: dict[str, TransitionEdge] = {}
        self.landmarks: dict[str, Landmark] = {}
        self.path_views: dict[str, tuple[int, int]] = {}  # edge id -> best source view, count
        self._order = 0

    def add_place(
        self, views: Sequence[View], pose: Pose, detections: Sequence[Detection], floor: int = 0
    ) -> str:
        """Store a 4-view panorama taken at `pose` and merge its detections; the node id."""
        if len(views) != len(DIRECTIONS):
            raise ValueError(f"a place needs {len(DIRECTIONS)} views, got {len(views)}")
        for det in detections:
            if not 0 <= det.view < len(views):
                raise ValueError(f"detection view {det.view} is not a view index 0-3")
        node_id = f"n{len(self.nodes)}"
        obs_ids = tuple(self.store.add_view(v) for v in views)
        kept = []
        for det in detections:
            lm_id = self._merge(det, obs_ids[det.view], node_id)
            kept.append(NodeDetection(lm_id, det.view, tuple(det.box), det.score))
        self.nodes[node_id] = PlaceNode(node_id, pose, obs_ids, floor, tuple(kept))
        return node_id

    def add_transition(
        self,
        source: str,
        target: str,
        outcome: MoveOutcome,
        relation: Relation = "move",
        frame_ids: Sequence[str] | None = None,
    ) -> str:
        """Record the move `outcome` from `source` to `target`; the edge id.

        `frame_ids`: the outcome's frames when the caller stored them already (the agent
        does so while moving, to name them in its trace); else they are stored here.
        Traversing an existing (source, target, relation) again increments its count.
        """
        for ref in (source, target):
            if ref not in self.nodes:
                raise KeyError(f"unknown node {ref!r}")
        if relation not in RELATIONS:
            raise ValueError(f"relation must be one of {', '.join(RELATIONS)}, got {relation!r}")
        for edge in self.edges.values():
            if (edge.source, edge.target, edge.relation) == (source, target, relation):
                self.edges[edge.edge_id] = dataclasses.replace(edge, traversals=edge.traversals + 1)
                return edge.edge_id
        edge_id = f"e{len(self.edges)}"
        path = (self.nodes[source].pose, *outcome.path)
        if frame_ids is None:
            frame_ids = [self.store.add_frame(f) for f in outcome.frames]
        frames = tuple(frame_ids)
        self.edges[edge_id] = TransitionEdge(edge_id, source, target, relation, path, frames)
        return edge_id

    def kind(self, ref: str) -> EntityKind:
        """The entity type of `ref`; KeyError for an unknown ref."""
        for kind, table in self._tables().items():
            if ref in table:
                return kind
        raise KeyError(f"unknown ref {ref!r}")

    def entity(self, ref: str) -> Entity:
        """The node, edge or landmark `ref`."""
        return self._tables()[self.kind(ref)][ref]

    def refs(self) -> list[str]:
        """Every entity ref: nodes, then edges, then landmarks, each in creation order."""
        return [*self.nodes, *self.edges, *self.landmarks]

    def _tables(self) -> dict[EntityKind, dict[str, Entity]]:
        return {"node": self.nodes, "edge": self.edges, "landmark": self.landmarks}

    def _merge(self, det: Detection, obs_id: str, node_id: str) -> str:
        pos = np.asarray(det.position, float)
        position = tuple(float(v) for v in pos)
        sighting = Sighting(
            obs_id, node_id, det.view, tuple(det.box), det.score, position, self._order
        )
        self._order += 1
        match = self._nearest(det.category, pos)
        if match is None:
            lm_id = f"landmark_{len(self.landmarks)}"
            self.landmarks[lm_id] = Landmark(
                lm_id, det.category, sighting.position, 1, (sighting,), (node_id,)
            )
            return lm_id
        n = match.count
        mean = (np.asarray(match.position) * n + pos) / (n + 1)
        best = sorted((*match.sightings, sighting), key=lambda s: (s.score, s.order), reverse=True)
        nodes = match.nodes if node_id in match.nodes else (*match.nodes, node_id)
        self.landmarks[match.landmark_id] = dataclasses.replace(
            match,
            position=tuple(float(v) for v in mean),
            count=n + 1,
            sightings=tuple(best[: self.max_sightings]),
            nodes=nodes,
        )
        return match.landmark_id

    def _nearest(self, category: str, pos: np.ndarray) -> Landmark | None:
        """The closest landmark of `category` within the merge radius, if any."""
        best, best_d = None, self.merge_radius
        for lm in self.landmarks.values():
            d = float(np.linalg.norm(np.asarray(lm.position) - pos))
            if lm.category == category and d <= best_d:
                best, best_d = lm, d
        return best
