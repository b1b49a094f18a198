"""Tests for navprobe.metrics (VLN-CE / habitat-lab definitions, metres, y up)."""

from __future__ import annotations

import gzip
import json
import math

import numpy as np
import pytest
from fastdtw import dtw as fastdtw_exact_dtw
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.distance import euclidean

from navprobe.metrics import (
    dtw_distance,
    ndtw,
    objectnav_episode_metrics,
    path_length,
    vln_episode_metrics,
)
from r2r_sample import SAMPLE_GT

GT_FILE = SAMPLE_GT

# Reference along +x, 1 m apart, and the same points shifted 1 m along +z.
REF3 = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
OFFSET3 = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]]


def _line(n: int) -> list[list[float]]:
    """n positions along +x, 1 m apart, at floor height 0."""
    return [[float(i), 0.0, 0.0] for i in range(n)]


# --- VLN episode metrics ---------------------------------------------------------------


def test_straight_path_overshoots_goal_but_stops_within_radius() -> None:
    # Goal at x=2; the agent walks 4 m to x=4 and stops 2 m from the goal.
    path = _line(5)
    m = vln_episode_metrics(path, path, [2.0, 1.0, 0.0, 1.0, 2.0], stop_called=True)
    assert m["ne"] == 2.0
    assert m["success"] == 1.0
    assert m["osr"] == 1.0
    assert m["path_length"] == pytest.approx(4.0)
    assert m["spl"] == pytest.approx(2.0 / 4.0)
    assert m["ndtw"] == pytest.approx(1.0)
    assert m["sdtw"] == pytest.approx(1.0)


def test_straight_path_shorter_than_start_distance_has_spl_one() -> None:
    path = _line(5)
    m = vln_episode_metrics(path, path, [6.0, 5.0, 4.0, 3.0, 2.0], stop_called=True)
    assert m["success"] == 1.0
    assert m["spl"] == pytest.approx(1.0)  # d0 / max(d0, L) = 6 / max(6, 4)


def test_spl_when_path_longer_than_start_distance() -> None:
    # Legs of 3, 4 and 2 m: L = 9 m; goal at (4, 0, 0) in open space, d0 = 4 m.
    path = [[0, 0, 0], [0, 0, 3], [4, 0, 3], [4, 0, 1]]
    m = vln_episode_metrics(path, path, [4.0, 5.0, 3.0, 1.0], stop_called=True)
    assert m["path_length"] == pytest.approx(9.0)
    assert m["success"] == 1.0
    assert m["spl"] == pytest.approx(4.0 / 9.0)


def test_passes_near_goal_but_stops_outside() -> None:
    path = _line(5)
    m = vln_episode_metrics(path, REF3, [6.0, 4.0, 2.0, 4.0, 6.0], stop_called=True)
    assert m["osr"] == 1.0
    assert m["success"] == 0.0
    assert m["ne"] == 6.0
    assert m["spl"] == 0.0
    assert m["sdtw"] == 0.0
    assert 0.0 < m["ndtw"] < 1.0


def test_stop_not_called_is_failure_even_at_goal() -> None:
    path = _line(3)
    m = vln_episode_metrics(path, path, [2.0, 1.0, 0.0], stop_called=False)
    assert m["success"] == 0.0
    assert m["osr"] == 1.0
    assert m["spl"] == 0.0
    assert m["sdtw"] == 0.0
    assert m["ndtw"] == pytest.approx(1.0)


def test_success_threshold_is_strict() -> None:
    path = _line(2)
    at_radius = vln_episode_metrics(path, path, [5.0, 3.0], stop_called=True)
    assert at_radius["success"] == 0.0
    assert at_radius["osr"] == 0.0
    inside = vln_episode_metrics(path, path, [5.0, math.nextafter(3.0, 0.0)], stop_called=True)
    assert inside["success"] == 1.0
    assert inside["osr"] == 1.0


def test_spl_without_motion_at_goal_avoids_division_by_zero() -> None:
    m = vln_episode_metrics([[1.0, 0.0, 2.0]], [[1.0, 0.0, 2.0]], [0.0], stop_called=True)
    assert m["spl"] == 1.0
    assert m["path_length"] == 0.0


def test_metric_keys_and_float_values() -> None:
    m = vln_episode_metrics(np.array(OFFSET3), np.array(REF3), np.array([2.0, 1.0, 0.5]), True)
    assert set(m) == {"ne", "osr", "success", "spl", "ndtw", "sdtw", "path_length"}
    assert all(type(v) is float for v in m.values())
    assert m["sdtw"] == pytest.approx(math.exp(-1.0 / 3.0))


