"""Frontier-Skeleton Sampling: labelled, visible, reachable waypoint candidates.

Anchors are frontier points (largest area first) and medial-axis skeleton points of
traversable space with enough clearance (largest first), each thinned by greedy
non-maximum suppression. For each anchor the planner gives a path from the agent; the
candidate is the farthest point along it, from min(path length, 4.5 m) back towards
the agent in 0.10 m steps, that is 0.4-4.5 m from the agent in a straight line and
visible in some view. Paths and candidates keep the agent radius from unexplored
cells as well as from obstacles: what lies there is unknown. Visibility is tested on
the candidate's ground point, its (x, z) at the agent's floor height, which is also
where its label is drawn. Candidates near a visited node (with a clear line between
them on the map) or near an earlier candidate are dropped.

VerticalMove: pass the cells of a staircase (e.g. `OccupancyMap.polygon_mask` of its
outline, or `pixel_mask` of detected stair pixels), reaching onto the floor at its
foot, as `extra_traversable`; nothing blocks there for this sampling. Candidates still
need a visible ground point, so on stairs seen from below they stop at the part of the
flight whose floor-height point is not hidden by the steps.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import View
from navprobe.mapping.config import FssConfig
from navprobe.mapping.grid import FloorGrid
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.planner import Planner
from navprobe.mapping.skeleton import skeleton_points
from navprobe.mapping.visibility import visible_pixels

Source = Literal["frontier", "skeleton", "stop"]


@dataclass(frozen=True, eq=False)
class Candidate:
    """A labelled waypoint: world position (x, y, z) with y the agent's floor height,
    metres; the walking distance along the planned path; and its pixel (u, v) in every
    view (by index) where it is visible."""

    label: int
    position: tuple[float, float, float]
    source: Source
    path_length: float
    pixels: dict[int, tuple[float, float]] = field(default_factory=dict)

    @property
    def views(self) -> tuple[int, ...]:
        """Indices of the views where the candidate is visible."""
        return tuple(self.pixels)


@dataclass(frozen=True)
class _Anchor:
    xz: np.ndarray
    source: Source


def sample_candidates(
    occupancy: OccupancyMap, views: Sequence[View], agent_pose: Pose,
    visited_nodes: Mapping[str, Sequence[float]] | None = None,
    config: FssConfig | None = None, extra_traversable: np.ndarray | None = None,
) -> list[Candidate]:  # fmt: skip
    """Up to `max_candidates` waypoint candidates labelled 1..N, frontier ones first.

    `visited_nodes` maps node ids to world positions (x, y, z); `extra_traversable` is a
    mask of the agent level's grid forced traversable (see the module notes).
    """
    search = CandidateSearch(occupancy, views, agent_pose, config, extra_traversable)
    return search.candidates(visited_nodes)


class CandidateSearch:
    """One FSS search at a pose: the planner, the anchors and each anchor's walked-back
    point, computed once (on first need) for every selection of candidates made from it
    (with and without the visited places, say); the map must not change meanwhile."""

    def __init__(self, occupancy: OccupancyMap, views: Sequence[View], agent_pose: Pose,
                 config: FssConfig | None = None,
                 extra_traversable: np.ndarray | None = None):  # fmt: skip
        self.cfg = config or FssConfig()
        self._occupancy, self._views, self._agent = occupancy, views, agent_pose.xyz
        self._grid, trav, self._planner = _search(occupancy, self._agent, self.cfg,
                                                  extra_traversable)  # fmt: skip
        self._anchors = _anchors(self._grid, trav, occupancy, self.cfg, self._planner.distance)
        self._found: list[Candidate | None] | None = None  # each anchor's walked-back point

    def candidates(self, visited_nodes: Mapping[str, Sequence[float]] | None = None,
                   ) -> list[Candidate]:  # fmt: skip
        """`sample_candidates`' candidates, away from `visited_nodes` (id -> world x, y, z)."""
        cfg, occupancy = self.cfg, self._occupancy
        level = occupancy.find_level(self._agent[1])
        visited = np.array([
            p for p in (visited_nodes or {}).values() if occupancy.find_level(p[1]) == level
        ], float).reshape(-1, 3)  # fmt: skip
        chosen: list[Candidate] = []
        for found in self._walked():
            if found is None or _crowded(found, chosen, visited, self._grid, cfg):
                continue
            chosen.append(found)
            if len(chosen) == cfg.max_candidates:
                break
        return _labelled(chosen)

    def _walked(self) -> list[Candidate | None]:
        """Each anchor's candidate (unlabelled), or None when no acceptable point leads
        there. The walk-back points of all anchors are tested for visibility at once
        (one `project` per view, not one per view and anchor)."""
        if self._found is None:
            cfg, paths = self.cfg, self._paths()
            walks = [None if p is None else _walk_points(p, cfg) for p in paths]
            points = [w[1] for w in walks if w is not None]
            seen = _visible_each(points, self._views, cfg.depth_tolerance_m)  # by their bytes
            self._found = [
                None if p is None
                else _walk_back(p, self._views, self._agent, a.source, cfg, seen, w)
                for p, w, a in zip(paths, walks, self._anchors, strict=True)
            ]  # fmt: skip
        return self._found

    def _paths(self) -> list[np.ndarray | None]:
        """Each anchor's planned path (K, 3) to the reachable cell nearest it (within
        `anchor_snap_m`), or None."""
        xz = np.array([a.xz for a in self._anchors]).reshape(-1, 2)
        goals = self._planner.snap_all(xz, self.cfg.anchor_snap_m)
        y = self._agent[1]
        snapped = np.array([[g[0], y, g[1]] for g in goals if g is not None]).reshape(-1, 3)
        paths = iter(self._planner.paths_to(snapped))
        return [None if g is None else next(paths) for g in goals]


