"""Purpose-written built-in episodes (sim/scenarios.py): each is what it claims, checked
on the simulator's ground truth (tests only: the agent never sees it), they are
deterministic, open as `builtin:scenario:` datasets, and the scripted agent plays them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.geometry import forward_vector, heading_to, quat_to_yaw, wrap_angle
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.episodes.formats import DatasetError
from navprobe.eval.datasets import open_dataset
from navprobe.mapping.frontiers import find_frontiers
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.scripted.instruction import route_objectives
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.sim import scenarios as S
from navprobe.sim.house import HouseSpec
from navprobe.sim.scenario_params import PARAMS, house_and_sim
from navprobe.sim.scenario_pass import search_pass
from navprobe.sim.scenario_seen_early import (
    AWAY_DEG,
    first_heading,
    nearest_door,
    search_seen_early,
)
from navprobe.sim.scenario_turn import search_turn
from navprobe.sim.simulator import Action

CAM = CameraConfig(width=320, height=180)


def _house(spec):
    return house_and_sim(HouseSpec.parse(spec.scene_id).seed, spec.kind)


def _side_at_closest(locs: np.ndarray, point) -> tuple[int, str]:
    """Sign of (path direction x offset to the point) at the closest approach, y up:
    positive is left (a left turn is +yaw about +y)."""
    xz, p = locs[:, [0, 2]], np.asarray(point)[[0, 2]]
    k = int(np.argmin(np.linalg.norm(xz - p, axis=1)))
    d = xz[min(k + 1, len(xz) - 1)] - xz[max(k - 1, 0)]
    o = p - xz[k]
    return k, "left" if d[1] * o[0] - d[0] * o[1] > 0 else "right"


def test_the_cross_product_convention_matches_the_agents_left():
    yaw = 0.7
    ahead, left = forward_vector(yaw), forward_vector(yaw + math.pi / 2)
    locs = np.array([ahead * t for t in np.linspace(0.0, 3.0, 13)])
    assert _side_at_closest(locs, ahead * 1.5 + left)[1] == "left"
    assert _side_at_closest(locs, ahead * 1.5 - left)[1] == "right"


@pytest.mark.parametrize("name", list(S.SCENARIOS))
def test_generation_is_deterministic(name):
    first = S.scenario(name)
    house_and_sim.cache_clear()  # rebuild the house and simulator from the seed
    assert S.scenario(name) == first
    assert first.info["scenario"] == name and first.episode_id == name


# -- passed on one side ----------------------------------------------------------------


@pytest.mark.parametrize("name, side", [("pass_left", "left"), ("pass_right", "right")])
def test_the_landmark_is_passed_on_the_stated_side_and_a_turn_depends_on_it(name, side):
    spec = S.scenario(name)
    house, _ = _house(spec)
    landmark = next(o for o in house.objects if o.instance_id == spec.info["landmark_object_id"])
    assert sum(o.category == landmark.category for o in house.objects) == 1  # unambiguous
    locs = np.asarray(spec.gt_locations)
    k, seen_side = _side_at_closest(locs, landmark.center)
    assert seen_side == side == spec.info["landmark_side"]
    assert 3 <= k <= len(locs) - 4  # passed along the way, not at an end
    assert (
        np.min(np.linalg.norm(locs[:, [0, 2]] - np.asarray(landmark.center)[[0, 2]], axis=1)) < 2.5
    )
    steps = route_objectives(spec.instruction)
    passing = f"pass the {landmark.category} on your {side}"
    at = next(i for i, s in enumerate(steps) if s.lower() == passing)
    assert any(s.lower().startswith("turn ") for s in steps[at + 1 :])  # a later step
    # the turn the instruction places after the pass is made after the closest approach
    yaws = [heading_to(a, b) for a, b in zip(locs[k:-1], locs[k + 1 :], strict=True)]
    assert any(abs(wrap_angle(y - yaws[0])) > math.radians(60) for y in yaws)


def test_the_twin_passes_the_same_landmark_the_other_way():
    left, right = S.scenario("pass_left"), S.scenario("pass_right")
    assert left.scene_id == right.scene_id
    assert left.info["landmark_object_id"] == right.info["landmark_object_id"]
    assert np.allclose(left.start_position, right.gt_locations[-1], atol=0.3)
    assert np.allclose(right.start_position, left.gt_locations[-1], atol=0.3)


# -- a turn after a room ---------------------------------------------------------------


@pytest.mark.parametrize(
    "name, order", [("turn_after_room", "after"), ("turn_before_room", "before")]
)
def test_the_turn_is_made_on_its_side_of_the_room_and_the_other_side_leads_elsewhere(name, order):
    spec = S.scenario(name)
    house, sim = _house(spec)
    room = house.rooms[spec.info["room_index"]]
    assert [r.type for r in house.rooms].count(room.type) == 1 and spec.info["turn_order"] == order
    steps = [s.lower() for s in route_objectives(spec.instruction)]
    turn_step = f"turn {spec.info['turn_side']}"
    enter_step = f"enter the {room.type.replace('_', ' ')}"
    first, second = (enter_step, turn_step) if order == "after" else (turn_step, enter_step)
    assert steps.index(first) + 1 == steps.index(second)
    locs = np.asarray(spec.gt_locations)
    inside = [room.rect.contains(p[0], p[2]) for p in locs]
    enter = inside.index(True)
    assert all(inside[enter : enter + 3])  # really in the room, not grazing its edge
    base = heading_to(locs[enter - 1], locs[enter])  # the heading through the entry
    sign = 1 if spec.info["turn_side"] == "left" else -1
    far = math.radians(60)
    if order == "after":  # the first change of heading by 60 deg or more is in the room
        k = next(i for i in range(enter, len(locs) - 1)
                 if abs(wrap_angle(heading_to(locs[i], locs[i + 1]) - base)) >= far)  # fmt: skip
        assert inside[k] and k > enter
        assert sign * wrap_angle(heading_to(locs[k], locs[min(k + 4, len(locs) - 1)]) - base) > 0
        at, ahead = locs[enter - 1], heading_to(locs[enter - 2], locs[enter])
    else:  # the latest heading 60 deg or more off, before the entry, is in the room left
        k = next(i for i in range(enter - 1, 0, -1)
                 if abs(wrap_angle(heading_to(locs[i - 1], locs[i]) - base)) >= far)  # fmt: skip
        left_room = house.room_at(locs[enter - 1][0], locs[enter - 1][2], 0)
        assert left_room.rect.contains(locs[k][0], locs[k][2]) and not any(inside[k:enter])
        assert sign * wrap_angle(base - heading_to(locs[max(k - 4, 0)], locs[k])) > 0
        at, ahead = locs[enter + 1], heading_to(locs[enter], locs[enter + 2])
    # the same turn on the other side of the entry, then straight on, ends far from the goal
    sim.reset(at, ahead + sign * math.pi / 2)
    for _ in range(40):
        if sim.step(Action.MOVE_FORWARD).collided:
            break
    end = np.asarray(sim.pose.position)
    assert sim.geodesic_distance(end, spec.goal_position) > spec.goal_radius


# -- an ObjectNav target seen early and left behind -------------------------------------


def _start_panorama(spec):
    env = BuiltinEnv(camera=CAM)
    env.reset(spec)
    pano = capture_panorama(env)
    env.close()
    return pano


def _frontier_headings(spec, pano) -> tuple[float, float]:
    """Headings from the start to the largest and to the nearest frontier of the map the
    agent builds from its start panorama (the agent's own mapping code)."""
    grid = OccupancyMap()
    for view in pano.views:
        grid.integrate(view, pano.pose)
    points = [
        np.array([f.point[0], 0.0, f.point[1]]) for f in find_frontiers(grid.grid, grid.config)
    ]
    start = np.asarray(spec.start_position)
    nearest = min(points, key=lambda p: float(np.linalg.norm((p - start)[[0, 2]])))
    return heading_to(start, points[0]), heading_to(start, nearest)


def _off_deg(a: float, b: float) -> float:
    return abs(math.degrees(wrap_angle(a - b)))


def frontiers_lead_away(spec) -> bool:
    """The `accept` of search_seen_early: the largest and the nearest frontier of the
    start panorama's map both lead 90 deg or more away from the way to the target."""
    _, sim = _house(spec)
    points = [vp for g in spec.object_goals for vp in g.view_points]
    to_goal = first_heading(sim, np.asarray(spec.start_position), points)
    largest, nearest = _frontier_headings(spec, _start_panorama(spec))
    return _off_deg(largest, to_goal) >= 90 and _off_deg(nearest, to_goal) >= 90


def test_the_objectnav_target_is_seen_from_the_start_while_exploration_leads_away():
    spec = S.scenario("seen_early")
    house, sim = _house(spec)
    (goal,) = spec.object_goals
    assert sum(o.category == spec.object_category for o in house.objects) == 1
    target = next(o for o in house.objects if o.instance_id == goal.object_id)
    start = np.asarray(spec.start_position)
    assert house.room_at(start[0], start[2], 0).index != target.room  # seen through a door
    pano = _start_panorama(spec)
    shares = [float((v.segmentation == goal.object_id).mean()) for v in pano.views]
    assert max(shares) >= 0.002  # the sensor detector's smallest object
    detector = SensorDetector([spec.object_category], seed=0)
    found = [d for k, v in enumerate(pano.views) for d in detector.detect(v, k)]
    centre = np.asarray(target.center)[[0, 2]]
    assert any(
        d.category == spec.object_category
        and np.linalg.norm(np.asarray(d.position)[[0, 2]] - centre) < 1.5
        for d in found
    )  # a true detection, located at the target
    # the shortest path to the target against the first exploration directions
    to_goal = first_heading(sim, start, list(goal.view_points))
    largest, nearest = _frontier_headings(spec, pano)
    assert _off_deg(largest, to_goal) >= 90 and _off_deg(nearest, to_goal) >= 90
    door = nearest_door(house, sim, start)
    assert _off_deg(heading_to(start, door[1]), to_goal) >= AWAY_DEG
    assert _off_deg(quat_to_yaw(spec.start_rotation), heading_to(start, door[1])) < 1.0


# -- the searches that found the parameters ---------------------------------------------


def test_the_route_searches_find_the_written_parameters():
    assert search_turn("after") == PARAMS["turn_after_room"]
    assert search_pass() == PARAMS["pass_left"]


@pytest.mark.slow
def test_the_slower_searches_find_the_written_parameters():
    assert search_turn("before") == PARAMS["turn_before_room"]
    assert search_seen_early(accept=frontiers_lead_away) == PARAMS["seen_early"]


# -- datasets and the agent --------------------------------------------------------------


def test_scenarios_open_as_builtin_datasets():
    vln = open_dataset("builtin:scenario:vln")
    assert vln.kind == "vln" and [e.episode_id for e in vln.episodes] == list(S.GROUPS["vln"])
    one = open_dataset("builtin:scenario:seen_early")
    assert one.kind == "objectnav" and one.episodes == (S.scenario("seen_early"),)
    with pytest.raises(DatasetError, match="unknown scenario 'nope'"):
        open_dataset("builtin:scenario:nope")


def _play(name: str, ablation: str, tmp_path, max_decisions: int):
    config = AgentConfig(ablation=ablation, max_decisions=max_decisions)
    agent = NavProbeAgent(ScriptedReasoner(), config, lambda c: SensorDetector(c, seed=1))
    metrics = run_one(BuiltinEnv(camera=CAM), S.scenario(name), agent, tmp_path, {})
    return metrics, [s for s in read_trace(tmp_path) if s["decision"] >= 0]


@pytest.mark.parametrize("ablation", ["full", "no_retrieval_no_ekm"])
@pytest.mark.parametrize("name", list(S.SCENARIOS))
def test_the_scripted_agent_plays_the_first_decisions(name, ablation, tmp_path):
    metrics, steps = _play(name, ablation, tmp_path, max_decisions=3)
    assert metrics["ended_by"] in ("stop", "decision budget", "action budget"), metrics
    assert steps and [s["decision"] for s in steps] == list(range(len(steps)))
    if ablation == "no_retrieval_no_ekm":
        assert not any(s["retrieval_rounds"] for s in steps)


@pytest.mark.slow
@pytest.mark.parametrize("ablation", ["full", "no_retrieval_no_ekm"])
@pytest.mark.parametrize("name", list(S.SCENARIOS))
def test_the_scripted_agent_plays_each_scenario_to_the_end(name, ablation, tmp_path):
    metrics, steps = _play(name, ablation, tmp_path, max_decisions=40)
    assert metrics["ended_by"] in ("stop", "decision budget", "action budget"), metrics
    assert steps[-1]["action"]["type"] == "STOP" or metrics["ended_by"] != "stop"


def test_sim_scenarios_writes_them_in_the_official_formats(tmp_path):
    import subprocess
    import sys

    from navprobe.episodes import load_episodes

    res = subprocess.run(
        [sys.executable, "-m", "navprobe.cli.main", "sim", "scenarios", "--out", str(tmp_path)],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    vln = load_episodes(tmp_path / "vln" / "scenarios" / "scenarios.json.gz")
    objectnav = load_episodes(tmp_path / "objectnav" / "scenarios" / "scenarios.json.gz")
    assert [e.info["scenario"] for e in vln] == list(S.GROUPS["vln"])
    for k, e in enumerate(vln):
        want = S.scenario(e.info["scenario"])
        assert e.episode_id == str(k) and e.instruction == want.instruction
        assert np.allclose(e.gt_locations, want.gt_locations, atol=1e-4)
        assert np.allclose(e.start_position, want.start_position, atol=1e-4)
    (seen,) = objectnav
    want = S.scenario("seen_early")
    assert seen.object_category == want.object_category and seen.episode_id == "seen_early"
    assert [g.object_id for g in seen.object_goals] == [g.object_id for g in want.object_goals]
