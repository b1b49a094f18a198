"""Work a decision reuses instead of redoing gives what redoing it gives."""

from __future__ import annotations

import dataclasses

import numpy as np

from navprobe.mapping.config import FssConfig
from navprobe.mapping.frontiers import find_frontiers
from navprobe.mapping.fss import CandidateSearch, sample_candidates
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.planner import Planner
from test_mapping import cases, map_of


def test_one_search_selects_as_separate_samplings() -> None:
    case = cases()[1]
    views, pose, cfg = case.pano.views, case.pano.pose, FssConfig(agent_radius_m=case.radius)
    alone = sample_candidates(case.occupancy, views, pose, config=cfg)
    visited = {"n0": alone[0].position, "n1": alone[-1].position}
    search = CandidateSearch(case.occupancy, views, pose, cfg)
    for chosen in (visited, None, visited):
        want = sample_candidates(case.occupancy, views, pose, chosen, cfg)
        got = search.candidates(chosen)
        assert [dataclasses.astuple(c) for c in got] == [dataclasses.astuple(c) for c in want]


def test_snap_takes_the_nearest_reachable_cell_within_reach() -> None:
    case = cases()[0]
    grid = case.occupancy.grid
    trav = case.occupancy.traversable(case.radius)
    planner = Planner(grid, trav, case.pano.pose.xyz, FssConfig())
    reached = grid.centers(np.argwhere(planner.reachable))
    rng = np.random.default_rng(0)
    lo, hi = reached.min(axis=0) - 1.0, reached.max(axis=0) + 1.0
    for xz in rng.uniform(lo, hi, (200, 2)):
        d = np.linalg.norm(reached - xz, axis=1)
        want = reached[np.argmin(d)] if d.min() <= 0.5 else None
        got = planner.snap(xz, 0.5)
        assert (got is None and want is None) or np.array_equal(got, want)


def test_map_pictures_follow_the_cells_even_when_written_directly() -> None:
    case = cases()[0]
    occupancy = map_of(case.pano, OccupancyMap())
    first = occupancy.bev_image()
    first[:] = 0  # the caller's copy: drawing on it changes nothing kept
    again = occupancy.bev_image()
    assert again.flags.writeable and not np.array_equal(again, first)
    grid = occupancy.grid
    assert len(occupancy.frontiers()) == len(find_frontiers(grid, occupancy.config))
    grid.free[:] = True  # no unexplored cell left: no frontier, and a lighter picture
    assert occupancy.frontiers() == [] and find_frontiers(grid, occupancy.config) == []
    assert not np.array_equal(occupancy.bev_image(), again)
