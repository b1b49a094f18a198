"""What each scenario claims, recomputed from its house's ground truth (for tests):
sides and indices along the dense route, distances in metres, headings in radians.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import heading_to, quat_to_yaw
from navprobe.sim.house import HouseSpec
from navprobe.sim.scenario_params import PARAMS, house_and_sim, object_by_id
from navprobe.sim.scenario_routes import Route
from navprobe.sim.scenario_seen_early import first_heading, nearest_door, start_views
from navprobe.sim.scenario_turn import ORDERS, other_turn_end, turn_around_room
from navprobe.sim.scenarios import SCENARIOS


def closest_side(locs: np.ndarray, point: Sequence[float]) -> tuple[int, str]:
    """(index, side) of a point at the path's closest approach: the sign of the vertical
    component of (path direction x offset to the point); positive is left (y up)."""
    xz = np.asarray(locs)[:, [0, 2]]
    p = np.asarray(point, float)[[0, 2]]
    k = int(np.argmin(np.linalg.norm(xz - p, axis=1)))
    d = xz[min(k + 1, len(xz) - 1)] - xz[max(k - 1, 0)]
    o = p - xz[k]
    cross_y = d[1] * o[0] - d[0] * o[1]
    return k, "left" if cross_y > 0 else "right"


def facts(name: str) -> dict:
    """What the scenario claims, recomputed from the house's ground truth."""
    spec = SCENARIOS[name]()
    if spec.kind == "objectnav":
        return _seen_facts(spec)
    house, sim = house_and_sim(house_seed_of(spec), "vln")
    locs = np.asarray(spec.gt_locations)
    if "landmark_object_id" in spec.info:
        obj = object_by_id(house, spec.info["landmark_object_id"])
        k, side = closest_side(locs, obj.center)
        return {"side": side, "closest_index": k, "landmark": obj.category,
                "passed_within_m": float(np.min(np.linalg.norm(
                    locs[:, [0, 2]] - np.asarray(obj.center)[[0, 2]], axis=1)))}  # fmt: skip
    p = PARAMS[name]
    route = Route(locs[0], 0.0, np.asarray(spec.goal_position), locs, spec.gt_actions)
    order = ORDERS[name]
    enter, turn = turn_around_room(house, sim, route, p.room, order)
    end = other_turn_end(sim, route, enter, turn, order)
    end_room = house.room_at(end[0], end[2], 0)
    return {"enter_index": enter.index, "turn_index": turn.index, "turn_side": turn.side,
            "turn_room": house.room_at(*locs[turn.index][[0, 2]], 0).index,
            "other_end_room": None if end_room is None else end_room.index,
            "other_end_to_goal_m": sim.geodesic_distance(end, spec.goal_position)}  # fmt: skip


def _seen_facts(spec: EpisodeSpec) -> dict:
    """The `seen_early` claims: one instance, seen at the start, the door leading away."""
    house, sim = house_and_sim(house_seed_of(spec), "objectnav")
    start = np.asarray(spec.start_position)
    (goal,) = spec.object_goals
    yaw = quat_to_yaw(spec.start_rotation)
    views = start_views(sim, start, yaw)
    door = nearest_door(house, sim, start)
    to_goal = first_heading(sim, start, list(goal.view_points))
    return {
        "instances": sum(o.category == spec.object_category for o in house.objects),
        "shares": [float((v == goal.object_id).mean()) for v in views],
        "door_heading": heading_to(start, door[1]), "goal_heading": to_goal,
        "start_room": house.room_at(start[0], start[2], 0).index,
        "target_room": object_by_id(house, goal.object_id).room,
    }  # fmt: skip


def house_seed_of(spec: EpisodeSpec) -> int:
    """The house seed of a built-in scene id."""
    return HouseSpec.parse(spec.scene_id).seed