def sample_stop_candidates(
    occupancy: OccupancyMap, views: Sequence[View], agent_pose: Pose,
    config: FssConfig | None = None, extra_traversable: np.ndarray | None = None,
) -> list[Candidate]:  # fmt: skip
    """Candidates for an approach before Stop, labelled 1..N nearest first: the points of
    a square lattice of `stop_spacing_m` around the agent, within `stop_range_m`, that
    are traversable and visible."""
    cfg = config or FssConfig()
    _, _, planner = _search(occupancy, agent_pose.xyz, cfg, extra_traversable)
    points = _lattice(agent_pose.xyz, cfg)
    seen, pixels = visible_pixels(points, views, cfg.depth_tolerance_m)
    chosen = []
    ks = np.flatnonzero(seen.any(axis=0))
    for k, path in zip(ks, planner.paths_to(points[ks]), strict=True):
        if path is not None:
            length = float(_arc_lengths(path)[-1])
            chosen.append(_candidate(points[k], "stop", length, seen[:, k], pixels[:, k]))
    return _labelled(chosen)


def _search(occupancy: OccupancyMap, agent: np.ndarray, cfg: FssConfig,
            extra: np.ndarray | None) -> tuple[FloorGrid, np.ndarray, Planner]:  # fmt: skip
    """The agent level's grid, its traversable cells kept off unexplored space, and the
    planner from the agent over them."""
    grid = occupancy.grid_for(agent[1])
    trav = occupancy.traversable(cfg.agent_radius_m, agent, extra, off_unexplored=True)
    return grid, trav, Planner(grid, trav, agent, cfg)


