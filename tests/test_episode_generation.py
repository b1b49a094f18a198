"""Built-in episode generators: VLN and ObjectNav constraints, formats, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navprobe.episodes import load_episodes, write_objectnav_dataset, write_vln_dataset
from navprobe.sim.episodes import VIEW_RADIUS, iter_episodes
from navprobe.sim.follower import walk_to
from navprobe.sim.house import HouseSpec, generate_house
from navprobe.sim.instructions import pretty
from navprobe.sim.raycast import first_hits
from navprobe.sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def vln():
    return list(iter_episodes("vln", 8, seed=5, two_floor_share=0.5))


@pytest.fixture(scope="module")
def objectnav():
    return list(iter_episodes("objectnav", 6, seed=6, two_floor_share=0.5))


def _house(scene_id: str):
    spec = HouseSpec.parse(scene_id)
    return generate_house(spec.seed, spec.floors)


def test_vln_start_and_goal_in_different_rooms_within_range(vln):
    assert len(vln) == 8
    for ep in vln:
        house = _house(ep.scene_id)
        sim = Simulator(house, SimConfig(agent_radius=0.10))
        start, goal = ep.start_position, ep.goal_position
        r0 = house.room_at(start[0], start[2], sim.grid.floor_of(start))
        r1 = house.room_at(goal[0], goal[2], sim.grid.floor_of(goal))
        assert r0 is not None and r1 is not None and r0.index != r1.index
        d = sim.geodesic_distance(start, goal)
        assert 5.0 <= d <= 20.0
        assert d == pytest.approx(ep.geodesic_distance, abs=1e-3)


def test_vln_ground_truth_is_a_dense_walk_to_the_goal(vln):
    for ep in vln:
        locs = np.asarray(ep.gt_locations)
        steps = np.linalg.norm(np.diff(locs[:, [0, 2]], axis=0), axis=1)
        assert (steps > 0).all() and (steps <= 0.25 + 1e-9).all()  # forward steps
        assert np.isclose(steps, 0.25).mean() >= 0.75  # only steps ending at a wall are short
        assert np.allclose(locs[0], ep.start_position)
        assert np.linalg.norm(locs[-1] - np.asarray(ep.goal_position)) < 0.5
        assert ep.gt_actions[-1] == 0 and ep.gt_actions.count(1) >= len(locs) - 1
        ref = np.asarray(ep.reference_path)
        assert np.allclose(ref[0], locs[0]) and np.allclose(ref[-1], locs[-1])


def test_vln_instructions_describe_the_route(vln):
    texts = [ep.instruction for ep in vln]
    assert len(set(texts)) == len(texts)
    for ep in vln:
        house = _house(ep.scene_id)
        text = ep.instruction.lower()
        assert text[0].isalpha() and text.endswith(".")
        assert any(w in text for w in ("stop", "wait"))
        goal_room = house.room_at(ep.goal_position[0], ep.goal_position[2],
                                  int(ep.goal_position[1] > 1.5))  # fmt: skip
        nearby = {pretty(o.category).lower() for o in house.objects if o.room == goal_room.index}
        assert pretty(goal_room.type) in text or any(n in text for n in nearby)


def test_objectnav_view_points_are_close_and_see_the_object(objectnav):
    for ep in objectnav:
        house = _house(ep.scene_id)
        assert ep.object_category in {"chair", "bed", "plant", "toilet", "tv_monitor", "sofa"}
        assert ep.object_goals
        by_id = {o.instance_id: o for o in house.objects}
        for goal in ep.object_goals:
            obj = by_id[goal.object_id]
            assert obj.category == ep.object_category
            eyes = np.asarray(goal.view_points) + np.array([0.0, 1.2, 0.0])
            hits = first_hits(house.scene, eyes, np.asarray(goal.position) - eyes)
            assert (hits == obj.instance_id).all()
            for vp in goal.view_points:
                dx = max(obj.rect.x0 - vp[0], 0.0, vp[0] - obj.rect.x1)
                dz = max(obj.rect.z0 - vp[2], 0.0, vp[2] - obj.rect.z1)
                assert math.hypot(dx, dz) <= VIEW_RADIUS + 1e-9


def test_objectnav_start_distance_matches_the_nearest_view_point(objectnav):
    for ep in objectnav:
        house = _house(ep.scene_id)
        sim = Simulator(house, SimConfig(agent_radius=0.18))
        vps = [vp for g in ep.object_goals for vp in g.view_points]
        d = sim.geodesics.field_to_any(vps).at(ep.start_position)
        assert 3.0 <= d <= 20.0 and d == pytest.approx(ep.geodesic_distance, abs=1e-3)


def test_generation_is_deterministic():
    a = list(iter_episodes("vln", 2, seed=11))
    b = list(iter_episodes("vln", 2, seed=11))
    assert a == b
    c = list(iter_episodes("vln", 2, seed=12))
    assert a != c


def test_both_formats_round_trip(tmp_path, vln, objectnav):
    write_vln_dataset(vln, tmp_path / "vln", "val")
    back = load_episodes(tmp_path / "vln" / "val" / "val.json.gz")
    assert [e.instruction for e in back] == [e.instruction for e in vln]
    assert [e.gt_locations for e in back] == [e.gt_locations for e in vln]
    write_objectnav_dataset(objectnav, tmp_path / "on", "val")
    back = load_episodes(tmp_path / "on" / "val" / "val.json.gz")
    assert sorted((e.scene_id, e.episode_id) for e in back) == sorted(
        (e.scene_id, e.episode_id) for e in objectnav
    )
    by_key = {(e.scene_id, e.episode_id): e for e in objectnav}
    for e in back:
        orig = by_key[(e.scene_id, e.episode_id)]
        assert e.object_goals == orig.object_goals
        assert e.start_position == orig.start_position


def test_bad_arguments():
    with pytest.raises(ValueError, match="kind"):
        next(iter_episodes("maze", 1, 0))
    with pytest.raises(ValueError, match="count"):
        next(iter_episodes("vln", -1, 0))


def test_walk_to_reaches_a_point_and_snaps_unreachable_goals():
    house = generate_house(13)
    sim = Simulator(house, SimConfig())
    a, b = house.rooms[0], next(r for r in house.rooms[::-1] if r.floor == house.rooms[0].floor)
    x, z = sim.grid.snap(*a.rect.center, a.floor)
    sim.reset((x, 0.0, z), 0.0)
    region = sim.grid.island(a.floor, *sim.grid.cell(x, z))
    gx, gz = sim.grid.snap(*b.rect.center, b.floor, within=region)
    goal = (gx, sim.grid.surface_y(gx, gz, b.floor), gz)
    res = walk_to(sim, goal, max_actions=300)
    assert res.reached and res.target == goal and len(res.positions) == len(res.actions)
    assert sim.geodesic_distance(sim.pose.position, goal) < 0.3
    outside = (house.plan.footprint.x1 + 5.0, 0.0, house.plan.footprint.z1 + 5.0)
    res = walk_to(sim, outside, max_actions=300)
    assert res.target != outside and sim.grid.is_navigable(res.target[0], res.target[2], sim.floor)
    short = walk_to(sim, goal, max_actions=3)
    assert len(short.actions) <= 3 and not short.reached
