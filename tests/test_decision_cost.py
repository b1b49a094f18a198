"""The agent's shortcuts of issue 24 item 4 give the numbers of the plain computations
they replace: the map of a panorama's views at once, the camera's cached rays and
inverses, the detector's one pass over the instance image. Exact equality throughout
(no tolerance): the scripted results must not move."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from navprobe.core.camera import backproject, backproject_pixels, project
from navprobe.core.geometry import forward_vector
from navprobe.core.observation import View
from navprobe.drawing.marks import labelled_box, labelled_square, numbered_circle, polyline
from navprobe.mapping.config import FssConfig
from navprobe.mapping.fss import CandidateSearch, _walk_back, sample_candidates
from navprobe.mapping.grid import FloorGrid, _traversable
from navprobe.mapping.occupancy import (
    AGENT,
    ARROW_M,
    FREE,
    FRONTIER,
    OBSTACLE,
    UNEXPLORED,
    OccupancyMap,
    _observations,
    repeated_cells,
)
from navprobe.mapping.overlays import (
    BEV_MARGIN_M,
    NODE_FILL,
    circle_radius,
    crop_scaled,
    draw_path,
    draw_views,
    legible_bev,
    place_mark_size,
)
from navprobe.mapping.planner import Planner
from navprobe.mapping.rays import RaySweep, reach_per_bin, swept_cells
from navprobe.mapping.skeleton import _lexsort3
from navprobe.mapping.visibility import visible_pixels
from navprobe.perception.detector import SensorDetector, instance_pixels
from navprobe.perception.projection import pixels_position
from route_panoramas import route_panoramas


@pytest.fixture(scope="module")
def panoramas():
    """Panoramas (320x180) along the first moves of a VLN and an ObjectNav episode."""
    return [p for kind in route_panoramas(11) for p in kind]


def reference_integrate(occupancy: OccupancyMap, view: View, agent_pose) -> None:
    """`OccupancyMap.integrate` as it was, one view at a time with `swept_cells`."""
    cfg, base = occupancy.config, agent_pose.xyz
    occupancy._current = occupancy.level_for(base[1])
    grid = occupancy.grid
    if not occupancy.poses or occupancy.poses[-1] != agent_pose:
        occupancy.poses.append(agent_pose)
    cam = view.position[[0, 2]]
    targets, obstacles, bin_rad = _observations(view, base[1], cfg)
    seen = np.vstack([targets, obstacles, cam[None], base[None, [0, 2]]])
    grid.cover(seen.min(axis=0) - cfg.margin_m, seen.max(axis=0) + cfg.margin_m)
    world = swept_cells(cam, targets, bin_rad, cfg.cell_m)
    grid.paint(grid.free, world - np.asarray(grid.origin))
    grid.paint(grid.free, grid.disk(base[[0, 2]], cfg.footprint_m))
    grid.paint(grid.obstacle, grid.cells(obstacles))


def same_maps(a: OccupancyMap, b: OccupancyMap) -> bool:
    return (len(a.levels) == len(b.levels) and a.poses == b.poses and a.level == b.level
            and all(x.floor_y == y.floor_y and x.origin == y.origin
                    and np.array_equal(x.free, y.free) and np.array_equal(x.obstacle, y.obstacle)
                    for x, y in zip(a.levels, b.levels, strict=True)))  # fmt: skip


def test_a_panorama_at_once_maps_the_cells_of_its_views_one_by_one(panoramas) -> None:
    at_once, one_by_one, reference = OccupancyMap(), OccupancyMap(), OccupancyMap()
    for pano in panoramas:
        at_once.integrate_views(pano.views, pano.pose)
        for view in pano.views:
            one_by_one.integrate(view, pano.pose)
            reference_integrate(reference, view, pano.pose)
        assert same_maps(at_once, reference) and same_maps(one_by_one, reference)
    assert at_once.grid.free.sum() > 1000 and at_once.grid.obstacle.sum() > 100


def test_a_sweep_selects_the_cells_swept_cells_gives_each_view() -> None:
    rng = np.random.default_rng(5)
    bin_rad, cell = 3 / 277.0, 0.05
    for trial in range(20):
        origin = rng.uniform(-20, 20, 2)
        views = []
        for _ in range(4):  # a quadrant each, of different reach; one view close by
            a = rng.uniform(0, math.pi / 2, 300) + rng.integers(4) * math.pi / 2
            r = rng.uniform(0.0, rng.choice([0.3, 2.0, 5.0]), 300)
            views.append(origin + np.column_stack([np.cos(a), np.sin(a)]) * r[:, None])
        reaches = [reach_per_bin(origin, t, bin_rad) for t in views]
        sweep = RaySweep(origin, bin_rad, cell, max(float(r.max()) for r in reaches))
        for targets, reach in zip(views, reaches, strict=True):
            mask, (r0, c0) = sweep.swept(reach)
            got = np.argwhere(mask) + np.array([r0, c0])
            want = swept_cells(origin, targets, bin_rad, cell)
            assert np.array_equal(got, want), trial  # both row-major
    with pytest.raises(ValueError, match="beyond the sweep"):
        RaySweep(origin, bin_rad, cell, 1.0).swept(np.full(10, 2.0))


def test_backprojection_through_cached_rays_is_that_of_each_pixel(panoramas) -> None:
    for view in panoramas[0].views:
        for stride in (1, 3):
            h, w = view.depth.shape
            vv, uu = np.mgrid[0:h:stride, 0:w:stride]
            z = view.depth[::stride, ::stride].astype(float)
            want = backproject_pixels(uu, vv, z, view.intrinsics, view.cam_to_world)
            for _ in range(2):  # the second call reuses the rays
                got = backproject(view.depth, view.intrinsics, view.cam_to_world, stride)
                assert np.array_equal(got, want)
            work: dict = {}
            for other in (*panoramas[1].views, view):  # buffers reused, the last view's
                got = backproject(other.depth, other.intrinsics, other.cam_to_world, stride, work)
            assert np.array_equal(got, want) and got is work["out"]


def test_projection_through_the_cached_inverse_is_the_plain_one(panoramas) -> None:
    pts = np.random.default_rng(1).uniform(-6, 6, (500, 3))
    for view in panoramas[1].views:
        world_to_cam = np.linalg.inv(view.cam_to_world)
        pc = pts @ world_to_cam[:3, :3].T + world_to_cam[:3, 3]
        z = -pc[:, 2]
        k = view.intrinsics
        u = k[0, 0] * pc[:, 0] / z + k[0, 2]
        v = -k[1, 1] * pc[:, 1] / z + k[1, 2]
        for _ in range(2):
            uv, depth = project(pts, view.intrinsics, view.cam_to_world)
            assert np.array_equal(uv, np.stack([u, v], axis=1)) and np.array_equal(depth, z)
        f32 = view.cam_to_world.astype(np.float32)  # another dtype is another matrix
        assert np.array_equal(project(pts, k, f32)[1], project(pts, k, f32.copy())[1])


def test_instance_pixels_are_each_ids_nonzero() -> None:
    rng = np.random.default_rng(2)
    seg = rng.integers(-1, 40, (90, 160)).astype(np.int32)
    seg[10:30, 50:90] = 7
    ids = [3, 7, 39, 41, -1]  # 41 is absent
    got = instance_pixels(seg, ids)
    assert list(got) == ids
    for i in ids:
        want = np.nonzero(seg == i)
        assert all(np.array_equal(a, b) for a, b in zip(got[i], want, strict=True))
    assert instance_pixels(seg, []) == {}


def reference_detect(det: SensorDetector, view: View, k: int) -> list:
    """`SensorDetector.detect` as it was: one `np.nonzero` per instance."""
    import zlib

    from navprobe.perception.projection import near_pixels

    det._calls += 1
    rng = np.random.default_rng([det.seed, det._calls, zlib.crc32(view.rgb[::64, ::64].tobytes())])
    out, near = [], near_pixels(view)
    for iid, name in sorted(view.segment_names.items()):
        if name not in det.categories:
            continue
        vs, us = np.nonzero(view.segmentation == iid)
        area = len(vs) / view.segmentation.size
        if area < det.min_area or rng.uniform() < det.miss_rate:
            continue
        seen = near[vs, us]
        position = pixels_position(view, vs[seen], us[seen])
        if position is None:
            continue
        box = (int(us.min()), int(vs.min()), int(us.max()) + 1, int(vs.max()) + 1)
        size = min(1.0, area / 0.03)
        score = float(np.clip(0.55 + 0.4 * size + rng.normal(0.0, 0.06), 0.0, 0.99))
        out.append((name, round(score, 3), box, position, k))
    if rng.uniform() < det.fp_rate:
        out += [(d.category, d.score, d.box, d.position, d.view)
                for d in det._false_positive(view, k, rng)]  # fmt: skip
    return [d for d in out if d[1] >= det.threshold]


def test_the_detector_finds_what_one_pass_per_instance_found(panoramas) -> None:
    names = sorted({n for p in panoramas for v in p.views for n in v.segment_names.values()})
    fast = SensorDetector(names, false_positive_rate=0.3, seed=4)
    slow = SensorDetector(names, false_positive_rate=0.3, seed=4)
    found = 0
    for pano in panoramas:
        for k, view in enumerate(pano.views):
            got = [(d.category, d.score, d.box, d.position, d.view) for d in fast.detect(view, k)]
            assert got == reference_detect(slow, view, k)
            found += len(got)
    assert found > 10


def test_traversable_off_unexplored_on_its_window_is_that_of_the_whole_grid(panoramas) -> None:
    occupancy = OccupancyMap()
    rng = np.random.default_rng(3)
    checked = 0
    for pano in panoramas:
        occupancy.integrate_views(pano.views, pano.pose)
        grid = occupancy.grid
        at = grid.cells(pano.pose.xyz[[0, 2]])[0]
        extras = [None, np.zeros(grid.shape, bool)]
        extras[1][:8, -12:] = True  # a "staircase" in a corner, off the free cells
        for extra in extras:
            for radius in (0.1, 0.18):
                got = occupancy.traversable(radius, pano.pose.xyz, extra, off_unexplored=True)
                want = _traversable(grid.free, grid.obstacle, extra, 2, radius, grid.cell_m,
                                    True, at)  # fmt: skip
                assert np.array_equal(got, want)
                checked += int(got.sum() > 100)
    for _ in range(30):  # free blobs reaching the grid's edges, obstacles, gaps to fill
        grid = FloorGrid(0.0, 0.05)
        grid.cover(np.zeros(2), rng.uniform(1.0, 4.0, 2))
        grid.free[:] = ndimage.binary_dilation(rng.uniform(size=grid.shape) < 0.02, iterations=4)
        grid.obstacle[:] = rng.uniform(size=grid.shape) < 0.01
        grid.free[rng.uniform(size=grid.shape) < 0.05] = False
        at = rng.uniform(0, 1, 2)
        want = _traversable(grid.free, grid.obstacle, None, 2, 0.1, 0.05, True, grid.cells(at)[0])
        assert np.array_equal(grid.traversable(0.1, at, 0.1, None, True), want)
    assert checked >= 4


def reference_visible_pixels(points, views, tolerance_m):
    """`visible_pixels` as it was (np.clip)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    seen = np.zeros((len(views), len(pts)), bool)
    pixels = np.zeros((len(views), len(pts), 2))
    for k, view in enumerate(views):
        uv, z = project(pts, view.intrinsics, view.cam_to_world)
        w, h = view.size
        inside = (z > view.min_depth) & (uv[:, 0] >= 0) & (uv[:, 0] < w)
        inside &= (uv[:, 1] >= 0) & (uv[:, 1] < h)
        u = np.clip(uv[:, 0].astype(int), 0, w - 1)
        v = np.clip(uv[:, 1].astype(int), 0, h - 1)
        seen[k] = inside & (view.depth[v, u] >= z - tolerance_m)
        pixels[k] = uv
    return seen, pixels


