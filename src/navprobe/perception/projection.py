"""Image regions to world positions, with the view's depth and camera pose.

Shared by every detector: a detection's world position (Habitat world frame, metres)
is the median back-projection of its pixels that have a depth reading nearer than the
view's far limit (pixels at the far limit are "nothing seen there").
"""

from __future__ import annotations

import numpy as np

from navprobe.core.camera import backproject_pixels
from navprobe.core.observation import View

FAR_SHARE = 0.98  # depths at or beyond this share of max_depth count as no reading
MIN_PIXELS = 10  # fewer near pixels than this: no position
MAX_POINTS = 2000  # pixels back-projected per region (evenly subsampled)

Position = tuple[float, float, float]


def near_pixels(view: View, pixels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Whether a pixel's depth is nearer than the view's far limit: (H, W) bool, or (N,)
    bool at the `pixels` (rows, columns) when given."""
    depth = view.depth if pixels is None else view.depth[pixels]
    return depth < view.max_depth * FAR_SHARE


def box_mask(view: View, box: tuple[int, int, int, int]) -> np.ndarray:
    """(H, W) bool of the pixel box (x0, y0, x1, y1), end-exclusive, clipped to the image."""
    mask = np.zeros(view.depth.shape, bool)
    mask[max(box[1], 0) : max(box[3], 0), max(box[0], 0) : max(box[2], 0)] = True
    return mask


def region_position(view: View, mask: np.ndarray) -> Position | None:
    """World position (metres) of the masked pixels with a near depth reading, or None
    when fewer than `MIN_PIXELS` of them have one."""
    return pixels_position(view, *np.nonzero(mask & near_pixels(view)))


def pixels_position(view: View, vs: np.ndarray, us: np.ndarray) -> Position | None:
    """`region_position` of the near pixels at rows `vs`, columns `us` (integer arrays
    in row-major order, as `np.nonzero` gives them)."""
    if len(vs) < MIN_PIXELS:
        return None
    step = max(1, len(vs) // MAX_POINTS)
    vs, us = vs[::step], us[::step]
    z = view.depth[vs, us].astype(float)
    pts = backproject_pixels(us, vs, z, view.intrinsics, view.cam_to_world)
    return tuple(float(v) for v in np.median(pts, axis=0))
