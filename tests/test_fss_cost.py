"""Frontier-Skeleton Sampling's shortcuts (issue 24 item 4) give the results of the plain
computations they replace, on maps of built-in episodes. Exact equality throughout (no
tolerance): the scripted results must not move."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from navprobe.mapping.config import FssConfig
from navprobe.mapping.fss import CandidateSearch, _crowded, _visible_each, _walk_back
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.planner import Planner
from navprobe.mapping.skeleton import skeleton_points
from navprobe.mapping.visibility import visible_pixels
from route_panoramas import route_panoramas


@pytest.fixture(scope="module")
def places():
    """(map, panorama, earlier poses) at the first three places of a VLN episode and two
    of an ObjectNav one (320x180 views), each map holding its episode's panoramas so far."""
    out = []
    for panoramas in route_panoramas(11):
        occupancy = OccupancyMap()
        for k, pano in enumerate(panoramas):
            occupancy.integrate_views(pano.views, pano.pose)
            out.append((_copy(occupancy), pano, [p.pose.position for p in panoramas[:k]]))
    return out


def _copy(occupancy: OccupancyMap) -> OccupancyMap:
    return pickle.loads(pickle.dumps(occupancy))


def test_candidates_are_those_of_each_anchor_walked_alone(places) -> None:
    checked = 0
    for occupancy, pano, _ in places:
        search = CandidateSearch(occupancy, pano.views, pano.pose)
        agent, cfg = pano.pose.xyz, search.cfg
        for anchor, got in zip(search._anchors, search._walked(), strict=True):
            goal = search._planner.snap(anchor.xz, cfg.anchor_snap_m)
            path = (
                None
                if goal is None
                else search._planner.path_to(np.array([goal[0], agent[1], goal[1]]))
            )
            want = None if path is None else _walk_back(path, pano.views, agent, anchor.source, cfg)
            assert (got is None) == (want is None)
            if got is not None:
                checked += 1
                assert (got.position, got.path_length, got.pixels, got.source) == (
                    want.position, want.path_length, want.pixels, want.source)  # fmt: skip
    assert checked >= 40


def test_point_sets_seen_at_once_are_each_seen_alone(places) -> None:
    """This rests on the BLAS product giving a row the same bits whatever the other rows
    of a call of two or more (so with the OpenBLAS of numpy's wheels here; one row takes
    another routine). Under a BLAS where it does not hold, FSS's batched candidates
    would differ from one-at-a-time ones in the last bits of their pixels, and this
    test fails to say so."""
    pano = places[2][1]
    rng = np.random.default_rng(3)
    sets = [
        pano.pose.xyz + rng.uniform(-4, 4, (n, 3)) * [1, 0.1, 1] for n in rng.integers(1, 50, 40)
    ]
    sets += [sets[5], *(p[:1] for p in sets[:20])]  # a repeated set, sets of one point
    got = _visible_each(sets, pano.views, 0.1)
    assert len(got) == len(sets) - 1
    for p in sets:
        seen, pixels = visible_pixels(p, pano.views, 0.1)
        assert np.array_equal(got[p.tobytes()][0], seen) and np.array_equal(
            got[p.tobytes()][1], pixels
        )


def test_the_skeleton_from_the_planners_distances_is_its_own(places) -> None:
    cfg = FssConfig()
    for occupancy, pano, _ in places:
        trav = occupancy.traversable(cfg.agent_radius_m, pano.pose.xyz, off_unexplored=True)
        planner = Planner(occupancy.grid, trav, pano.pose.xyz, cfg)
        got = skeleton_points(trav, 0.05, cfg.skeleton_clearance_m, planner.distance)
        want = skeleton_points(trav, 0.05, cfg.skeleton_clearance_m)
        assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
        assert len(want[0]) > 20


def reference_snap(planner: Planner, xz: np.ndarray, max_m: float) -> np.ndarray | None:
    """`Planner.snap` as it was: one window of cells, its reached ones in row-major order."""
    r = math.ceil(max_m / planner.grid.cell_m) + 1
    row, col = planner.grid.cells(xz)[0]
    window = (slice(max(row - r, 0), max(row + r + 1, 0)),
              slice(max(col - r, 0), max(col + r + 1, 0)))  # fmt: skip
    near = planner._reached_at[window].ravel()
    near = near[near >= 0]
    if near.size == 0:
        return None
    d = np.linalg.norm(planner._reached[near] - xz, axis=1)
    k = int(np.argmin(d))
    return planner._reached[near[k]] if d[k] <= max_m else None


