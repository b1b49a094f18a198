"""The cheaper map update, record store and detector of issue 24 item 4 give the numbers
of the plain computations they replace: the observations of a view, the cut of the free
rays, the longest ray per bin, the sweep's cells, the grid's growth and painting, the
depth cached at write time, the kept BGR buffers, the near test at instance pixels.
Exact equality throughout (no tolerance): the scripted results must not move."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from navprobe.core.camera import backproject
from navprobe.core.observation import MoveFrame, View
from navprobe.mapping.config import MapConfig
from navprobe.mapping.grid import FloorGrid
from navprobe.mapping.occupancy import OccupancyMap, _cut, _observations
from navprobe.mapping.rays import RaySweep, reach_per_bin
from navprobe.memory.records import SPARE_BUFFERS, RecordStore
from navprobe.perception.detector import SensorDetector, instance_pixels
from navprobe.perception.projection import near_pixels, pixels_position
from route_panoramas import route_panoramas


@pytest.fixture(scope="module")
def panoramas():
    """Panoramas (320x180) along the first moves of a VLN and an ObjectNav episode."""
    return [p for kind in route_panoramas(12, turn=False) for p in kind]


# -- the plain computations ------------------------------------------------------------------
def plain_cut(xz: np.ndarray, origin: np.ndarray, max_m: float) -> np.ndarray:
    d = xz - origin
    r = np.hypot(d[:, 0], d[:, 1])
    return origin + d * np.minimum(1.0, max_m / np.maximum(r, 1e-9))[:, None]


def plain_bins(d: np.ndarray, bin_rad: float, n_bins: int) -> np.ndarray:
    a = np.arctan2(d[:, 1], d[:, 0]) + math.pi
    return np.minimum((a / bin_rad).astype(int), n_bins - 1)


def plain_reach(origin: np.ndarray, targets: np.ndarray, bin_rad: float) -> np.ndarray:
    d = targets - origin
    n_bins = math.ceil(2 * math.pi / bin_rad)
    reach = np.zeros(n_bins)
    np.maximum.at(reach, plain_bins(d, bin_rad, n_bins), np.hypot(d[:, 0], d[:, 1]))
    return reach


def plain_observations(view: View, floor_y: float, cfg: MapConfig):
    """`_observations` as it was: boolean indexing, hypot of every ray."""
    stride = max(1, view.size[0] // cfg.depth_columns)
    pts = backproject(view.depth, view.intrinsics, view.cam_to_world, stride).reshape(-1, 3)
    depth = view.depth[::stride, ::stride].ravel()
    height = pts[:, 1] - floor_y
    in_range = (depth > cfg.obstacle_depth_m[0]) & (depth < cfg.obstacle_depth_m[1])
    obstacle = (
        in_range & (height >= cfg.obstacle_height_m[0]) & (height <= cfg.obstacle_height_m[1])
    )
    below = height <= -cfg.floor_band_m
    ends = (np.abs(height) < cfg.floor_band_m) | ((depth >= view.max_depth) & ~below)
    cam = view.position
    low = pts[in_range & below]
    t = (cam[1] - floor_y) / (cam[1] - low[:, 1])
    holes = cam[[0, 2]] + t[:, None] * (low[:, [0, 2]] - cam[[0, 2]])
    targets = plain_cut(pts[ends & ~obstacle][:, [0, 2]], cam[[0, 2]], cfg.free_range_m)
    obstacles = np.vstack([pts[obstacle][:, [0, 2]], holes])
    return targets, obstacles, stride / float(view.intrinsics[0, 0])


def plain_integrate(occupancy: OccupancyMap, view: View, agent_pose) -> None:
    """`OccupancyMap.integrate` of one view with the plain computations: every cell of the
    box tested against its bin's longest ray, the layers padded on every growth."""
    cfg, base = occupancy.config, agent_pose.xyz
    occupancy._current = occupancy.level_for(base[1])
    grid = occupancy.grid
    if not occupancy.poses or occupancy.poses[-1] != agent_pose:
        occupancy.poses.append(agent_pose)
    cam = view.position[[0, 2]]
    targets, obstacles, bin_rad = plain_observations(view, base[1], cfg)
    seen = np.vstack([targets, obstacles, cam[None], base[None, [0, 2]]])
    lo = np.floor((seen.min(axis=0) - cfg.margin_m)[::-1] / grid.cell_m).astype(int)
    hi = np.floor((seen.max(axis=0) + cfg.margin_m)[::-1] / grid.cell_m).astype(int) + 1
    if grid.free.size:
        old_lo = np.asarray(grid.origin)
        lo, hi = np.minimum(lo, old_lo), np.maximum(hi, old_lo + np.asarray(grid.shape))
        pad = [(int(a), int(b)) for a, b in zip(old_lo - lo, hi - old_lo - grid.shape, strict=True)]
        grid.free, grid.obstacle = np.pad(grid.free, pad), np.pad(grid.obstacle, pad)
    else:
        grid.free, grid.obstacle = np.zeros(tuple(hi - lo), bool), np.zeros(tuple(hi - lo), bool)
    grid.origin = (int(lo[0]), int(lo[1]))
    if len(targets):
        reach = plain_reach(cam, targets, bin_rad)
        n_bins = len(reach)
        blo = np.floor((cam - reach.max()) / grid.cell_m).astype(int)
        bhi = np.floor((cam + reach.max()) / grid.cell_m).astype(int) + 1
        cols, rows = np.meshgrid(np.arange(blo[0], bhi[0]), np.arange(blo[1], bhi[1]))
        c = np.stack([cols.ravel(), rows.ravel()], axis=1)
        dc = (c + 0.5) * grid.cell_m - cam
        near = (
            np.hypot(dc[:, 0], dc[:, 1]) <= reach[plain_bins(dc, bin_rad, n_bins)] + grid.cell_m / 2
        )
        plain_paint(grid, grid.free, c[near][:, ::-1] - np.asarray(grid.origin))
    plain_paint(grid, grid.free, grid.disk(base[[0, 2]], cfg.footprint_m))
    rc = obstacles[:, ::-1] / grid.cell_m - grid.origin
    plain_paint(grid, grid.obstacle, np.floor(rc).astype(int))


