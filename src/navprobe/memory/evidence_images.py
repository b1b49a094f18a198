"""Evidence images: memory records drawn as annotated camera views and key-frame sheets,
each with the structured twin of what it shows (`Shown`).

World frame: Habitat (y up, metres); headings are world yaws (about +y, 0 faces -z,
positive turns left). Pixel coordinates: u right, v down, origin top-left.

Evidence images are meant to be read at their own size: camera views are scaled to fit
`VIEW_SIZE` and movement key frames to cover `MOVEMENT_TILE` first, and only then are
boxes, paths, markers and captions drawn, at fixed sizes whose text is at least
`LABEL_MIN_PX` tall.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from navprobe.core.geometry import Pose, wrap_angle
from navprobe.core.observation import DIRECTIONS
from navprobe.drawing.frames import tile
from navprobe.drawing.marks import caption, caption_height, labelled_box, numbered_circle, polyline
from navprobe.mapping.overlays import BevTwin
from navprobe.memory.evidence_records import as_xyz_points, ground_distance, path_points
from navprobe.memory.graph import EpisodicGraph, Landmark, PlaceNode, TransitionEdge
from navprobe.memory.view_projection import project_to_view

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
LANDMARK_COLORS = ((255, 200, 0), (0, 220, 255), (120, 255, 80), (255, 140, 60), (200, 160, 255))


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
        out.append(captioned(node.node_id, "rgb", label, _view(graph, node, k), (obs,), shows))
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
        out.append(captioned(node.node_id, "landmarks", label, img, (node.obs_ids[k],), shows))
    return out


def edge_view(graph: EpisodicGraph, edge: TransitionEdge, view: int) -> EvidenceImage:
    """Source view `view` with the executed path projected onto it (thick where visible,
    thin where hidden behind geometry), an arrow at its end and the target node's number
    where that lies inside the image."""
    node = graph.nodes[edge.source]
    img, s = _scaled_view(graph, node, view)
    proj = project_to_view(graph.store, node.obs_ids[view], path_points(edge))
    draw_path(img, proj.uv * s, proj.front, proj.visible)
    if proj.inside[-1]:
        numbered_circle(img, proj.uv[-1] * s, ref_number(edge.target), radius=NODE_CIRCLE_PX)
    label = (
        f"{edge.edge_id} {edge.source}->{edge.target} seen from {edge.source} {DIRECTIONS[view]}"
    )
    shows = Shown(camera=camera_pose(node, view), path=as_xyz_points(path_points(edge)))
    return captioned(edge.edge_id, "rgb", label, img, (node.obs_ids[view],), shows)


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
        out.append(captioned(lm.landmark_id, "rgb", label, img, (s.obs_id,), shows))
    return out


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


def captioned(ref: str, field: str, label: str, img: np.ndarray,
              records: tuple[str, ...] = (), shows: Shown = Shown()) -> EvidenceImage:  # fmt: skip
    """An evidence image: `img` below a caption band, so caption and overlays never
    hide each other (the image content starts at row `CAPTION_BAND`)."""
    band = caption(np.zeros((CAPTION_BAND, img.shape[1], 3), np.uint8), label, scale=LABEL_SCALE)
    return EvidenceImage(ref, field, label, np.vstack([band, img]), records, shows)


def ref_number(ref: str) -> int:
    """The number a ref ends with (`n12` -> 12), drawn on its marker."""
    return int(re.search(r"\d+$", ref).group())


def landmark_color(ref: str) -> tuple[int, int, int]:
    """A landmark's colour, stable across images."""
    return LANDMARK_COLORS[ref_number(ref) % len(LANDMARK_COLORS)]


def _box(img: np.ndarray, lm: Landmark, box: Sequence[int], scale: float = 1.0,
         suffix: str = "") -> None:  # fmt: skip
    """`lm`'s detection `box` (camera pixels) on `img`, a view scaled by `scale`."""
    label = f"{lm.landmark_id} {lm.category}{suffix}"
    scaled = [round(v * scale) for v in box]
    labelled_box(img, scaled, label, color=landmark_color(lm.landmark_id), scale=LABEL_SCALE)


def draw_path(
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