def test_lists_and_arrays_give_the_same_result() -> None:
    goal = [3.5, 2.5, 1.5]
    from_lists = vln_episode_metrics(OFFSET3, REF3, goal, True)
    from_arrays = vln_episode_metrics(np.array(OFFSET3), np.array(REF3), np.array(goal), True)
    assert from_lists == from_arrays


# --- path length ---------------------------------------------------------------------


def test_path_length_uses_all_three_axes() -> None:
    assert path_length([[0, 0, 0], [3, 4, 0], [3, 4, 12]]) == pytest.approx(17.0)
    assert path_length([[1, 2, 3]]) == 0.0


# --- nDTW -----------------------------------------------------------------------------


@pytest.mark.parametrize("exact", [False, True])
def test_ndtw_identical_path_is_one(exact: bool) -> None:
    assert ndtw(_line(7), _line(7), exact=exact) == 1.0


@pytest.mark.parametrize("exact", [False, True])
def test_ndtw_constant_one_metre_offset(exact: bool) -> None:
    # Every point pair is >= 1 m apart and the diagonal costs 3 x 1 m: DTW = 3 m.
    assert dtw_distance(OFFSET3, REF3, exact=exact) == pytest.approx(3.0)
    assert ndtw(OFFSET3, REF3, exact=exact) == pytest.approx(math.exp(-3.0 / (3 * 3.0)))


@pytest.mark.parametrize("exact", [False, True])
def test_ndtw_shorter_path(exact: bool) -> None:
    # Path skips the middle reference point: best alignment costs 1 m.
    path = [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]
    assert ndtw(path, REF3, exact=exact) == pytest.approx(math.exp(-1.0 / 9.0))


def test_ndtw_uses_success_distance_in_normaliser() -> None:
    assert ndtw(OFFSET3, REF3, success_distance=1.5) == pytest.approx(math.exp(-3.0 / 4.5))


@pytest.mark.parametrize("exact", [False, True])
def test_consecutive_duplicates_do_not_change_ndtw(exact: bool) -> None:
    repeated = [OFFSET3[0], OFFSET3[0], OFFSET3[1], OFFSET3[1], OFFSET3[1], OFFSET3[2]]
    assert dtw_distance(repeated, REF3, exact=exact) > 3.0  # duplicates would cost 1 m each
    assert ndtw(repeated, REF3, exact=exact) == ndtw(OFFSET3, REF3, exact=exact)


def test_non_consecutive_revisits_are_kept() -> None:
    # A -> B -> A against a 2-point reference 1 m away: DTW = 1 + 1 + sqrt(2) m.
    path = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 0.0, 1.0]]
    ref = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]
    expected = math.exp(-(2.0 + math.sqrt(2.0)) / (2 * 3.0))
    assert ndtw(path, ref, exact=True) == pytest.approx(expected)


def test_exact_dtw_matches_reference_dp_on_random_paths() -> None:
    rng = np.random.default_rng(7)
    for n, m in [(1, 1), (1, 6), (9, 1), (12, 30), (41, 17)]:
        a = rng.normal(size=(n, 3)).cumsum(axis=0)
        b = rng.normal(size=(m, 3)).cumsum(axis=0)
        expected = fastdtw_exact_dtw(a, b, dist=euclidean)[0]
        assert dtw_distance(a, b, exact=True) == pytest.approx(expected, rel=1e-12)


def test_exact_dtw_handles_long_paths() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(scale=0.25, size=(500, 3)).cumsum(axis=0)
    b = rng.normal(scale=0.25, size=(200, 3)).cumsum(axis=0)
    exact = dtw_distance(a, b, exact=True)
    assert 0.0 < exact <= dtw_distance(a, b) * (1 + 1e-12)


_paths = st.integers(1, 24).flatmap(
    lambda n: arrays(np.float64, (n, 3), elements=st.floats(-20.0, 20.0, width=32))
)


@settings(max_examples=60, deadline=None, database=None)
@given(path=_paths, reference=_paths)
def test_exact_dtw_never_exceeds_fastdtw(path: np.ndarray, reference: np.ndarray) -> None:
    exact = dtw_distance(path, reference, exact=True)
    fast = dtw_distance(path, reference)
    assert exact <= fast + 1e-9 * max(1.0, fast)
    assert ndtw(path, reference, exact=True) >= ndtw(path, reference) - 1e-12


# --- ObjectNav ------------------------------------------------------------------------