def test_visibility_is_the_plain_test(panoramas) -> None:
    pano = panoramas[0]
    pts = pano.pose.xyz + np.random.default_rng(4).uniform(-5, 5, (400, 3)) * [1, 0.2, 1]
    got, want = visible_pixels(pts, pano.views, 0.1), reference_visible_pixels(pts, pano.views, 0.1)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert got[0].any() and not got[0].all()


def test_paths_follow_the_planners_predecessors(panoramas) -> None:
    occupancy = OccupancyMap()
    for pano in panoramas[:3]:
        occupancy.integrate_views(pano.views, pano.pose)
    pose, cfg = panoramas[2].pose, FssConfig()
    trav = occupancy.traversable(cfg.agent_radius_m, pose.xyz, off_unexplored=True)
    planner = Planner(occupancy.grid, trav, pose.xyz, cfg)
    for cell in np.argwhere(planner.reachable)[::97]:
        x, z = occupancy.grid.centers(cell)[0]
        path = planner.path_to(np.array([x, pose.xyz[1], z]))
        nodes = [int(planner._index[cell[0], cell[1]])]
        while planner._pred[nodes[-1]] >= 0:
            nodes.append(planner._pred[nodes[-1]])
        xz = occupancy.grid.centers(planner._cells[nodes[::-1]])
        assert np.array_equal(path[:, [0, 2]], xz) and (path[:, 1] == pose.xyz[1]).all()


