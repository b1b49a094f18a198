"""Evidence records: what retrieval tells about a place, a move or a landmark, as
structured data whose `text()` is the line the model reads; and the ground geometry and
number formats those lines use.

World frame: Habitat (y up, metres); ground positions are (x, z) metres, ground
distances are horizontal. Poses carry yaws in radians (about +y, 0 faces -z, positive
turns left); the text gives them as whole degrees in [-180, 180).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navprobe.core.geometry import Pose, wrap_angle
from navprobe.core.observation import DIRECTIONS
from navprobe.memory.graph import EpisodicGraph, Landmark, PlaceNode, TransitionEdge


# -- geometry ------------------------------------------------------------------------------
def fmt_xz(p: Sequence[float]) -> str:
    """A world position as its ground coordinates (x, z), metres."""
    return f"({p[0]:.1f}, {p[2]:.1f})"


def fmt_deg(yaw: float) -> str:
    """A yaw in radians as whole degrees in [-180, 180)."""
    return f"{round(math.degrees(wrap_angle(yaw)))}"


def ground_distance(a: Sequence[float], b: Sequence[float]) -> float:
    """Horizontal (x, z) distance between two world points, metres."""
    return math.hypot(a[0] - b[0], a[2] - b[2])


def path_points(edge: TransitionEdge) -> np.ndarray:
    """Positions (N, 3) of the edge's path on the floor, consecutive duplicates dropped."""
    pts = np.array([p.position for p in edge.path], float)
    keep = np.ones(len(pts), bool)
    keep[1:] = np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-6
    return pts[keep]


def path_length(edge: TransitionEdge) -> float:
    """Walked length of the edge's path, metres."""
    return float(np.linalg.norm(np.diff(path_points(edge), axis=0), axis=1).sum())


def key_frames(poses: Sequence[Pose], min_dist: float, min_angle: float) -> list[int]:
    """Key frame indices: the first, then each pose >= `min_dist` metres or >= `min_angle`
    radians of yaw from the last key frame, then the last."""
    keys = [0] if poses else []
    for i in range(1, len(poses)):
        last = poses[keys[-1]]
        moved = float(np.linalg.norm(poses[i].xyz - last.xyz))
        if moved >= min_dist or abs(wrap_angle(poses[i].yaw - last.yaw)) >= min_angle:
            keys.append(i)
    if poses and keys[-1] != len(poses) - 1:
        keys.append(len(poses) - 1)
    return keys


def as_xyz(p: Sequence[float]) -> tuple[float, float, float]:
    """A world point (x, y, z metres) as a tuple of floats."""
    return (float(p[0]), float(p[1]), float(p[2]))


