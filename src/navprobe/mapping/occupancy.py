"""The agent's occupancy map: one `FloorGrid` per floor level, built from RGB-D views.

World frame: Habitat's (y up, metres); each level is a grid over the x-z plane at
20 px/m (0.05 m cells) that grows to cover what is seen. A level is keyed by the
agent's base height: a view taken more than 1.0 m from every known level's height
starts a new one, so floors never mix.

A view's depth is back-projected (every `stride`-th pixel, stride = width // 320); a
point's height is its y above the agent's base. Obstacles: points with z-depth in
(0.1, 4.9) m and height 0.2-1.0 m; for points more than 0.2 m below the floor (seen
down a stairwell), the place where their ray crossed the floor's height, since the
floor is missing there. Free: the cells swept by the 2-D rays from the camera to
every floor point (|height| < 0.2 m) and to every point where the depth saturates at
the camera's max depth, cut at 5 m. Points above 1.0 m (walls, ceiling) end no free
ray: the floor under a ray that passes above furniture is hidden. The agent's
footprint is free at every pose it integrates.

BEV image: world x to the right, world z downward, `bev_scale` pixels per cell.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TypeVar

import cv2
import numpy as np
from skimage.draw import polygon

from navprobe.core.camera import backproject
from navprobe.core.geometry import Pose, forward_vector
from navprobe.core.observation import View
from navprobe.drawing.marks import polyline
from navprobe.mapping.config import MapConfig
from navprobe.mapping.frontiers import Frontier, find_frontiers
from navprobe.mapping.grid import FloorGrid
from navprobe.mapping.rays import NEAR, RaySweep, reach_per_bin

UNEXPLORED, FREE, OBSTACLE = (128, 128, 128), (235, 235, 228), (45, 45, 50)
FRONTIER, AGENT = (0, 170, 210), (220, 30, 30)
CELL_COLOURS = np.array([UNEXPLORED, FREE, OBSTACLE, OBSTACLE], np.uint8)  # by free + 2 obstacle
ARROW_M = 0.6  # length of the agent's heading arrow on the BEV, metres
T = TypeVar("T")


class OccupancyMap:
    """Occupancy grids by floor level; the current level is that of the last pose seen."""

    def __init__(self, config: MapConfig | None = None):
        self.config = config or MapConfig()
        self.levels: list[FloorGrid] = []
        self.poses: list[Pose] = []  # every distinct pose integrated, in order
        self._current = 0
        self._memo = _LayerMemo()
        self._work: dict = {}  # the back-projection's buffers, reused view after view

    # -- levels ----------------------------------------------------------------------------
    def find_level(self, y: float) -> int | None:
        """Index of the level whose floor height is nearest the base height `y`, if within
        `level_gap_m`; None when no level is."""
        gaps = [abs(g.floor_y - y) for g in self.levels]
        if gaps and min(gaps) <= self.config.level_gap_m:
            return int(np.argmin(gaps))
        return None

    def level_for(self, y: float) -> int:
        """Index of the level of base height `y` (see `find_level`), adding a new level
        when none is near enough."""
        found = self.find_level(y)
        if found is not None:
            return found
        self.levels.append(FloorGrid(y, self.config.cell_m))
        return len(self.levels) - 1

    @property
    def level(self) -> int:
        """Index of the current level: that of the last integrated pose."""
        return self._current

    def grid_for(self, y: float) -> FloorGrid:
        """The grid of the level of base height `y` (see `level_for`)."""
        return self.levels[self.level_for(y)]

    @property
    def grid(self) -> FloorGrid:
        """The current level's grid."""
        if not self.levels:
            raise ValueError("the map is empty: integrate a view first")
        return self.levels[self._current]

    @property
    def pose(self) -> Pose:
        """The last integrated agent pose."""
        if not self.poses:
            raise ValueError("the map is empty: integrate a view first")
        return self.poses[-1]

    # -- integration -------------------------------------------------------------------------
    def integrate(self, view: View, agent_pose: Pose) -> None:
        """Add one RGB-D view taken with the agent's base at `agent_pose`."""
        self.integrate_views([view], agent_pose)

    def integrate_views(self, views: Sequence[View], agent_pose: Pose) -> None:
        """Add RGB-D views taken with the agent's base at `agent_pose` (a panorama's), the
        same cells as `integrate` of each in turn: the views are added one by one, but
        the cells around a camera centre they share are measured once (`RaySweep`)."""
        cfg, base = self.config, agent_pose.xyz
        seen = []  # per view: camera (x, z), free rays' ends, obstacles, bin, reach per bin
        for view in views:
            cam = view.position[[0, 2]]
            targets, obstacles, bin_rad = _observations(view, base[1], cfg, self._work)
            reach = reach_per_bin(cam, targets, bin_rad) if len(targets) else None
            seen.append((cam, targets, obstacles, bin_rad, reach))
        if not seen:
            return
        self._current = self.level_for(base[1])
        grid = self.grid
        if not self.poses or self.poses[-1] != agent_pose:
            self.poses.append(agent_pose)
        sweeps: list[RaySweep] = []
        for cam, targets, obstacles, bin_rad, reach in seen:
            parts = [targets, obstacles, cam[None], base[None, [0, 2]]]
            grid.cover(_lowest(parts) - cfg.margin_m, _highest(parts) + cfg.margin_m)
            if reach is not None:
                sweep = _sweep_for(sweeps, seen, cam, bin_rad, cfg.cell_m)
                grid.paint_mask(grid.free, *sweep.swept(reach))
            grid.paint(grid.obstacle, grid.cells(obstacles))
        grid.paint(grid.free, grid.disk(base[[0, 2]], cfg.footprint_m))

    def traversable(self, radius_m: float, at: np.ndarray | None = None,
                    extra: np.ndarray | None = None,
                    off_unexplored: bool = False) -> np.ndarray:  # fmt: skip
        """Cells of the level of `at` (world x, y, z; default: the last pose) that an agent
        of `radius_m` reaches from there (see `FloorGrid.traversable`); `extra` is a mask
        of that level's cells forced traversable."""
        p = self.pose.xyz if at is None else np.asarray(at, float)
        grid = self.grid_for(p[1])
        return grid.traversable(radius_m, p[[0, 2]], self.config.gap_fill_m, extra, off_unexplored)

    # -- regions forced traversable (VerticalMove) ------------------------------------------
    def polygon_mask(self, polygon_xz: np.ndarray) -> np.ndarray:
        """Cells of the current level whose centres lie inside a world polygon (K, 2) of
        (x, z) vertices, e.g. a staircase outline."""
        rc = self.grid.to_cells(polygon_xz) - 0.5  # skimage tests integer cell centres
        mask = np.zeros(self.grid.shape, bool)
        mask[polygon(rc[:, 0], rc[:, 1], self.grid.shape)] = True
        return mask

    def pixel_mask(self, view: View, pixels: np.ndarray, at_y: float | None = None) -> np.ndarray:
        """Cells of the current level (of base height `at_y`, metres, when given) under the
        pixels of a view where `pixels` (H, W) is True (their depth back-projected), e.g.
        detected stair pixels."""
        grid = self.grid if at_y is None else self.grid_for(at_y)
        pts = backproject(view.depth, view.intrinsics, view.cam_to_world)[pixels]
        mask = np.zeros(grid.shape, bool)
        grid.paint(mask, grid.cells(pts[:, [0, 2]]))
        return mask

    # -- pictures ------------------------------------------------------------------------------
    def frontiers(self, grid: FloorGrid | None = None) -> list[Frontier]:
        """`find_frontiers` of a level's grid (default: the current level's), computed once
        while its cells stay the same."""
        grid = grid if grid is not None else self.grid
        return list(
            self._memo.get("frontiers", grid, (), lambda: find_frontiers(grid, self.config))
        )

    def bev_image(self, copy: bool = True) -> np.ndarray:
        """RGB uint8 picture of the current level: unexplored grey, free light, obstacles
        dark, frontiers blue, the agent's pose as a red arrow; x right, z down. A fresh
        copy of a picture drawn once while the cells and the pose stay the same (that
        picture itself, read-only, with `copy=False`)."""
        grid, pose = self.grid, self.pose
        img = self._memo.get("bev", grid, (self._current, pose), self._draw_bev)
        return img.copy() if copy else img

    def _draw_bev(self) -> np.ndarray:
        grid = self.grid
        # each cell's colour by its layers (unexplored, free, obstacle over free): a palette
        codes = grid.free.view(np.uint8) | (grid.obstacle.view(np.uint8) << 1)
        img = np.take(CELL_COLOURS, codes, axis=0)
        for f in self.frontiers(grid):
            img[f.cells[:, 0], f.cells[:, 1]] = FRONTIER
        img = repeated_cells(img, self.config.bev_scale)
        tip = self.pose.xyz + ARROW_M * forward_vector(self.pose.yaw)
        img = polyline(img, self.to_px(np.stack([self.pose.xyz, tip])), AGENT, 3, arrow=True)
        img.flags.writeable = False
        return img

    def to_px(self, points_xyz: np.ndarray) -> np.ndarray:
        """Continuous pixel coordinates (N, 2) as (u, v) in `bev_image()` of world points
        (N, 3); pixel (u, v) spans [u, u + 1) x [v, v + 1)."""
        xz = np.asarray(points_xyz, float).reshape(-1, 3)[:, [0, 2]]
        return self.grid.to_cells(xz)[:, ::-1] * self.config.bev_scale