def test_objectnav_success_and_spl() -> None:
    path = [[0, 0, 0], [0, 0, 3], [4, 0, 3]]  # L = 7 m
    m = objectnav_episode_metrics(path, [3.5, 2.0, 0.5], stop_called=True)
    assert m == {"success": 1.0, "spl": pytest.approx(3.5 / 7.0), "dtg": 0.5}


def test_objectnav_boundary_and_no_stop() -> None:
    path = _line(3)
    assert objectnav_episode_metrics(path, [2.0, 1.5, 1.0], True)["success"] == 0.0
    no_stop = objectnav_episode_metrics(path, [2.0, 1.0, 0.2], False)
    assert no_stop["success"] == 0.0
    assert no_stop["spl"] == 0.0
    assert no_stop["dtg"] == 0.2


# --- validation -----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "reference", "goal", "radius", "pattern"),
    [
        ([], REF3, [], 3.0, r"^path is empty"),
        (REF3, [], [1.0, 1.0, 1.0], 3.0, r"^reference is empty"),
        (REF3, REF3, [1.0, 1.0], 3.0, r"^goal_distances has 2 values but path has 3"),
        ([[0.0, 0.0], [1.0, 0.0]], REF3, [1.0, 1.0], 3.0, r"^path must have shape \(N, 3\)"),
        (REF3, [[0.0, 0.0, 0.0, 0.0]], [1.0] * 3, 3.0, r"^reference must have shape"),
        ([[0.0, math.nan, 0.0]], REF3, [1.0], 3.0, r"^path contains NaN"),
        (REF3, [[0.0, 0.0, math.nan]], [1.0] * 3, 3.0, r"^reference contains NaN"),
        (REF3, REF3, [1.0, math.nan, 1.0], 3.0, r"^goal_distances contains NaN"),
        (REF3, REF3, [1.0, -1.0, 1.0], 3.0, r"^goal_distances contains negative"),
        (REF3, REF3, [1.0] * 3, -1.0, r"^success_distance must be a finite number > 0"),
        (REF3, REF3, [1.0] * 3, 0.0, r"^success_distance must be a finite number > 0"),
        ([[0.0, 0.0, 0.0], [1.0]], REF3, [1.0, 1.0], 3.0, r"^path must be numeric"),
    ],
)
def test_vln_validation_errors(
    path: list, reference: list, goal: list, radius: float, pattern: str
) -> None:
    with pytest.raises(ValueError, match=pattern):
        vln_episode_metrics(path, reference, goal, True, success_distance=radius)


def test_ndtw_and_objectnav_validation_errors() -> None:
    with pytest.raises(ValueError, match=r"^success_distance"):
        ndtw(REF3, REF3, success_distance=math.nan)
    with pytest.raises(ValueError, match=r"^path is empty"):
        ndtw(np.zeros((0, 3)), REF3)
    with pytest.raises(ValueError, match=r"^goal_distances has 1 values but path has 3"):
        objectnav_episode_metrics(REF3, [1.0], True)
    with pytest.raises(ValueError, match=r"^success_distance"):
        objectnav_episode_metrics(REF3, [1.0] * 3, True, success_distance=-0.5)


# --- real VLN-CE ground truth ---------------------------------------------------------


def _sideways(locations: np.ndarray, offset: float) -> np.ndarray:
    """`locations` shifted `offset` metres horizontally, left of the start-to-end heading."""
    heading = locations[-1] - locations[0]
    lateral = np.array([heading[2], 0.0, -heading[0]])
    norm = np.linalg.norm(lateral)
    lateral = lateral / norm if norm > 0 else np.array([1.0, 0.0, 0.0])
    return locations + offset * lateral


def test_ndtw_on_real_r2r_ce_ground_truth() -> None:
    if not GT_FILE.exists():
        pytest.skip(f"{GT_FILE} not available")
    with gzip.open(GT_FILE, "rt") as f:
        gt = json.load(f)
    sample = [gt[key]["locations"] for key in sorted(gt, key=int)[::25]]
    assert len(sample) > 50
    for locations in sample:
        ref = np.asarray(locations)
        assert ndtw(locations, locations) == 1.0
        assert ndtw(locations, locations, exact=True) == 1.0
        shifted = _sideways(ref, 0.5)
        fast = ndtw(shifted, ref)
        exact = ndtw(shifted, ref, exact=True)
        # The point-by-point alignment costs 0.5 m per point, and the start pair alone
        # costs 0.5 m, so exp(-0.5 / 3) <= exact nDTW < 1; fastdtw can only be worse.
        assert math.exp(-0.5 / 3.0) - 1e-12 <= exact < 1.0
        assert 0.0 < fast <= exact + 1e-12