def plain_paint(grid: FloorGrid, layer: np.ndarray, cells: np.ndarray) -> None:
    inside = (
        (cells >= 0).all(axis=1) & (cells[:, 0] < grid.shape[0]) & (cells[:, 1] < grid.shape[1])
    )
    cells = cells[inside]
    layer[cells[:, 0], cells[:, 1]] = True


def same_maps(a: OccupancyMap, b: OccupancyMap) -> bool:
    return (len(a.levels) == len(b.levels) and a.poses == b.poses and a.level == b.level
            and all(x.floor_y == y.floor_y and x.origin == y.origin
                    and np.array_equal(x.free, y.free) and np.array_equal(x.obstacle, y.obstacle)
                    for x, y in zip(a.levels, b.levels, strict=True)))  # fmt: skip


# -- the map ----------------------------------------------------------------------------------
@pytest.mark.parametrize("columns", [320, 160])  # strides 1 and 2
def test_observations_are_those_of_the_plain_computation(panoramas, columns) -> None:
    cfg, work = MapConfig(depth_columns=columns), {}
    for pano in panoramas:
        for view in pano.views:
            got = _observations(view, pano.pose.xyz[1], cfg, work)
            want = plain_observations(view, pano.pose.xyz[1], cfg)
            assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
            assert got[2] == want[2] and len(got[0]) > 100


def test_a_panorama_maps_the_cells_of_the_plain_computation(panoramas) -> None:
    at_once, plain = OccupancyMap(), OccupancyMap()
    for pano in panoramas:
        at_once.integrate_views(pano.views, pano.pose)
        for view in pano.views:
            plain_integrate(plain, view, pano.pose)
        assert same_maps(at_once, plain)
    assert at_once.grid.free.sum() > 1000 and at_once.grid.obstacle.sum() > 100