def test_the_bev_picture_is_each_cell_repeated_and_its_crop_the_plain_one(panoramas) -> None:
    occupancy = OccupancyMap()
    for pano in panoramas[:2]:
        occupancy.integrate_views(pano.views, pano.pose)
    img, s, pose = occupancy.bev_image(), occupancy.config.bev_scale, occupancy.pose
    cells = np.empty((*occupancy.grid.shape, 3), np.uint8)  # _draw_bev as it was
    cells[:] = UNEXPLORED
    cells[occupancy.grid.free] = FREE
    cells[occupancy.grid.obstacle] = OBSTACLE
    for f in occupancy.frontiers():
        cells[f.cells[:, 0], f.cells[:, 1]] = FRONTIER
    plain = np.ascontiguousarray(cells.repeat(s, axis=0).repeat(s, axis=1))
    tip = pose.xyz + ARROW_M * forward_vector(pose.yaw)
    plain = polyline(plain, occupancy.to_px(np.stack([pose.xyz, tip])), AGENT, 3, arrow=True)
    assert np.array_equal(img, plain)
    rng = np.random.default_rng(6)
    for h, w in ((1, 1), (7, 300), (262, 300), (517, 813), (1601, 1203)):
        small = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
        assert np.array_equal(repeated_cells(small, s), small.repeat(s, axis=0).repeat(s, axis=1))
    assert not occupancy.bev_image(copy=False).flags.writeable
    keep = [panoramas[1].pose.xyz + np.array([6.0, 0.0, -4.0])]
    cells_uv = np.argwhere(occupancy.grid.explored)[:, ::-1] * s  # legible_bev as it was
    pts = occupancy.to_px(np.array([occupancy.pose.xyz, *keep], float))
    margin = BEV_MARGIN_M / occupancy.config.cell_m * s
    want, want_px = crop_scaled(occupancy.bev_image(), occupancy.to_px,
                                np.vstack([cells_uv, pts]), margin)  # fmt: skip
    got, got_px = legible_bev(occupancy, keep)
    assert np.array_equal(got, want) and got.flags.writeable
    assert np.array_equal(got_px(np.array(keep)), want_px(np.array(keep)))


