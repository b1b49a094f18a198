"""Candidate labels, visited nodes and landmarks drawn on the RGB views and the BEV.

A candidate's label is a numbered circle at its pixel in every view where it is
visible (`Candidate.pixels`) and at its position on the BEV. Visited nodes are blue
squares "N<id>" (on a view only where their ground point is visible); landmarks are
boxes on the views (per-view pixel boxes) and orange squares on the BEV. BEV: world x
to the right, z downward (see `OccupancyMap.bev_image`).

The BEV is made legible before anything is drawn on it: cropped to the explored area
(plus a margin), scaled so that its short side is `BEV_SHORT_SIDE_PX` (its long side at
most `BEV_LONG_SIDE_MAX_PX`), and only then marked, at fixed sizes whose labels are at
least `BEV_LABEL_MIN_PX` tall. It is meant to be sent at that size (not shrunk to the
camera views' size).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import View
from navprobe.drawing.marks import (
    SquareMark,
    circle_rect,
    labelled_box,
    labelled_square,
    labelled_squares,
    numbered_circle,
    polyline,
)
from navprobe.mapping.config import FssConfig
from navprobe.mapping.fss import Candidate
from navprobe.mapping.grid import bbox
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.visibility import visible_pixels

VIEW_CIRCLE_PX = 14  # circle radius on a 960-pixel-wide view; scaled with the width
MIN_CIRCLE_PX = 8
BEV_CIRCLE_PX = 18  # on the scaled BEV
BEV_LABEL_SCALE = 0.7  # font scale of node and landmark labels on the scaled BEV
BEV_LABEL_MIN_PX = 14
# Visited-place markers on a view, sized for the view as a model receives it: the
# backend shrinks a view to at most SENT_WIDTH_PX wide (its default image_max_size), so
# a marker drawn on a wider view is drawn larger by width / SENT_WIDTH_PX, keeping its
# square and its label at least 14 px tall after the shrink.
SENT_WIDTH_PX = 640
PLACE_MARK_HALF_PX, PLACE_MARK_SCALE = 8, BEV_LABEL_SCALE  # at SENT_WIDTH_PX: a 17 px square
BEV_SHORT_SIDE_PX, BEV_LONG_SIDE_MAX_PX, BEV_MARGIN_M = 520, 1024, 1.5
NODE_FILL, LANDMARK_FILL, TRAIL = (40, 90, 230), (230, 120, 20), (120, 160, 255)

Box = tuple[int, int, int, int]
Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class BevEdge:
    """A path drawn on a BEV: the edge ref, its end places and its world points."""

    ref: str
    source: str
    target: str
    path: tuple[Vec3, ...]


@dataclass(frozen=True)
class BevTwin:
    """What a BEV image draws, as data (the structured twin of the image): nodes (ref,
    world x, y, z), edges with their paths, landmarks (ref, category, position; the
    label drawn is `label`), candidates (label, position), the agent's pose and its
    trail of poses. Nothing here is not drawn on the image."""

    nodes: tuple[tuple[str, Vec3], ...] = ()
    edges: tuple[BevEdge, ...] = ()
    landmarks: tuple[tuple[str, str, Vec3], ...] = ()
    candidates: tuple[tuple[int, Vec3], ...] = ()
    agent: Pose | None = None
    trail: tuple[Vec3, ...] = ()

    def refs(self) -> list[str]:
        """Every entity ref drawn: nodes, edges, landmarks."""
        return [*(n for n, _ in self.nodes), *(e.ref for e in self.edges),
                *(r for r, _, _ in self.landmarks)]  # fmt: skip


def _vec(p: Sequence[float]) -> Vec3:
    return (float(p[0]), float(p[1]), float(p[2]))


def circle_radius(width: int) -> int:
    """Candidate circle radius (pixels) on a view `width` pixels wide."""
    return max(MIN_CIRCLE_PX, round(VIEW_CIRCLE_PX * width / 960))


def place_mark_size(width: int) -> tuple[int, float]:
    """A visited-place marker's square half side (pixels) and label font scale on a
    view `width` pixels wide (`SENT_WIDTH_PX`)."""
    grow = max(1.0, width / SENT_WIDTH_PX)
    return round(PLACE_MARK_HALF_PX * grow), PLACE_MARK_SCALE * grow


def draw_views(
    views: Sequence[View], candidates: Sequence[Candidate],
    visited_nodes: Mapping[str, Sequence[float]] | None = None,
    landmark_boxes: Mapping[int, Sequence[tuple[str, Box]]] | None = None,
    depth_tolerance_m: float = FssConfig.depth_tolerance_m, copy: bool = True,
) -> list[np.ndarray]:  # fmt: skip
    """Copies of the views' RGB images with landmark boxes (by view index: (label, pixel
    box x0, y0, x1, y1)), visited nodes (id -> world x, y, z of their base, drawn where
    that point passes the candidates' visibility test) and candidate labels. Without
    candidates and with `copy=False`, the pictures are read-only and shared with later
    calls drawing the same marks (no copy of four full-size images)."""
    marked = _marked_views(views, visited_nodes or {}, landmark_boxes or {}, depth_tolerance_m)
    if not candidates and not copy:
        return list(marked)
    images = [img.copy() for img in marked]
    for c in candidates:
        for k, uv in c.pixels.items():
            numbered_circle(images[k], uv, c.label, radius=circle_radius(views[k].size[0]))
    return images


class _Marked:
    """The views with their landmark boxes and visited nodes (what `draw_views` draws
    before the candidates) of the latest call, read-only: a decision draws its place's
    views so three times (the executive's, the skill policy's with and without the
    candidates), with the same marks. Reused when the views are the same objects and the
    nodes and boxes are equal."""

    latest: tuple | None = None

    @classmethod
    def get(cls, views: Sequence[View], key: tuple) -> list[np.ndarray] | None:
        made = cls.latest
        if (
            made is not None
            and made[1] == key
            and len(made[0]) == len(views)
            and all(a is b for a, b in zip(made[0], views, strict=True))
        ):
            return made[2]
        return None


def _marked_views(views: Sequence[View], nodes: Mapping[str, Sequence[float]],
                  landmark_boxes: Mapping[int, Sequence[tuple[str, Box]]],
                  depth_tolerance_m: float) -> list[np.ndarray]:  # fmt: skip
    key = (tuple((str(n), tuple(float(v) for v in p)) for n, p in nodes.items()),
           tuple((k, tuple((label, tuple(int(v) for v in box)) for label, box in boxes))
                 for k, boxes in landmark_boxes.items()), depth_tolerance_m)  # fmt: skip
    made = _Marked.get(views, key)
    if made is not None:
        return made
    images = [v.rgb.copy() for v in views]
    for k, boxes in landmark_boxes.items():
        for label, box in boxes:
            labelled_box(images[k], box, label)
    if nodes:
        seen, pixels = visible_pixels(np.array(list(nodes.values())), views, depth_tolerance_m)
        ids = list(nodes)
        for k, img in enumerate(images):
            for n in np.flatnonzero(seen[k]):
                half, scale = place_mark_size(img.shape[1])
                labelled_square(img, pixels[k, n], str(ids[n]), half, NODE_FILL, scale)
    for img in images:
        img.flags.writeable = False
    _Marked.latest = (list(views), key, images)
    return images


def marked_nodes(
    views: Sequence[View], visited_nodes: Mapping[str, Sequence[float]] | None,
    depth_tolerance_m: float = FssConfig.depth_tolerance_m,
) -> tuple[tuple[str, int, Vec3], ...]:  # fmt: skip
    """The visited nodes `draw_views` marks: (id, view index, world point) for each view
    where the node's ground point passes the visibility test (the twin of the marks)."""
    nodes = visited_nodes or {}
    if not nodes:
        return ()
    seen, _ = visible_pixels(np.array(list(nodes.values())), views, depth_tolerance_m)
    ids = list(nodes)
    return tuple((str(ids[n]), k, _vec(nodes[ids[n]])) for k in range(len(views))
                 for n in np.flatnonzero(seen[k]))  # fmt: skip


PATH_COLOR = (255, 60, 200)


def draw_path(
    images: Sequence[np.ndarray], views: Sequence[View], points: np.ndarray,
    depth_tolerance_m: float = FssConfig.depth_tolerance_m, copy: bool = True,
) -> list[np.ndarray]:  # fmt: skip
    """The floor path `points` (N, 3, world) drawn on copies of `images` (the views'
    drawings; on `images` themselves with `copy=False`) as a magenta line through its
    visible points, arrow at the last one."""
    out = [img.copy() for img in images] if copy else list(images)
    if len(points) < 2:
        return out
    seen, pixels = visible_pixels(np.asarray(points, float), views, depth_tolerance_m)
    for k, img in enumerate(out):
        shown = pixels[k][seen[k]]
        if len(shown) >= 2:
            polyline(img, shown, PATH_COLOR, 3, arrow=bool(seen[k][-1]))
    return out


def draw_bev(
    occupancy: OccupancyMap, candidates: Sequence[Candidate],
    visited_nodes: Mapping[str, Sequence[float]] | None = None,
    landmarks: Sequence[tuple[str, Sequence[float]]] = (),
) -> np.ndarray:  # fmt: skip
    """The legible BEV of the current level (see the module notes) with its trail of
    poses and visited nodes (id -> world x, y, z of their base), the landmarks ((label,
    world x, y, z), all drawn: the caller picks those of the level) and the candidate
    labels."""
    return draw_bev_twin(occupancy, candidates, visited_nodes, landmarks)[0]


def draw_bev_twin(
    occupancy: OccupancyMap, candidates: Sequence[Candidate],
    visited_nodes: Mapping[str, Sequence[float]] | None = None,
    landmarks: Sequence[tuple[str, Sequence[float]]] = (),
    categories: Mapping[str, str] | None = None,
    edges: Sequence[BevEdge] = (),
) -> tuple[np.ndarray, BevTwin]:  # fmt: skip
    """`draw_bev` and the twin of what it draws; `categories` names each landmark
    label's category (default: unknown, ''); `edges` are drawn as highlighted paths
    (the parts on the current level)."""
    here = occupancy.level
    nodes = {n: p for n, p in (visited_nodes or {}).items() if occupancy.find_level(p[1]) == here}
    edges = [e for e in edges if any(occupancy.find_level(p[1]) == here for p in e.path)]
    keep = [c.position for c in candidates] + list(nodes.values()) + [p for _, p in landmarks]
    keep += [p for e in edges for p in e.path]
    img, to_px = legible_bev(occupancy, keep)
    trail = [p.xyz for p in occupancy.poses if occupancy.find_level(p.xyz[1]) == here]
    if len(trail) > 1:
        polyline(img, to_px(np.array(trail)), TRAIL, 3)
    for e in edges:
        if len(e.path) > 1:
            polyline(img, to_px(np.array(e.path)), PATH_COLOR, 4, arrow=True)
    marks = [SquareMark(to_px(p)[0], label, LANDMARK_FILL) for label, p in landmarks]
    marks += [SquareMark(to_px(p)[0], str(n), NODE_FILL) for n, p in nodes.items()]  # on top
    circles = [circle_rect(to_px(c.position)[0], BEV_CIRCLE_PX) for c in candidates]
    labelled_squares(img, marks, half=9, scale=BEV_LABEL_SCALE, avoid=circles)
    for c in candidates:
        numbered_circle(img, to_px(c.position)[0], c.label, radius=BEV_CIRCLE_PX)
    cats = categories or {}
    twin = BevTwin(
        nodes=tuple((str(n), _vec(p)) for n, p in nodes.items()), edges=tuple(edges),
        landmarks=tuple((label, cats.get(label, ""), _vec(p)) for label, p in landmarks),
        candidates=tuple((c.label, _vec(c.position)) for c in candidates),
        agent=occupancy.pose, trail=tuple(_vec(p) for p in trail),
    )  # fmt: skip
    return img, twin


def legible_bev(
    occupancy: OccupancyMap, keep: Sequence[Sequence[float]] = ()
) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """The current level's BEV cropped to the explored cells, the agent and the points
    `keep` (world x, y, z), plus `BEV_MARGIN_M`, then scaled (nearest neighbour, so cells
    stay crisp); and the world -> pixel map of the result."""
    pts = occupancy.to_px(np.array([occupancy.pose.xyz, *keep], float))
    rows, cols = bbox(occupancy.grid.explored, pad=0)
    if rows.start < rows.stop:  # the explored cells' pixel corners, as (u, v): what their
        # every (column, row) * scale would add to the extremes of `uv`
        s = occupancy.config.bev_scale
        corners = np.array([[cols.start, rows.start], [cols.stop - 1, rows.stop - 1]]) * s
        pts = np.vstack([corners, pts])
    margin = BEV_MARGIN_M / occupancy.config.cell_m * occupancy.config.bev_scale
    return crop_scaled(occupancy.bev_image(copy=False), occupancy.to_px, pts, margin)


def legible_crop(
    image: np.ndarray, to_px: Callable[[np.ndarray], np.ndarray], keep: Sequence[Sequence[float]],
    min_side_m: float = 0.0,
) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:  # fmt: skip
    """Any BEV `image` (its world -> pixel map `to_px`) cropped to the points `keep`
    (world x, y, z) plus `BEV_MARGIN_M`, at least `min_side_m` on a side (the whole
    image when `keep` is empty), then scaled as `legible_bev`; and the world -> pixel map
    of the result."""
    if not len(keep):  # nothing to keep: the whole image
        h, w = image.shape[:2]
        return crop_scaled(image, to_px, np.array([[0.0, 0.0], [w, h]]), 0.0)
    per_m = float(np.linalg.norm(np.subtract(*to_px(np.array([[1.0, 0, 0], [0.0, 0, 0]])))))
    uv = to_px(np.asarray(keep, float).reshape(-1, 3))
    centre, half = (uv.min(axis=0) + uv.max(axis=0)) / 2, min_side_m * per_m / 2
    uv = np.vstack([uv, centre - half, centre + half])
    return crop_scaled(image, to_px, uv, BEV_MARGIN_M * per_m)


def crop_scaled(
    image: np.ndarray, to_px: Callable[[np.ndarray], np.ndarray], uv: np.ndarray, margin: float
) -> tuple[np.ndarray, Callable[[np.ndarray], np.ndarray]]:
    """`image` cropped to the pixel points `uv` plus `margin` pixels, scaled so that its
    short side is `BEV_SHORT_SIDE_PX` (its long side at most `BEV_LONG_SIDE_MAX_PX`);
    and the map of world points (through `to_px`) to the result's pixels."""
    u0, v0 = np.maximum(np.floor(uv.min(axis=0) - margin), 0).astype(int)
    u1, v1 = np.ceil(uv.max(axis=0) + margin).astype(int)
    crop = image[v0 : min(v1, image.shape[0]), u0 : min(u1, image.shape[1])]
    h, w = crop.shape[:2]
    k = min(BEV_SHORT_SIDE_PX / min(h, w), BEV_LONG_SIDE_MAX_PX / max(h, w))
    size = (max(1, round(w * k)), max(1, round(h * k)))
    scaled = cv2.resize(crop, size, interpolation=cv2.INTER_NEAREST)
    offset = np.array([u0, v0], float)

    def scaled_px(points_xyz: np.ndarray) -> np.ndarray:
        return (to_px(points_xyz) - offset) * k

    return np.ascontiguousarray(scaled), scaled_px
