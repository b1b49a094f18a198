"""Whether world points are visible in camera views: in the image and not occluded."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from navprobe.core.camera import project
from navprobe.core.observation import View


def visible_pixels(points: np.ndarray, views: Sequence[View],
                   tolerance_m: float) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Visibility (V, N) bool and pixels (V, N, 2) as continuous (u, v) of world points
    (N, 3) in each of V views.

    A point is visible in a view when it lies in front of the camera beyond its min
    depth, projects inside the image, and the view's z-depth at that pixel is not
    smaller than the point's own z-depth minus `tolerance_m` (nothing in between).
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    seen = np.zeros((len(views), len(pts)), bool)
    pixels = np.zeros((len(views), len(pts), 2))
    for k, view in enumerate(views):
        uv, z = project(pts, view.intrinsics, view.cam_to_world)
        w, h = view.size
        us, vs = uv[:, 0], uv[:, 1]
        inside = (z > view.min_depth) & (us >= 0) & (us < w) & (vs >= 0) & (vs < h)
        u = np.minimum(np.maximum(us.astype(int), 0), w - 1)  # np.clip, without its overhead
        v = np.minimum(np.maximum(vs.astype(int), 0), h - 1)
        np.logical_and(inside, view.depth[v, u] >= z - tolerance_m, out=seen[k])
        pixels[k] = uv
    return seen, pixels