def test_the_medial_axis_order_is_lexsorts() -> None:
    rng = np.random.default_rng(8)
    for n in (0, 1, 5, 1000, 20000):
        distance = np.sqrt(rng.integers(0, 40, n)).astype(float)  # many ties, as an EDT's
        corner = rng.integers(0, 10, n)
        tiebreaker = rng.permutation(n)
        want = np.lexsort((tiebreaker, corner, distance))
        assert np.array_equal(_lexsort3(tiebreaker, corner, distance), want)


def reference_draw_views(views, candidates, visited_nodes=None, landmark_boxes=None, tol=0.1):
    """`draw_views` as it was: everything drawn on fresh copies."""
    images = [v.rgb.copy() for v in views]
    for k, boxes in (landmark_boxes or {}).items():
        for label, box in boxes:
            labelled_box(images[k], box, label)
    nodes = visited_nodes or {}
    if nodes:
        seen, pixels = visible_pixels(np.array(list(nodes.values())), views, tol)
        ids = list(nodes)
        for k, img in enumerate(images):
            for n in np.flatnonzero(seen[k]):
                half, scale = place_mark_size(img.shape[1])
                labelled_square(img, pixels[k, n], str(ids[n]), half, NODE_FILL, scale)
    for c in candidates:
        for k, uv in c.pixels.items():
            numbered_circle(images[k], uv, c.label, radius=circle_radius(views[k].size[0]))
    return images