def repeated_cells(img: np.ndarray, scale: int) -> np.ndarray:
    """Each pixel of `img` as a `scale` x `scale` block: `img.repeat(scale, axis=0).repeat(
    scale, axis=1)`, by cv2's bit-exact nearest neighbour (5x faster)."""
    h, w = img.shape[:2]
    return cv2.resize(img, (w * scale, h * scale), interpolation=cv2.INTER_NEAREST_EXACT)


class _LayerMemo:
    """Values derived from a grid's layers, one per name, reused while the grid's origin,
    free and obstacle cells (compared, not trusted to be unchanged) and the caller's
    `key` are those the value was made from."""

    def __init__(self) -> None:
        self._made: dict[str, tuple] = {}

    def get(self, name: str, grid: FloorGrid, key: object, make: Callable[[], T]) -> T:
        made = self._made.get(name)
        if (made is not None and made[0] is grid and made[1] == (grid.origin, key)
                and np.array_equal(made[2], grid.free)
                and np.array_equal(made[3], grid.obstacle)):  # fmt: skip
            return made[4]
        value = make()
        self._made[name] = (grid, (grid.origin, key), grid.free.copy(), grid.obstacle.copy(), value)
        return value


def _observations(view: View, floor_y: float, cfg: MapConfig,
                  work: dict | None = None) -> tuple[np.ndarray, np.ndarray, float]:  # fmt: skip
    """World (x, z) of the free rays' ends (N, 2) and of the obstacles (M, 2) seen in a
    view, and the azimuth bin (radians) of its depth sampling: the angle between
    sampled columns at the image centre, where they are sparsest. `work`: the
    back-projection's buffers (see `backproject`)."""
    stride = max(1, view.size[0] // cfg.depth_columns)
    pts = backproject(view.depth, view.intrinsics, view.cam_to_world, stride, work).reshape(-1, 3)
    depth = view.depth[::stride, ::stride].ravel()
    height = pts[:, 1] - floor_y
    in_range = (depth > cfg.obstacle_depth_m[0]) & (depth < cfg.obstacle_depth_m[1])
    low, high = cfg.obstacle_height_m
    obstacle = in_range & (height >= low) & (height <= high)
    below = height <= -cfg.floor_band_m
    ends = (np.abs(height) < cfg.floor_band_m) | ((depth >= view.max_depth) & ~below)
    cam = view.position
    holes = _floor_crossings(_rows(pts, in_range & below), cam, floor_y)
    targets = _cut(_rows(pts, ends & ~obstacle)[:, ::2], cam[[0, 2]], cfg.free_range_m)
    obstacles = np.vstack([_rows(pts, obstacle)[:, ::2], holes])
    return targets, obstacles, stride / float(view.intrinsics[0, 0])


def _rows(a: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The rows of `a` (N, K) where `mask` (N,) is True: `a[mask]`, by `np.compress` (the
    same copy, several times faster on 2-D arrays)."""
    return np.compress(mask, a, axis=0)


def _lowest(parts: list[np.ndarray]) -> np.ndarray:
    """Per column, the least value of the stacked (N, 2) `parts`: `np.vstack(parts).min(
    axis=0)` without the copy (a minimum is exact, whatever the grouping)."""
    return np.array([np.min([p[:, k].min() for p in parts if len(p)]) for k in (0, 1)])


def _highest(parts: list[np.ndarray]) -> np.ndarray:
    """Per column, the greatest value of the stacked (N, 2) `parts`."""
    return np.array([np.max([p[:, k].max() for p in parts if len(p)]) for k in (0, 1)])


def _sweep_for(sweeps: list[RaySweep], seen: list[tuple], cam: np.ndarray, bin_rad: float,
               cell_m: float) -> RaySweep:  # fmt: skip
    """The sweep of `sweeps` around `cam` for `bin_rad`, or a new one (kept) that reaches
    as far as the longest ray of every view in `seen` taken from there."""
    for sweep in sweeps:
        if sweep.fits(cam, bin_rad):
            return sweep
    reaches = [r for c, _, _, b, r in seen if r is not None and b == bin_rad
               and np.array_equal(c, cam)]  # fmt: skip
    sweeps.append(RaySweep(cam, bin_rad, cell_m, max(float(r.max()) for r in reaches)))
    return sweeps[-1]


def _floor_crossings(pts: np.ndarray, cam: np.ndarray, floor_y: float) -> np.ndarray:
    """Where the rays from `cam` to points below the floor cross the floor's height: the
    (x, z) of the missing floor they were seen through."""
    t = (cam[1] - floor_y) / (cam[1] - pts[:, 1])
    return cam[[0, 2]] + t[:, None] * (pts[:, ::2] - cam[[0, 2]])


def _cut(xz: np.ndarray, origin: np.ndarray, max_m: float) -> np.ndarray:
    """Points (N, 2) moved towards `origin` so that none is farther than `max_m`: origin +
    d * min(1, max_m / max(np.hypot(d), 1e-9)) for d = xz - origin. The factor is 1 where
    the squared length is clearly below max_m**2 (`NEAR`); elsewhere it is computed."""
    d = xz - origin
    r2 = d[:, 0] * d[:, 0]
    r2 += d[:, 1] * d[:, 1]
    far = np.flatnonzero(~(r2 < (max_m * (1.0 - NEAR)) ** 2))
    if len(far):
        r = np.hypot(d[far, 0], d[far, 1])
        d[far] *= np.minimum(1.0, max_m / np.maximum(r, 1e-9))[:, None]
    d += origin
    return d
