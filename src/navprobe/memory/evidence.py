"""Evidence: memory records rendered as annotated images and geometric text.

World frame: Habitat (y up, metres); headings are world yaws in degrees (about +y, 0
faces -z, positive turns left). Pixel coordinates: u right, v down, origin top-left.
The BEV comes from the occupancy map through the small `BevCanvas` contract.

Evidence images are meant to be read at their own size: camera views are scaled to fit
`VIEW_SIZE` and movement key frames to cover `MOVEMENT_TILE` first, and only then are
boxes, paths, markers and captions drawn, at fixed sizes whose text is at least
`LABEL_MIN_PX` tall.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import cv2
import numpy as np

from navprobe.core.camera import project
from navprobe.core.geometry import Pose, wrap_angle
from navprobe.core.observation import DIRECTIONS
from navprobe.drawing.frames import tile
from navprobe.drawing.marks import (
    caption,
    caption_height,
    labelled_box,
    labelled_square,
    numbered_circle,
    polyline,
)
from navprobe.mapping.overlays import BevEdge, BevTwin
from navprobe.memory.graph import EpisodicGraph, Landmark, PlaceNode, TransitionEdge
from navprobe.memory.records import RecordStore

PATH_COLOR = (255, 40, 200)
PATH_WIDTH = {1: 1, 2: 3}  # pixels: hidden, visible
ARROW_PX = (20, 48)  # the end arrow spans these distances before the path's end, pixels
VIEW_SIZE = (640, 360)  # (width, height) a camera view is scaled to fit before drawing
MOVEMENT_TILE = (512, 288)  # (width, height) a movement key frame covers on its sheet
SHEET_COLUMNS = 2
LABEL_SCALE = 0.7  # font scale of captions and box labels, drawn after scaling
LABEL_MIN_PX = 14  # their text is at least this tall
NODE_CIRCLE_PX = 18  # radius of a node's numbered circle on a view (label >= 14 px)
CAPTION_BAND = caption_height(LABEL_SCALE)  # pixels above each captioned image
MIN_DEPTH = 0.1  # metres in front of the camera
DEPTH_TOLERANCE = 0.2  # metres
FREE_DEPTH_SHARE = 0.98  # stored depth >= this share of max_depth: nothing was hit
LANDMARK_COLORS = ((255, 200, 0), (0, 220, 255), (120, 255, 80), (255, 140, 60), (200, 160, 255))


class BevCanvas(Protocol):
    """A bird's-eye view of the map: an image and the world-to-pixel mapping."""

    def bev_image(self) -> np.ndarray:
        """The current BEV, (H, W, 3) uint8."""
        ...

    def to_px(self, points_xyz: np.ndarray) -> np.ndarray:
        """Pixel coordinates (N, 2) (u, v) of world points (N, 3), metres."""
        ...


@dataclass(frozen=True)
class BoxShown:
    """A landmark box drawn on a view: ref, category, score and the box in the stored
    camera's pixels (x0, y0, x1, y1)."""

    ref: str
    category: str
    score: float
    box: tuple[int, int, int, int]


@dataclass(frozen=True)
class Shown:
    """What one retrieved image shows, as data (its structured twin): the camera pose of
    a view (the agent's pose turned to the view's heading), the boxes drawn on it, a
    drawn path (world points) and, for a map, the twin of the BEV."""

    camera: Pose | None = None
    boxes: tuple[BoxShown, ...] = ()
    path: tuple[tuple[float, float, float], ...] = ()
    bev: BevTwin | None = None


@dataclass(frozen=True, eq=False)
class EvidenceImage:
    """One retrieved image: the entity ref and field it answers, its caption, the
    record ids it was drawn from (none for a map) and what it shows (`shows`)."""

    ref: str
    field: str
    label: str
    image: np.ndarray
    records: tuple[str, ...] = ()
    shows: Shown = Shown()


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


@dataclass(frozen=True, eq=False)
class Projection:
    """World points seen from a stored view: pixels `uv` (N, 2); `front`: in front of the
    camera; `inside`: in front and inside the image; `visible`: inside and not behind
    the view's stored depth."""

    uv: np.ndarray
    front: np.ndarray
    inside: np.ndarray
    visible: np.ndarray