def reference_path(planner: Planner, goal: np.ndarray) -> np.ndarray | None:
    """`Planner.path_to` as it was: the predecessors from the goal's node, one path."""
    cell = planner.grid.cells(goal[[0, 2]])
    if not planner.grid.inside(cell)[0]:
        return None
    node = int(planner._index[cell[0, 0], cell[0, 1]])
    if node < 0 or not np.isfinite(planner._dist[node]):
        return None
    nodes = [node]
    while planner._pred[nodes[-1]] >= 0:
        nodes.append(int(planner._pred[nodes[-1]]))
    xz = planner.grid.centers(planner._cells[nodes[::-1]])
    return np.column_stack([xz[:, 0], np.full(len(xz), planner.y), xz[:, 1]])


def test_snaps_and_paths_at_once_are_each_alone(places) -> None:
    rng = np.random.default_rng(5)
    snapped = reached = missed = 0
    for occupancy, pano, _ in places[::2]:
        search = CandidateSearch(occupancy, pano.views, pano.pose)
        planner, y = search._planner, pano.pose.xyz[1]
        lo, hi = planner._reached.min(axis=0) - 1, planner._reached.max(axis=0) + 1
        corners = planner._reached[::50] + planner.grid.cell_m / 2  # ties between cells
        xz = np.concatenate([[a.xz for a in search._anchors], rng.uniform(lo, hi, (150, 2)),
                             corners, [[1e3, 1e3], [-1e3, 0.0]]])  # fmt: skip
        for p, got in zip(xz, planner.snap_all(xz, 0.5), strict=True):
            want = reference_snap(planner, p, 0.5)
            assert (got is None) == (want is None) and (got is None or np.array_equal(got, want))
            snapped += got is not None
            missed += got is None
        goals = np.column_stack([xz[:, 0], np.full(len(xz), y), xz[:, 1]])
        for goal, got in zip(goals, planner.paths_to(goals), strict=True):
            want = reference_path(planner, goal)
            assert (got is None) == (want is None) and (got is None or np.array_equal(got, want))
            reached += got is not None
    assert snapped > 100 and reached > 100 and missed > 10


def reference_crowded(c, chosen, visited, grid, cfg) -> bool:
    """`_crowded` as it was: one distance (and line) at a time."""
    p = np.asarray(c.position)
    dist = lambda a, b: float(np.hypot(a[0] - b[0], a[2] - b[2]))  # noqa: E731
    if any(dist(p, np.asarray(o.position)) < cfg.min_separation_m for o in chosen):
        return True
    return any(
        dist(p, v) < cfg.visited_radius_m
        and bool((grid.free & ~grid.obstacle)[_line(grid, p[[0, 2]], v[[0, 2]])].all())
        for v in visited
    )


def _line(grid, a_xz, b_xz):
    """The cells of `FloorGrid.line_is_clear`'s segment, as an index (all inside here)."""
    a, b = grid.cells(a_xz)[0], grid.cells(b_xz)[0]
    line = np.round(np.linspace(a, b, int(np.abs(b - a).max()) + 1)).astype(int)
    assert grid.inside(line).all()
    return line[:, 0], line[:, 1]


def test_crowding_is_the_one_at_a_time_test(places) -> None:
    rng = np.random.default_rng(7)
    verdicts = []
    for occupancy, pano, earlier in places:
        search = CandidateSearch(occupancy, pano.views, pano.pose)
        found = [c for c in search._walked() if c is not None]
        reached = search._planner._reached
        picks = reached[rng.integers(0, len(reached), 30)]
        visited = np.array([*earlier, *np.insert(picks, 1, pano.pose.xyz[1], axis=1)])
        for k, c in enumerate(found):
            chosen = found[:k:2]
            for seen in (visited, visited[:0]):
                got = _crowded(c, chosen, seen, occupancy.grid, search.cfg)
                assert got == reference_crowded(c, chosen, seen, occupancy.grid, search.cfg)
                verdicts.append(got)
    assert 20 < sum(verdicts) < len(verdicts) - 20
