"""Episode navigation metrics as defined by VLN-CE and habitat-lab.

Frame: Habitat world frame (y up). Positions are 3-D points in metres; every distance,
path length and DTW cost is in metres. SR/OSR/SPL/nDTW/SDTW are unitless in [0, 1].

Pure functions of positions and distances (numpy, fastdtw), below both the simulator
that scores its own episodes (`sim.oracle`) and the evaluation that reports them.
"""

from __future__ import annotations

import math

import numpy as np
from fastdtw import fastdtw
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def _as_array(value: ArrayLike, name: str) -> FloatArray:
    """`value` as a float64 array, or ValueError naming `name`."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric and rectangular: {exc}") from exc


def _as_positions(value: ArrayLike, name: str) -> FloatArray:
    """Validated (N, 3) array of world-frame positions (metres), N >= 1."""
    arr = _as_array(value, name)
    if arr.ndim >= 1 and arr.shape[0] == 0:
        raise ValueError(f"{name} is empty; it needs at least one 3-D position")
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3) (3-D positions), got {arr.shape}")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or infinite coordinates")
    return arr


def _as_distances(value: ArrayLike, name: str, length: int) -> FloatArray:
    """Validated 1-D array of `length` finite, non-negative distances (metres)."""
    arr = _as_array(value, name)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {arr.shape}")
    if arr.shape[0] != length:
        raise ValueError(f"{name} has {arr.shape[0]} values but path has {length} positions")
    if not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or infinite values")
    if (arr < 0).any():
        raise ValueError(f"{name} contains negative distances")
    return arr


def _check_success_distance(value: float) -> float:
    """`value` as a float if it is a finite radius > 0 (metres)."""
    radius = float(value)
    if not math.isfinite(radius) or radius <= 0.0:
        raise ValueError(f"success_distance must be a finite number > 0, got {value!r}")
    return radius


def _drop_consecutive_duplicates(path: FloatArray) -> FloatArray:
    """`path` without positions exactly equal to their predecessor (as VLN-CE's NDTW)."""
    keep = np.ones(path.shape[0], dtype=bool)
    keep[1:] = (path[1:] != path[:-1]).any(axis=1)
    return path[keep]


def _euclidean(a: FloatArray, b: FloatArray) -> float:
    """Euclidean distance (metres) between two points, the point cost VLN-CE gives fastdtw."""
    return float(np.linalg.norm(b - a))


def _exact_dtw(a: FloatArray, b: FloatArray) -> float:
    """Exact DTW cost (metres) with euclidean point cost and steps (1,0), (0,1), (1,1)."""
    n, m = a.shape[0], b.shape[0]
    cost = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    acc = np.full((n + 1, m + 1), np.inf)
    acc[0, 0] = 0.0
    # Cells on one anti-diagonal depend only on the two previous ones: sweep diagonals.
    for s in range(2, n + m + 1):
        i = np.arange(max(1, s - m), min(n, s - 1) + 1)
        j = s - i
        best = np.minimum(np.minimum(acc[i - 1, j], acc[i, j - 1]), acc[i - 1, j - 1])
        acc[i, j] = cost[i - 1, j - 1] + best
    return float(acc[n, m])


def dtw_distance(path: ArrayLike, reference: ArrayLike, exact: bool = False) -> float:
    """DTW cost (metres) between two 3-D position sequences, without deduplication.

    exact=False uses `fastdtw` (radius 1, euclidean), as VLN-CE does; exact=True runs the
    full O(N*M) dynamic programme, whose cost is never larger than fastdtw's.
    """
    a = _as_positions(path, "path")
    b = _as_positions(reference, "reference")
    if exact:
        return _exact_dtw(a, b)
    return float(fastdtw(a, b, dist=_euclidean)[0])


def path_length(path: ArrayLike) -> float:
    """Sum of euclidean distances (metres) between consecutive 3-D positions of `path`."""
    arr = _as_positions(path, "path")
    return float(np.linalg.norm(np.diff(arr, axis=0), axis=1).sum())


def ndtw(
    path: ArrayLike,
    reference: ArrayLike,
    success_distance: float = 3.0,
    exact: bool = False,
) -> float:
    """Normalised DTW: exp(-DTW(path, reference) / (len(reference) * success_distance)).

    Consecutive duplicate positions of `path` are dropped first, as in VLN-CE; the
    reference is used as given. `success_distance` is in metres.
    """
    radius = _check_success_distance(success_distance)
    agent = _drop_consecutive_duplicates(_as_positions(path, "path"))
    ref = _as_positions(reference, "reference")
    return math.exp(-dtw_distance(agent, ref, exact=exact) / (ref.shape[0] * radius))


def _spl(success: float, start_distance: float, length: float) -> float:
    """Success weighted by path length; equals `success` when both lengths are zero."""
    denominator = max(start_distance, length)
    if success == 0.0 or denominator == 0.0:
        return success
    return success * start_distance / denominator


def _goal_metrics(
    path: ArrayLike,
    goal_distances: ArrayLike,
    stop_called: bool,
    success_distance: float,
) -> tuple[FloatArray, FloatArray, float, float]:
    """Validated path and goal distances, habitat-lab success and path length (metres)."""
    radius = _check_success_distance(success_distance)
    positions = _as_positions(path, "path")
    distances = _as_distances(goal_distances, "goal_distances", positions.shape[0])
    success = float(bool(stop_called) and distances[-1] < radius)
    return positions, distances, success, path_length(positions)


def vln_episode_metrics(
    path: ArrayLike,
    reference: ArrayLike,
    goal_distances: ArrayLike,
    stop_called: bool,
    success_distance: float = 3.0,
) -> dict[str, float]:
    """VLN-CE episode metrics: ne, osr, success, spl, ndtw, sdtw, path_length.

    `path` holds the agent's world-frame positions (metres) after every step, starting at
    the start position; `reference` the dense ground-truth locations; `goal_distances`
    the geodesic distance (metres) to the goal at each position of `path`.
    """
    positions, distances, success, length = _goal_metrics(
        path, goal_distances, stop_called, success_distance
    )
    ndtw_value = ndtw(positions, reference, success_distance)
    return {
        "ne": float(distances[-1]),
        "osr": float((distances < success_distance).any()),
        "success": success,
        "spl": _spl(success, float(distances[0]), length),
        "ndtw": ndtw_value,
        "sdtw": success * ndtw_value,
        "path_length": length,
    }


def objectnav_episode_metrics(
    path: ArrayLike,
    goal_distances: ArrayLike,
    stop_called: bool,
    success_distance: float = 1.0,
) -> dict[str, float]:
    """habitat-lab ObjectNav episode metrics: success, spl, dtg (distance to goal, metres).

    `goal_distances` is the geodesic distance (metres) to the nearest goal view point at
    each world-frame position of `path`.
    """
    _, distances, success, length = _goal_metrics(
        path, goal_distances, stop_called, success_distance
    )
    return {
        "success": success,
        "spl": _spl(success, float(distances[0]), length),
        "dtg": float(distances[-1]),
    }