def project_to_view(store: RecordStore, obs_id: str, points: np.ndarray) -> Projection:
    """Project world points (N, 3) into observation `obs_id`, with an occlusion test
    against its depth (`DEPTH_TOLERANCE` metres; depth at max range counts as free)."""
    meta = store.view_meta(obs_id)
    uv, z = project(points, meta.intrinsics, meta.cam_to_world)
    w, h = meta.size
    front = z > MIN_DEPTH
    inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
    depth, s = store.depth(obs_id), meta.depth_stride
    rows = np.clip(uv[:, 1] // s, 0, depth.shape[0] - 1).astype(int)
    cols = np.clip(uv[:, 0] // s, 0, depth.shape[1] - 1).astype(int)
    d = depth[rows, cols]
    free = (z <= d + DEPTH_TOLERANCE) | (d >= meta.max_depth * FREE_DEPTH_SHARE)
    return Projection(uv, front, inside, inside & free)


def best_path_view(graph: EpisodicGraph, edge: TransitionEdge) -> tuple[int, int]:
    """The source view (index 0-3) where most path points are visible, and that count.

    An edge's path and source views never change, so the answer is kept per edge."""
    if edge.edge_id in graph.path_views:
        return graph.path_views[edge.edge_id]
    pts = path_points(edge)
    obs_ids = graph.nodes[edge.source].obs_ids
    counts = [int(project_to_view(graph.store, o, pts).visible.sum()) for o in obs_ids]
    best = int(np.argmax(counts))
    graph.path_views[edge.edge_id] = (best, counts[best])
    return best, counts[best]


# -- images --------------------------------------------------------------------------------
def camera_pose(node: PlaceNode, view: int) -> Pose:
    """The pose a node's view `view` (0-3) was taken from: the node's base turned by the
    view's heading (front, left, back, right: 0, 90, 180, 270 deg)."""
    return Pose(node.pose.position, float(wrap_angle(node.pose.yaw + view * math.pi / 2)))


def node_views(graph: EpisodicGraph, node: PlaceNode) -> list[EvidenceImage]:
    """The node's 4 views, captioned with node id and direction."""
    out = []
    for k, obs in enumerate(node.obs_ids):
        label, shows = f"{node.node_id} {DIRECTIONS[k]}", Shown(camera=camera_pose(node, k))
        out.append(_evidence(node.node_id, "rgb", label, _view(graph, node, k), (obs,), shows))
    return out


def node_landmarks(graph: EpisodicGraph, node: PlaceNode) -> list[EvidenceImage]:
    """The node's views that hold detections, with a box per detected landmark."""
    out = []
    for k in sorted({d.view for d in node.detections}):
        img, s = _scaled_view(graph, node, k)
        boxes = []
        for det in (d for d in node.detections if d.view == k):
            lm = graph.landmarks[det.landmark_id]
            _box(img, lm, det.box, s)
            boxes.append(BoxShown(lm.landmark_id, lm.category, det.score, tuple(det.box)))
        label = f"{node.node_id} {DIRECTIONS[k]} landmarks"
        shows = Shown(camera=camera_pose(node, k), boxes=tuple(boxes))
        out.append(_evidence(node.node_id, "landmarks", label, img, (node.obs_ids[k],), shows))
    return out


def edge_view(graph: EpisodicGraph, edge: TransitionEdge, view: int) -> EvidenceImage:
    """Source view `view` with the executed path projected onto it (thick where visible,
    thin where hidden behind geometry), an arrow at its end and the target node's number
    where that lies inside the image."""
    node = graph.nodes[edge.source]
    img, s = _scaled_view(graph, node, view)
    proj = project_to_view(graph.store, node.obs_ids[view], path_points(edge))
    _draw_path(img, proj.uv * s, proj.front, proj.visible)
    if proj.inside[-1]:
        numbered_circle(img, proj.uv[-1] * s, _number(edge.target), radius=NODE_CIRCLE_PX)
    label = (
        f"{edge.edge_id} {edge.source}->{edge.target} seen from {edge.source} {DIRECTIONS[view]}"
    )
    shows = Shown(camera=camera_pose(node, view), path=_points(path_points(edge)))
    return _evidence(edge.edge_id, "rgb", label, img, (node.obs_ids[view],), shows)


def edge_trajectory(graph: EpisodicGraph, edge: TransitionEdge, bev: BevCanvas) -> EvidenceImage:
    """The BEV with the edge's path highlighted between its two nodes."""
    label = f"{edge.edge_id} {edge.source}->{edge.target} trajectory"
    img, twin = bev_overview_twin(graph, bev, [edge.edge_id])
    shows = Shown(path=_points(path_points(edge)), bev=twin)
    return _evidence(edge.edge_id, "trajectory", label, img, (), shows)


def movement_sheet(
    graph: EpisodicGraph, edge: TransitionEdge, frame_ids: Sequence[str]
) -> EvidenceImage:
    """Key frames of the move tiled in order (`SHEET_COLUMNS` a row), each scaled to cover
    `MOVEMENT_TILE` and then captioned with its rank and its straight-line distance from
    the start (metres). The sheet is larger than a camera view: it is read at its size."""
    start = edge.path[0].position
    thumbs = []
    for i, fid in enumerate(frame_ids):
        img = _cover(graph.store.rgb(fid), MOVEMENT_TILE)
        d = ground_distance(graph.store.frame_pose(fid).position, start)
        text = f"{edge.edge_id} {i + 1}/{len(frame_ids)} {d:.1f} m"
        thumbs.append(caption(img, text, scale=LABEL_SCALE))
    sheet = tile(thumbs, cols=min(len(thumbs), SHEET_COLUMNS))
    label = f"{edge.edge_id} movement ({len(frame_ids)} key frames)"
    path = tuple(tuple(graph.store.frame_pose(f).position) for f in frame_ids)
    return EvidenceImage(edge.edge_id, "movement_rgb", label, sheet, tuple(frame_ids),
                         Shown(path=path))  # fmt: skip


def landmark_frames(graph: EpisodicGraph, lm: Landmark) -> list[EvidenceImage]:
    """Each kept sighting's view with the detection box."""
    out = []
    for s in lm.sightings:
        img, k = _scaled_view(graph, graph.nodes[s.node_id], s.view)
        _box(img, lm, s.box, k, f" {s.score:.2f}")
        label = f"{lm.landmark_id} from {s.node_id} {DIRECTIONS[s.view]}"
        box = BoxShown(lm.landmark_id, lm.category, s.score, tuple(s.box))
        shows = Shown(camera=camera_pose(graph.nodes[s.node_id], s.view), boxes=(box,))
        out.append(_evidence(lm.landmark_id, "rgb", label, img, (s.obs_id,), shows))
    return out


def bev_overview(graph: EpisodicGraph, bev: BevCanvas, refs: Iterable[str]) -> np.ndarray:
    """The BEV with the given entities: edges as highlighted paths (with their end nodes),
    landmarks as squares `L<i>`, nodes as numbered circles."""
    return bev_overview_twin(graph, bev, refs)[0]


def bev_overview_twin(
    graph: EpisodicGraph, bev: BevCanvas, refs: Iterable[str]
) -> tuple[np.ndarray, BevTwin]:
    """`bev_overview` and the twin of what it draws (the agent's pose: the latest pose
    of the map, drawn as its arrow)."""
    img = np.array(bev.bev_image(), np.uint8, copy=True)
    refs = list(refs)
    edges = [graph.edges[r] for r in refs if r in graph.edges]
    for edge in edges:
        _draw_path(img, bev.to_px(path_points(edge)))
    for ref in (r for r in refs if r in graph.landmarks):
        uv = bev.to_px(np.array([graph.landmarks[ref].position]))[0]
        labelled_square(img, uv, f"L{_number(ref)}", half=5, fill=_color(ref))
    nodes = [r for r in refs if r in graph.nodes] + [n for e in edges for n in (e.source, e.target)]
    for ref in dict.fromkeys(nodes):
        uv = bev.to_px(np.array([graph.nodes[ref].pose.position]))[0]
        numbered_circle(img, uv, _number(ref), radius=9)
    lms = [graph.landmarks[r] for r in refs if r in graph.landmarks]
    twin = BevTwin(
        nodes=tuple((r, _vec(graph.nodes[r].pose.position)) for r in dict.fromkeys(nodes)),
        edges=tuple(BevEdge(e.edge_id, e.source, e.target, _points(path_points(e)))
                    for e in edges),
        landmarks=tuple((lm.landmark_id, lm.category, _vec(lm.position)) for lm in lms),
        agent=_agent_pose(bev),
    )  # fmt: skip
    return img, twin


def graph_bev(graph: EpisodicGraph, bev: BevCanvas) -> EvidenceImage:
    """The BEV of every entity in memory (the `full_graph` ablation's map)."""
    img, twin = bev_overview_twin(graph, bev, graph.refs())
    return _evidence("graph", "bev", "BEV of every entity", img, (), Shown(bev=twin))


def _agent_pose(bev: BevCanvas) -> Pose | None:
    """The agent pose a BEV draws (its arrow), when the canvas has one."""
    poses = getattr(bev, "poses", None)
    return poses[-1] if poses else None


def _vec(p: Sequence[float]) -> tuple[float, float, float]:
    return (float(p[0]), float(p[1]), float(p[2]))


def _points(pts: np.ndarray) -> tuple[tuple[float, float, float], ...]:
    return tuple(_vec(p) for p in pts)


def _view(graph: EpisodicGraph, node: PlaceNode, k: int) -> np.ndarray:
    """View `k` of `node` scaled to fit `VIEW_SIZE` (a writable copy)."""
    return _scaled_view(graph, node, k)[0]


def _scaled_view(graph: EpisodicGraph, node: PlaceNode, k: int) -> tuple[np.ndarray, float]:
    """View `k` of `node` scaled to fit `VIEW_SIZE`, never enlarged (a writable copy), and
    the scale factor from camera pixels to its pixels."""
    img = graph.store.rgb(node.obs_ids[k])
    h, w = img.shape[:2]
    s = min(1.0, VIEW_SIZE[0] / w, VIEW_SIZE[1] / h)
    if s == 1.0:
        return np.array(img, copy=True), 1.0
    size = (max(1, round(w * s)), max(1, round(h * s)))
    return cv2.resize(img, size, interpolation=cv2.INTER_AREA), s


def _evidence(ref: str, field: str, label: str, img: np.ndarray,
              records: tuple[str, ...] = (), shows: Shown = Shown()) -> EvidenceImage:  # fmt: skip
    """An evidence image: `img` below a caption band, so caption and overlays never
    hide each other (the image content starts at row `CAPTION_BAND`)."""
    band = caption(np.zeros((CAPTION_BAND, img.shape[1], 3), np.uint8), label, scale=LABEL_SCALE)
    return EvidenceImage(ref, field, label, np.vstack([band, img]), records, shows)


def _number(ref: str) -> int:
    return int(re.search(r"\d+$", ref).group())


def _color(ref: str) -> tuple[int, int, int]:
    """A landmark's colour, stable across images."""
    return LANDMARK_COLORS[_number(ref) % len(LANDMARK_COLORS)]


def _box(img: np.ndarray, lm: Landmark, box: Sequence[int], scale: float = 1.0,
         suffix: str = "") -> None:  # fmt: skip
    """`lm`'s detection `box` (camera pixels) on `img`, a view scaled by `scale`."""
    label = f"{lm.landmark_id} {lm.category}{suffix}"
    scaled = [round(v * scale) for v in box]
    labelled_box(img, scaled, label, color=_color(lm.landmark_id), scale=LABEL_SCALE)


def _draw_path(
    img: np.ndarray,
    uv: np.ndarray,
    front: np.ndarray | None = None,
    visible: np.ndarray | None = None,
) -> None:
    """A path through pixel points: thick between visible points, thin where hidden,
    nothing behind the camera (default: all visible); an arrow on the final approach,
    stopping short of the end where the end node's circle goes."""
    if len(uv) < 2:  # a move of no action has no path to draw
        return
    front = np.ones(len(uv), bool) if front is None else front
    visible = front if visible is None else visible
    style = np.where(front[:-1] & front[1:], 1 + (visible[:-1] & visible[1:]), 0)
    starts = np.flatnonzero(np.diff(style, prepend=-1))
    for a, b in zip(starts, [*starts[1:], len(style)], strict=True):
        if style[a]:
            polyline(img, uv[a : b + 1], PATH_COLOR, thickness=PATH_WIDTH[style[a]])
    dist = np.linalg.norm(uv - uv[-1], axis=1)
    far = np.flatnonzero(dist >= ARROW_PX[1])
    k = far[-1] if len(far) else int(np.argmax(dist))  # where the final approach starts
    if dist[k] >= ARROW_PX[0] and front[k:].all():
        direction = (uv[-1] - uv[k]) / dist[k]
        tail, tip = uv[-1] - direction * min(dist[k], ARROW_PX[1]), uv[-1] - direction * ARROW_PX[0]
        polyline(img, [tail, tip], PATH_COLOR, thickness=PATH_WIDTH[1 + visible[-1]], arrow=True)


def _cover(img: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """`img` scaled, keeping its aspect, to the smallest size at least `size` (width,
    height) (a writable copy)."""
    h, w = img.shape[:2]
    s = max(size[0] / w, size[1] / h)
    target = (max(size[0], round(w * s)), max(size[1], round(h * s)))
    if target == (w, h):
        return np.array(img, copy=True)
    return cv2.resize(img, target, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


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
                                    _vec(lm.position), dist))  # fmt: skip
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
    return LandmarkRecord(lm.landmark_id, lm.category, _vec(lm.position), lm.count, lm.nodes, kept)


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
