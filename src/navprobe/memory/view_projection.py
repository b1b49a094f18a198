"""World points seen from a stored camera view: their pixels, and whether they are in
front of the camera, inside the image and not hidden behind the view's stored depth.

World frame: Habitat (y up, metres). Pixel coordinates are the stored camera's: u right,
v down, origin top-left.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navprobe.core.camera import project
from navprobe.memory.evidence_records import path_points
from navprobe.memory.graph import EpisodicGraph, TransitionEdge
from navprobe.memory.records import RecordStore

MIN_DEPTH = 0.1  # metres in front of the camera
DEPTH_TOLERANCE = 0.2  # metres
FREE_DEPTH_SHARE = 0.98  # stored depth >= this share of max_depth: nothing was hit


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