def as_xyz_points(pts: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    """World points (N, 3) as tuples of floats."""
    return tuple(as_xyz(p) for p in pts)


# -- geometric records: data, rendered as text -------------------------------------------
@dataclass(frozen=True)
class NodeRecord:
    """A place: floor, base pose (world x, y, z metres; yaw radians)."""

    ref: str
    floor: int
    pose: Pose

    def text(self) -> str:
        """Pose, floor and the world heading (degrees) of each view of a node."""
        yaw = self.pose.yaw
        faces = "/".join(fmt_deg(yaw + k * math.pi / 2) for k in range(len(DIRECTIONS)))
        return (
            f"{self.ref}: floor {self.floor}, at {fmt_xz(self.pose.position)}, "
            f"views {'/'.join(DIRECTIONS)} face {faces} deg"
        )


@dataclass(frozen=True)
class DetectionRecord:
    """One detection at a place: the landmark it joined, its class, the view index, the
    score, the landmark's position and its ground distance from the place (metres)."""

    ref: str
    category: str
    view: int
    score: float
    position: tuple[float, float, float]
    distance: float

    def text(self) -> str:
        return (f"{self.ref} {self.category} ({DIRECTIONS[self.view]}, score {self.score:.2f})"
                f" at {fmt_xz(self.position)}, {self.distance:.1f} m")  # fmt: skip


@dataclass(frozen=True)
class NodeDetectionsRecord:
    """Every detection made at a place."""

    ref: str
    detections: tuple[DetectionRecord, ...]

    def text(self) -> str:
        return f"{self.ref} detections: " + "; ".join(d.text() for d in self.detections)


@dataclass(frozen=True)
class EdgeRecord:
    """A move: its places, relation, walked length (metres), start and end pose and how
    often it was traversed."""

    ref: str
    source: str
    target: str
    relation: str
    length: float
    start: Pose
    end: Pose
    traversals: int

    def text(self) -> str:
        """Relation, walked length (metres), start and end pose and traversal count."""
        a, b = self.start, self.end
        return (
            f"{self.ref}: {self.source}->{self.target} {self.relation}, path "
            f"{self.length:.1f} m, start {fmt_xz(a.position)} heading {fmt_deg(a.yaw)}, "
            f"end {fmt_xz(b.position)} heading {fmt_deg(b.yaw)}, traversed {self.traversals}x"
        )


@dataclass(frozen=True)
class PathViewRecord:
    """Which source view an edge's path was drawn on (`detail`: `n0 front, 12 path points`)."""

    ref: str
    detail: str

    def text(self) -> str:
        return f"{self.ref} path drawn on {self.detail}"


@dataclass(frozen=True)
class KeyFrameRecord:
    """One key frame of a move: its rank (1-based), id, pose and distance from the start."""

    rank: int
    frame_id: str
    pose: Pose
    distance: float

    def text(self) -> str:
        return (f"{self.rank} {self.frame_id} at {fmt_xz(self.pose.position)} heading "
                f"{fmt_deg(self.pose.yaw)}, {self.distance:.1f} m from start")  # fmt: skip


@dataclass(frozen=True)
class KeyFramesRecord:
    """The key frames of a move, in order."""

    ref: str
    frames: tuple[KeyFrameRecord, ...]

    def text(self) -> str:
        return f"{self.ref} key frames: " + "; ".join(f.text() for f in self.frames)


@dataclass(frozen=True)
class LandmarkSightingRecord:
    """A kept sighting of a landmark: the place, the view index and the score."""

    node: str
    view: int
    score: float


@dataclass(frozen=True)
class LandmarkRecord:
    """A landmark: class, mean position (x, y, z metres), detection count, the places it
    was seen from and its kept sightings."""

    ref: str
    category: str
    position: tuple[float, float, float]
    count: int
    nodes: tuple[str, ...]
    sightings: tuple[LandmarkSightingRecord, ...]

    def text(self) -> str:
        """Class, mean position (x, y, z metres), detection count and the kept sightings."""
        x, y, z = self.position
        kept = "; ".join(f"{s.node} {DIRECTIONS[s.view]} score {s.score:.2f}"
                         for s in self.sightings)  # fmt: skip
        return (
            f"{self.ref}: {self.category} at ({x:.1f}, {y:.1f}, {z:.1f}), mean of "
            f"{self.count} detections, seen from {', '.join(self.nodes)}; frames: {kept}"
        )


Record = (NodeRecord | NodeDetectionsRecord | EdgeRecord | PathViewRecord | KeyFramesRecord
          | LandmarkRecord)  # fmt: skip


def node_record(node: PlaceNode) -> NodeRecord:
    return NodeRecord(node.node_id, node.floor, node.pose)


def node_landmarks_record(graph: EpisodicGraph, node: PlaceNode) -> NodeDetectionsRecord:
    """Each detection at a node: landmark, view, score, position and distance (metres)."""
    dets = []
    for d in node.detections:
        lm = graph.landmarks[d.landmark_id]
        dist = ground_distance(lm.position, node.pose.position)
        dets.append(DetectionRecord(lm.landmark_id, lm.category, d.view, d.score,
                                    as_xyz(lm.position), dist))  # fmt: skip
    return NodeDetectionsRecord(node.node_id, tuple(dets))


def edge_record(edge: TransitionEdge) -> EdgeRecord:
    a, b = edge.path[0], edge.path[-1]
    return EdgeRecord(edge.edge_id, edge.source, edge.target, edge.relation, path_length(edge),
                      a, b, edge.traversals)  # fmt: skip


def key_frames_record(
    graph: EpisodicGraph, edge: TransitionEdge, frame_ids: Sequence[str]
) -> KeyFramesRecord:
    """Each key frame's id, position, heading and distance from the start (metres)."""
    frames = []
    for i, fid in enumerate(frame_ids):
        pose = graph.store.frame_pose(fid)
        dist = ground_distance(pose.position, edge.path[0].position)
        frames.append(KeyFrameRecord(i + 1, fid, pose, dist))
    return KeyFramesRecord(edge.edge_id, tuple(frames))


def landmark_record(lm: Landmark) -> LandmarkRecord:
    kept = tuple(LandmarkSightingRecord(s.node_id, s.view, s.score) for s in lm.sightings)
    position = as_xyz(lm.position)
    return LandmarkRecord(lm.landmark_id, lm.category, position, lm.count, lm.nodes, kept)


# the text renderings, as before
def node_text(node: PlaceNode) -> str:
    """Pose, floor and the world heading (degrees) of each view of a node."""
    return node_record(node).text()


def node_landmarks_text(graph: EpisodicGraph, node: PlaceNode) -> str:
    """Each detection at a node: landmark, view, score, position and distance (metres)."""
    return node_landmarks_record(graph, node).text()


def edge_text(edge: TransitionEdge) -> str:
    """Relation, walked length (metres), start and end pose and traversal count."""
    return edge_record(edge).text()


def key_frames_text(graph: EpisodicGraph, edge: TransitionEdge, frame_ids: Sequence[str]) -> str:
    """Each key frame's id, position, heading and distance from the start (metres)."""
    return key_frames_record(graph, edge, frame_ids).text()


def landmark_text(lm: Landmark) -> str:
    """Class, mean position (x, y, z metres), detection count and the kept sightings."""
    return landmark_record(lm).text()