def rays_about_the_limit(rng, origin: np.ndarray, max_m: float, n: int) -> np.ndarray:
    """Ends of rays from `origin` of random azimuth: some at `max_m` give or take a few
    ulp (where the factor's test decides), some far beyond, some nearer, one at origin."""
    a = rng.uniform(-math.pi, math.pi, n)
    r = np.concatenate([max_m + rng.integers(-8, 9, n // 2) * np.spacing(max_m),
                        rng.uniform(0.0, 3 * max_m, n - n // 2)])  # fmt: skip
    r[0] = 0.0
    return origin + np.column_stack([np.cos(a), np.sin(a)]) * r[:, None]


def test_the_cut_is_the_plain_one_at_and_about_its_limit() -> None:
    rng = np.random.default_rng(3)
    for trial in range(20):
        origin, max_m = rng.uniform(-20, 20, 2), rng.choice([0.5, 5.0, 7.3])
        xz = rays_about_the_limit(rng, origin, max_m, 2000)
        xz[1] = [np.nan, origin[1]]  # not a number in one coordinate: NaN in both
        xz[2] = [np.inf, origin[1]]  # factor 0: inf * 0 is NaN
        with np.errstate(invalid="ignore"):
            got, want = _cut(xz, origin, max_m), plain_cut(xz, origin, max_m)
        assert np.array_equal(got, want, equal_nan=True) and np.isnan(got).sum() == 3, trial
    assert _cut(np.zeros((0, 2)), origin, 5.0).shape == (0, 2)


def test_the_longest_ray_per_bin_is_the_plain_one_among_near_ties() -> None:
    rng = np.random.default_rng(4)
    bin_rad = 3 / 277.0
    for trial in range(300):  # hypot and the squared length disagree in order now and then
        origin = rng.uniform(-20, 20, 2)
        targets = rays_about_the_limit(rng, origin, rng.choice([1.0, 4.0]), 3000)
        got, want = reach_per_bin(origin, targets, bin_rad), plain_reach(origin, targets, bin_rad)
        assert np.array_equal(got, want), trial
    targets[5] = [np.inf, origin[1]]  # an endless ray: its bin's reach is endless
    got, want = reach_per_bin(origin, targets, bin_rad), plain_reach(origin, targets, bin_rad)
    assert np.array_equal(got, want) and np.isinf(got).sum() == 1


def test_a_sweep_measures_the_cells_of_the_plain_grid() -> None:
    rng = np.random.default_rng(6)
    for trial in range(10):
        origin, bin_rad, cell = rng.uniform(-20, 20, 2), 3 / rng.integers(100, 400), 0.05
        sweep = RaySweep(origin, bin_rad, cell, rng.uniform(0.5, 5.0))
        h, w = sweep._dist.shape
        cols, rows = np.meshgrid(np.arange(w) + sweep.lo[0], np.arange(h) + sweep.lo[1])
        c = np.stack([cols.ravel(), rows.ravel()], axis=1)
        dc = (c + 0.5) * cell - origin
        assert np.array_equal(sweep._dist, np.hypot(dc[:, 0], dc[:, 1]).reshape(h, w)), trial
        assert np.array_equal(sweep._bins, plain_bins(dc, bin_rad, sweep.n_bins).reshape(h, w))


def test_covering_a_held_box_keeps_the_layers_and_growing_pads_them() -> None:
    grid = FloorGrid(0.0, 0.05)
    grid.cover(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    grid.paint(grid.free, np.array([[3, 4], [100, 100], [-1, 2]]))
    free, origin = grid.free, grid.origin
    grid.cover(np.array([-0.5, -0.5]), np.array([0.5, 0.5]))
    assert grid.free is free and grid.origin == origin
    grid.cover(np.array([-2.0, -1.0]), np.array([1.0, 1.0]))
    assert grid.origin == (origin[0], origin[1] - 20) and grid.free.sum() == 1
    assert grid.free[3, 24] and grid.shape == (free.shape[0], free.shape[1] + 20)


# -- the record store ---------------------------------------------------------------------------
@pytest.mark.parametrize("on_disk", [True, False])
def test_depth_right_after_writing_is_what_a_reopened_store_decodes(panoramas, tmp_path,
                                                                   on_disk) -> None:  # fmt: skip
    store = RecordStore(tmp_path if on_disk else None, cache_size=3)
    ids = [store.add_view(v) for pano in panoramas[:2] for v in pano.views]
    fresh = [store.depth(i) for i in ids[-3:]]  # still cached from the writes
    store.flush()
    if on_disk:
        reopened = RecordStore.open(tmp_path)
    else:  # the same encoded files, decoded by a store that never saw the arrays
        reopened = RecordStore(None)
        reopened._views, reopened._blobs = store._views, store._blobs
    for got, rid in zip(fresh, ids[-3:], strict=True):
        want = reopened.depth(rid)
        assert got.dtype == want.dtype == np.float32 and np.array_equal(got, want)
        assert not got.flags.writeable
    assert len(store._cache) == 3  # the cache's bound holds for depths written too
    assert np.array_equal(store.depth(ids[0]), reopened.depth(ids[0]))  # decoded again


def test_the_bgr_buffers_are_reused_and_the_callers_arrays_never_kept(panoramas, tmp_path) -> None:
    store = RecordStore(tmp_path)
    rgbs = [np.array(v.rgb) for pano in panoramas for v in pano.views]
    ids = []
    for rgb in rgbs:
        ids.append(store.add_frame(MoveFrame(rgb, panoramas[0].pose)))
        rgb[:] = 0  # the caller reuses its array at once
        store.flush()  # the writer is done: its buffer is spare again
    assert 1 <= len(store._spare) <= SPARE_BUFFERS
    store.close()
    reopened = RecordStore.open(tmp_path)
    for rid, view in zip(ids, [v for pano in panoramas for v in pano.views], strict=True):
        bgr = cv2.cvtColor(view.rgb, cv2.COLOR_RGB2BGR)
        ok, jpg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, store.jpeg_quality])
        assert ok and (tmp_path / f"{rid}.jpg").read_bytes() == jpg.tobytes()
        assert reopened.rgb(rid).any()


# -- the detector -------------------------------------------------------------------------------
def test_the_near_test_at_instance_pixels_is_that_of_the_whole_image(panoramas) -> None:
    view = next(v for pano in panoramas for v in pano.views if v.segment_names)
    pixels = instance_pixels(view.segmentation, sorted(view.segment_names))
    near = near_pixels(view)
    for vs, us in pixels.values():
        seen = near[vs, us]
        assert np.array_equal(seen, view.depth[vs, us] < view.max_depth * 0.98)
    categories = sorted(set(view.segment_names.values()))
    got = SensorDetector(categories, threshold=0.0, miss_rate=0.0).detect(view)
    assert got
    for det in got:
        iid = next(i for i, n in sorted(view.segment_names.items()) if n == det.category
                   and pixels[i][0].size and det.box[0] == pixels[i][1].min()
                   and det.box[1] == pixels[i][0].min())  # fmt: skip
        vs, us = pixels[iid]
        seen = near[vs, us]
        assert det.position == pixels_position(view, vs[seen], us[seen])
