"""Scenario `seen_early`: an ObjectNav episode whose target (the only one of its category
in the house) is in view from the start, through a door, while the start room's
nearest door leads away from it: returning needs remembering where it was seen.
Starts are (x, z) metres on floor 0; yaws and headings radians about +y.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence

import numpy as np

from navprobe.core.camera import CameraConfig, camera_to_world
from navprobe.core.episode import EpisodeSpec, ObjectGoal
from navprobe.core.geometry import heading_to, wrap_angle, yaw_to_quat
from navprobe.sim.episodes import object_goals
from navprobe.sim.furnish import OBJECTNAV_TARGETS, PlacedObject
from navprobe.sim.house import House, doors_of
from navprobe.sim.layout import Door
from navprobe.sim.scenario_params import PARAMS, SearchParams, house_and_sim, unique_in_house
from navprobe.sim.simulator import Simulator

VIEW_CAMERA = CameraConfig(width=320, height=180)  # renders for the visibility check
MIN_SHARE = 0.004  # the target's share of a start view's pixels (detector: >= 0.002)
AWAY_DEG = 90.0  # the nearest door and the way to the target differ by at least this


def start_views(sim: Simulator, position: np.ndarray, yaw: float) -> list[np.ndarray]:
    """Instance-id images of the four views of a start panorama (headings yaw + k 90 deg)."""
    from navprobe.sim.render import Renderer

    sim.reset(position, yaw)
    renderer = Renderer(sim.house.scene, VIEW_CAMERA)
    try:
        return [
            renderer.render(camera_to_world(sim.pose, VIEW_CAMERA, k * math.pi / 2)).instance
            for k in range(4)
        ]
    finally:
        renderer.close()


def nearest_door(
    house: House, sim: Simulator, position: np.ndarray
) -> tuple[Door, np.ndarray] | None:
    """The door of the start room nearest (geodesic) to `position`, and its middle."""
    room = house.room_at(position[0], position[2], 0)
    if room is None:
        return None
    best = None
    for door in doors_of(house.plan, room):
        mid = (door.lo + door.hi) / 2
        x, z = (door.coord, mid) if door.axis == "x" else (mid, door.coord)
        x, z = sim.grid.snap(x, z, 0)
        point = np.array([x, 0.0, z])
        d = sim.geodesic_distance(position, point)
        if math.isfinite(d) and (best is None or d < best[0]):
            best = (d, door, point)
    return None if best is None else (best[1], best[2])


def first_heading(
    sim: Simulator, start: np.ndarray, goal_points: Sequence[Sequence[float]]
) -> float:
    """Heading of the follower's shortest path to any of `goal_points` over its first
    1.5 m (from the start)."""
    field = sim.geodesics.field_to_any(goal_points)
    from navprobe.sim.follower import ShortestPathFollower

    sim.reset(start, 0.0)
    follower = ShortestPathFollower(sim, goal_radius=0.25)
    for _ in range(60):
        a = follower.next_action_on(field)
        if a is None:
            break
        sim.step(a)
        if np.linalg.norm(np.asarray(sim.pose.position) - np.asarray(start)) >= 1.5:
            break
    return heading_to(np.asarray(start), np.asarray(sim.pose.position))


def seen_early_scenario(name: str = "seen_early") -> EpisodeSpec:
    """The episode `name` from its `PARAMS`."""
    p = PARAMS[name]
    assert isinstance(p, SearchParams)
    return seen_early_episode(p, name)


def seen_early_episode(p: SearchParams, name: str = "seen_early") -> EpisodeSpec:
    """The ObjectNav episode of `p`: its start and yaw, the goal of its (unique) category."""
    house, sim = house_and_sim(p.house_seed, "objectnav")
    x, z = p.start_xz
    start = np.array([x, sim.grid.surface_y(x, z, 0), z])
    goals = object_goals(house, sim, p.category)
    d = sim.geodesics.field_to_any([vp for g in goals for vp in g.view_points]).at(start)
    (goal,) = goals
    return EpisodeSpec(
        episode_id=name, scene_id=house.spec.scene_id, kind="objectnav",
        start_position=tuple(start), start_rotation=yaw_to_quat(p.yaw),
        object_category=p.category, object_goals=tuple(goals), geodesic_distance=round(d, 4),
        info={"scenario": name, "closest_goal_object_id": goal.object_id,
              "euclidean_distance": round(float(np.linalg.norm(
                  np.asarray(goal.position) - start)), 4)},
    )  # fmt: skip


def search_seen_early(
    seeds: Iterable[int] = range(0, 60),
    per_house: int = 60,
    accept: Callable[[EpisodeSpec], bool] | None = None,
) -> SearchParams | None:
    """The first start (on a 0.5 m lattice of each house) outside the room of a target
    unique in the house, 3-10 m from it, that sees it in a start view (>= MIN_SHARE of
    the pixels) while the start room's nearest door is not on the way to it (the
    headings differ by AWAY_DEG or more); the start faces that door. `accept` may
    refuse a candidate episode on more grounds (the agent's own frontiers, which the
    simulator cannot compute: see tests/test_scenarios.py)."""
    for seed in seeds:
        house, sim = house_and_sim(seed, "objectnav")
        for obj in house.objects:
            if obj.category not in OBJECTNAV_TARGETS or not unique_in_house(house, obj):
                continue
            goals = object_goals(house, sim, obj.category)
            if not goals:
                continue
            for found in _seen_early_starts(house, sim, obj, goals, per_house):
                params = SearchParams(seed, obj.category, *found)
                if accept is None or accept(seen_early_episode(params)):
                    return params
    return None


def _seen_early_starts(
    house: House, sim: Simulator, obj: PlacedObject, goals: list[ObjectGoal], limit: int
) -> Iterator[tuple[tuple[float, float], float]]:
    """Fitting starts ((x, z), yaw facing the nearest door), at most `limit` tried."""
    field = sim.geodesics.field_to_any([vp for g in goals for vp in g.view_points])
    tried = 0
    for room in house.rooms:
        if room.index == obj.room:
            continue
        r = room.rect.inset(0.4)
        for x in np.arange(math.ceil(r.x0 * 2) / 2, r.x1, 0.5):
            for z in np.arange(math.ceil(r.z0 * 2) / 2, r.z1, 0.5):
                x, z = float(x), float(z)
                if not sim.grid.is_navigable(x, z, 0) or not 3.0 <= field.at((x, 0.0, z)) <= 10.0:
                    continue
                start = np.array([x, 0.0, z])
                door = nearest_door(house, sim, start)
                if door is None:
                    continue
                to_door = heading_to(start, door[1])
                to_goal = first_heading(sim, start, [vp for g in goals for vp in g.view_points])
                if abs(math.degrees(wrap_angle(to_door - to_goal))) < AWAY_DEG:
                    continue
                tried += 1
                if tried > limit:
                    return
                views = start_views(sim, start, to_door)
                if max(float((v == obj.instance_id).mean()) for v in views) >= MIN_SHARE:
                    yield (x, z), round(to_door, 4)