def test_views_drawn_again_with_the_same_marks_are_drawn_as_before(panoramas) -> None:
    occupancy = OccupancyMap()
    for pano in panoramas[:2]:
        occupancy.integrate_views(pano.views, pano.pose)
    a, b = panoramas[1], panoramas[0]
    cands = sample_candidates(occupancy, a.views, a.pose)
    visited = {"n0": b.pose.position, "n7": tuple(a.pose.xyz + np.array([1.0, 0.0, 0.5]))}
    boxes = {0: [("L1", (10, 20, 60, 90))], 2: [("L4", (100, 30, 140, 70))]}
    calls = [  # (views, candidates, visited, boxes): repeated, then each part changed
        (a.views, [], visited, boxes), (a.views, cands, visited, boxes),
        (a.views, [], visited, boxes), (a.views, cands, {"n0": visited["n0"]}, boxes),
        (a.views, cands, visited, {0: boxes[0]}), (b.views, cands[:1], visited, boxes),
        (list(a.views), [], visited, boxes), (a.views, [], None, None),
    ]  # fmt: skip
    for views, c, v, bx in calls:
        got = draw_views(views, c, v, bx)
        want = reference_draw_views(views, c, v, bx)
        assert all(
            np.array_equal(x, y) and x.flags.writeable for x, y in zip(got, want, strict=True)
        )
        got[0][:] = 0  # the caller's copies: drawing on them changes no later picture
    assert len(cands) >= 2


def test_a_path_drawn_in_place_is_the_path_drawn_on_copies(panoramas) -> None:
    a, b = panoramas[1], panoramas[0]
    images = draw_views(a.views, [], {"n0": b.pose.position})
    path = np.linspace(b.pose.xyz, a.pose.xyz, 12)
    want = draw_path(images, a.views, path)
    got = draw_path(images, a.views, path, copy=False)
    assert all(x is y for x, y in zip(got, images, strict=True))
    assert all(np.array_equal(x, y) for x, y in zip(got, want, strict=True))
    assert any(not np.array_equal(x, v.rgb) for x, v in zip(got, a.views, strict=True))


def test_walk_backs_sharing_their_points_find_what_each_finds_alone(panoramas) -> None:
    occupancy = OccupancyMap()
    for pano in panoramas[:3]:
        occupancy.integrate_views(pano.views, pano.pose)
    pano, cfg = panoramas[2], FssConfig()
    search = CandidateSearch(occupancy, pano.views, pano.pose)
    shared: dict = {}
    found = 0
    for anchor in search._anchors:
        goal = search._planner.snap(anchor.xz, cfg.anchor_snap_m)
        if goal is None:
            continue
        path = search._planner.path_to(np.array([goal[0], pano.pose.xyz[1], goal[1]]))
        if path is None:
            continue
        for part in (path, path[: max(2, len(path) // 2)]):
            alone = _walk_back(part, pano.views, pano.pose.xyz, anchor.source, cfg)
            again = _walk_back(part, pano.views, pano.pose.xyz, anchor.source, cfg, shared)
            assert (alone is None) == (again is None)
            if alone is not None:
                found += 1
                assert (alone.position, alone.path_length, alone.pixels, alone.source) == (
                    again.position, again.path_length, again.pixels, again.source)  # fmt: skip
    assert found >= 4 and len(shared) < 2 * len(search._anchors)


def test_views_shared_without_a_copy_are_the_drawing_read_only(panoramas) -> None:
    a, b = panoramas[1], panoramas[0]
    visited, boxes = {"n0": b.pose.position}, {1: [("L2", (30, 40, 90, 100))]}
    shared = draw_views(a.views, [], visited, boxes, copy=False)
    want = reference_draw_views(a.views, [], visited, boxes)
    assert all(np.array_equal(x, y) and not x.flags.writeable
               for x, y in zip(shared, want, strict=True))  # fmt: skip
    again = draw_views(a.views, [], visited, boxes)  # a copy of the same drawing
    assert all(np.array_equal(x, y) and x.flags.writeable
               for x, y in zip(again, want, strict=True))  # fmt: skip
