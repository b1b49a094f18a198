"""Medial-axis skeleton of traversable space, with each point's clearance.

`medial_axis` is scikit-image's algorithm (`skimage.morphology.medial_axis`, same
output) with its two 512-entry neighbourhood tables built once per process: skimage
rebuilds them on every call (1,024 connected-component labellings, about 60 ms here,
more than the skeleton of a house's map itself).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy import ndimage
from skimage.morphology._skeletonize import _pattern_of, _table_lookup

from navprobe.mapping.grid import bbox

try:  # skimage >= 0.23
    from skimage.morphology._skeletonize_various_cy import _skeletonize_loop
except ImportError:  # pragma: no cover - older skimage
    from skimage.morphology._skeletonize_cy import _skeletonize_loop

TIE_SEED = 0  # medial_axis breaks ties at random: a fixed seed makes the skeleton repeatable
EIGHT = ndimage.generate_binary_structure(2, 2)


def skeleton_points(
    traversable: np.ndarray, cell_m: float, min_clearance_m: float,
    distance: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Medial-axis cells (K, 2) as (row, column) of a traversable mask whose clearance
    is >= `min_clearance_m`, and those clearances (K,), metres: the distance from the
    cell centre to the nearest non-traversable cell centre. `distance` is the distance
    transform of the mask over its box grown by one cell, when known (`Planner.distance`)."""
    window = bbox(traversable, pad=1)
    skel, dist = medial_axis(traversable[window], TIE_SEED, distance)
    clearance = dist * cell_m
    keep = skel & (clearance >= min_clearance_m)
    cells = np.argwhere(keep) + np.array([window[0].start, window[1].start])
    return cells, clearance[keep]


def medial_axis(image: np.ndarray, seed: int,
                distance: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The medial axis (H, W) bool of a binary image and its distance transform (H, W),
    cells, as `skimage.morphology.medial_axis(image, return_distance=True, rng=seed)`;
    `distance` is that transform when already known (not modified)."""
    keep_table, corner_table = _tables()
    masked = image.astype(bool)
    if distance is None:
        distance = ndimage.distance_transform_edt(masked)
    corner_score = _table_lookup(masked, corner_table)
    i, j = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    result = masked.copy()
    inner = distance[result]
    i = np.ascontiguousarray(i[result], dtype=np.intp)
    j = np.ascontiguousarray(j[result], dtype=np.intp)
    result = np.ascontiguousarray(result, np.uint8)
    tiebreaker = np.random.default_rng(seed).permutation(np.arange(masked.sum()))
    order = _lexsort3(tiebreaker, corner_score[masked], inner)
    _skeletonize_loop(result, i, j, np.ascontiguousarray(order, dtype=np.int32), keep_table)
    return result.astype(bool), distance


@functools.cache
def _tables() -> tuple[np.ndarray, np.ndarray]:
    """skimage's medial-axis tables: which centre pixels a 3x3 neighbourhood (index
    0..511) keeps (foreground, and removing it changes the connectivity or it has at
    most 2 set pixels), and each neighbourhood's cornerness (its background pixels)."""
    centre = (np.arange(512) & 2**4).astype(bool)
    splits = np.array([ndimage.label(_pattern_of(k), EIGHT)[1]
                       != ndimage.label(_pattern_of(k & ~(2**4)), EIGHT)[1]
                       for k in range(512)])  # fmt: skip
    thin = np.array([np.sum(_pattern_of(k)) < 3 for k in range(512)])
    keep = np.ascontiguousarray(centre & (splits | thin), dtype=np.uint8)
    corners = np.array([9 - np.sum(_pattern_of(k)) for k in range(512)])
    return keep, corners


def _lexsort3(tiebreaker: np.ndarray, corner: np.ndarray, distance: np.ndarray) -> np.ndarray:
    """`np.lexsort((tiebreaker, corner, distance))` for a permutation `tiebreaker` and
    non-negative integer `corner` scores: one sort of a single integer key (the rank of
    each distance, then the corner score, then the tiebreaker; all keys distinct, so the
    order is the same), twice as fast as three stable sorts."""
    n = len(distance)
    if n == 0:
        return np.zeros(0, np.intp)
    _, rank = np.unique(distance, return_inverse=True)
    span = int(corner.max()) + 1
    return np.argsort((rank.astype(np.int64) * span + corner) * n + tiebreaker)