def _lattice(agent: np.ndarray, cfg: FssConfig) -> np.ndarray:
    """Points (N, 3) of the square lattice around the agent within the stop range, nearest
    first, the agent's own point excluded."""
    n = int(cfg.stop_range_m // cfg.stop_spacing_m)
    steps = np.arange(-n, n + 1) * cfg.stop_spacing_m
    dx, dz = (a.ravel() for a in np.meshgrid(steps, steps))
    r = np.hypot(dx, dz)
    order = np.argsort(r, kind="stable")
    order = order[(r[order] > 0) & (r[order] <= cfg.stop_range_m)]
    return agent + np.column_stack([dx, np.zeros_like(dx), dz])[order]


# -- anchors --------------------------------------------------------------------------------
def _anchors(grid: FloorGrid, trav: np.ndarray, occupancy: OccupancyMap, cfg: FssConfig,
             distance: np.ndarray) -> list[_Anchor]:  # fmt: skip
    """Frontier anchors by area, then skeleton anchors by clearance, each suppressed
    (`distance`: the planner's distance transform of `trav`)."""
    fronts = np.array([f.point for f in occupancy.frontiers(grid)]).reshape(-1, 2)
    cells, clearance = skeleton_points(trav, grid.cell_m, cfg.skeleton_clearance_m, distance)
    skel = grid.centers(cells[np.argsort(-clearance, kind="stable")])
    return [_Anchor(p, "frontier") for p in _suppress(fronts, cfg, cfg.max_frontier_anchors)] + [
        _Anchor(p, "skeleton") for p in _suppress(skel, cfg, cfg.max_skeleton_anchors)
    ]


def _suppress(points: np.ndarray, cfg: FssConfig, limit: int) -> list[np.ndarray]:
    """Greedy non-maximum suppression of points (N, 2) in priority order: a point is kept
    when no point kept before it lies within `anchor_nms_m`, at most `limit` of them."""
    kept: list[np.ndarray] = []
    alive = np.ones(len(points), bool)
    start = 0
    while len(kept) < limit:
        left = np.flatnonzero(alive[start:])
        if left.size == 0:
            break
        k = start + int(left[0])
        kept.append(points[k])
        d = np.hypot(*(points[k + 1 :] - points[k]).T)
        alive[k + 1 :] &= d >= cfg.anchor_nms_m
        start = k + 1
    return kept


# -- candidates -----------------------------------------------------------------------------
def _walk_back(path: np.ndarray, views: Sequence[View], agent: np.ndarray, source: Source,
               cfg: FssConfig, seen_before: dict[bytes, tuple] | None = None,
               walk: tuple[np.ndarray, np.ndarray] | None = None) -> Candidate | None:  # fmt: skip
    """The farthest acceptable point along `path`, unlabelled. `seen_before` keeps the
    visibility of the points tested (by their bytes): paths to anchors in one direction
    share their first metres, so their walk-back points are often the same. `walk` is
    `_walk_points` of the path when already known."""
    s, points = _walk_points(path, cfg) if walk is None else walk
    d = np.linalg.norm((points - agent)[:, [0, 2]], axis=1)
    key = points.tobytes()
    if seen_before is not None and key in seen_before:
        seen, pixels = seen_before[key]
    else:
        seen, pixels = visible_pixels(points, views, cfg.depth_tolerance_m)
        if seen_before is not None:
            seen_before[key] = (seen, pixels)
    ok = np.flatnonzero((d >= cfg.distance_m[0]) & (d <= cfg.distance_m[1]) & seen.any(axis=0))
    if ok.size == 0:
        return None
    k = ok[0]
    return _candidate(points[k], source, float(s[k]), seen[:, k], pixels[:, k])


def _walk_points(path: np.ndarray, cfg: FssConfig) -> tuple[np.ndarray, np.ndarray]:
    """Distances s (K,) along a path (K', 3), from min(its length, `max_walk_m`) down to
    0 in `walk_step_m` steps, and the path's world points (K, 3) there."""
    cum = _arc_lengths(path)
    s = np.arange(min(cum[-1], cfg.max_walk_m), -1e-9, -cfg.walk_step_m)
    return s, np.column_stack([np.interp(s, cum, path[:, i]) for i in range(3)])


def _visible_each(point_sets: list[np.ndarray], views: Sequence[View],
                  tolerance_m: float) -> dict[bytes, tuple[np.ndarray, np.ndarray]]:  # fmt: skip
    """`visible_pixels` of each set of world points (K, 3), by its bytes, from one call on
    them all: a point's projection does not depend on the other points of a call of two
    points or more (the BLAS product's rows; a single point takes another routine, so a
    set of one is tested alone)."""
    sets = {p.tobytes(): p for p in point_sets}
    out = {key: visible_pixels(p, views, tolerance_m) for key, p in sets.items() if len(p) == 1}
    batch = {key: p for key, p in sets.items() if len(p) > 1}
    if batch:
        seen, pixels = visible_pixels(np.concatenate(list(batch.values())), views, tolerance_m)
        end = 0
        for key, p in batch.items():
            end += len(p)
            out[key] = (seen[:, end - len(p) : end], pixels[:, end - len(p) : end])
    return out


def _crowded(c: Candidate, chosen: list[Candidate], visited: np.ndarray, grid: FloorGrid,
             cfg: FssConfig) -> bool:  # fmt: skip
    """Near an earlier candidate, or near a visited node (world points (V, 3)) with a clear
    line to it."""
    p = np.asarray(c.position)
    if chosen and (_dist(p, np.array([o.position for o in chosen])) < cfg.min_separation_m).any():
        return True
    near = visited[_dist(p, visited) < cfg.visited_radius_m]
    return any(grid.line_is_clear(p[[0, 2]], v[[0, 2]]) for v in near)


def _candidate(p: np.ndarray, source: Source, length: float, seen: np.ndarray,
               pixels: np.ndarray) -> Candidate:  # fmt: skip
    """An unlabelled candidate at `p`, visible in the views where `seen` (V,) holds, at
    `pixels` (V, 2)."""
    uv = {int(k): (float(pixels[k, 0]), float(pixels[k, 1])) for k in np.flatnonzero(seen)}
    return Candidate(0, (float(p[0]), float(p[1]), float(p[2])), source, length, uv)


def _labelled(candidates: list[Candidate]) -> list[Candidate]:
    return [replace(c, label=k) for k, c in enumerate(candidates, start=1)]


def _arc_lengths(path: np.ndarray) -> np.ndarray:
    """Distance (K,) along a path (K, 3) from its start to each of its points."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def _dist(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Horizontal distances (N,) from a world point (x, y, z) to world points (N, 3)."""
    return np.hypot(a[0] - b[:, 0], a[2] - b[:, 2])
