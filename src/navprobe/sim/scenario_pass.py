"""Scenarios `pass_left` / `pass_right`: a VLN route passes a landmark on one side, then
turns ("... pass the sofa on your left, then turn right ..."); the twin walks the same
stretch the other way, so the landmark is on the other side. Sides are seen along the
path with y up (left is +yaw).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from navprobe.core.episode import EpisodeSpec
from navprobe.sim.episodes import LANDMARKS, beside, in_front_of, passing_side
from navprobe.sim.furnish import PlacedObject
from navprobe.sim.house import House
from navprobe.sim.instructions import RouteEvent
from navprobe.sim.scenario_params import (
    PARAMS,
    RouteParams,
    house_and_sim,
    object_by_id,
    unique_in_house,
)
from navprobe.sim.scenario_routes import Route, route_between, route_of, stop_event, vln_spec
from navprobe.sim.simulator import Simulator


def pass_event(
    house: House, sim: Simulator, locs: np.ndarray, obj: PlacedObject
) -> RouteEvent | None:
    """The route's pass of `obj` (as the generator finds passes), or None."""
    near = [k for k, p in enumerate(locs) if beside(house, sim, obj, p)]
    if not near or not 3 <= near[0] <= len(locs) - 4:
        return None
    k = near[len(near) // 2]
    return RouteEvent(k, "pass", obj.category, passing_side(locs, k, obj))


def _pass_events(
    house: House, sim: Simulator, route: Route, landmark: PlacedObject
) -> list[RouteEvent] | None:
    """Rooms, turns and the pass of `landmark`, in route order, when a turn follows the
    pass (the step that depends on it); None otherwise."""
    passed = pass_event(house, sim, route.locs, landmark)
    if passed is None:
        return None
    turns = route.turn_events(sim)
    if not any(t.index > passed.index for t in turns):
        return None
    events = route.room_events(house, sim) + turns + [passed]
    return sorted(events, key=lambda e: e.index)


def pass_scenario(name: str, reverse: bool) -> EpisodeSpec:
    """The pass episode `name`: the route of `PARAMS["pass_left"]`, walked back if `reverse`."""
    p = PARAMS["pass_left"]
    assert isinstance(p, RouteParams) and p.landmark is not None
    house, sim, route = route_of(p, reverse)
    landmark = object_by_id(house, p.landmark)
    goal_obj = object_by_id(house, p.start_object if reverse else p.goal_object)
    events = _pass_events(house, sim, route, landmark)
    if events is None:
        raise RuntimeError(f"{name}: the route no longer passes the landmark before a turn")
    side = next(e.side for e in events if e.kind == "pass")
    info = {"landmark_object_id": landmark.instance_id, "landmark_side": side}
    return vln_spec(name, house, sim, route, [*events, stop_event(house, route, goal_obj)], info)


def search_pass(seeds: Iterable[int] = range(0, 60)) -> RouteParams | None:
    """The first route between two landmark fronts that passes a landmark unique in the
    house before a turn, both ways (left one way, right the other)."""
    for seed in seeds:
        house, sim = house_and_sim(seed, "vln")
        ends = [o for o in house.objects if o.category in LANDMARKS and unique_in_house(house, o)]
        for a in ends:
            for b in ends:
                if a.room == b.room or a.instance_id >= b.instance_id:
                    continue
                found = _pass_pair(house, sim, a, b, ends)
                if found is not None:
                    return RouteParams(seed, a.instance_id, b.instance_id, landmark=found)
    return None


def _pass_pair(
    house: House, sim: Simulator, a: PlacedObject, b: PlacedObject, landmarks: list[PlacedObject]
) -> int | None:
    """The id of a landmark passed on the left from `a` to `b` and on the right on the way
    back (the ends 5-14 m apart, at most six events each way), or None."""
    start, goal = in_front_of(sim, a), in_front_of(sim, b)
    if start is None or goal is None or not 5.0 <= sim.geodesic_distance(start, goal) <= 14.0:
        return None
    there, back = route_between(sim, start, goal), route_between(sim, goal, start)
    if there is None or back is None:
        return None
    for lm in landmarks:
        if lm.instance_id in (a.instance_id, b.instance_id):
            continue
        ev1, ev2 = _pass_events(house, sim, there, lm), _pass_events(house, sim, back, lm)
        if ev1 is None or ev2 is None:
            continue
        s1 = next(e.side for e in ev1 if e.kind == "pass")
        s2 = next(e.side for e in ev2 if e.kind == "pass")
        if s1 == "left" and s2 == "right" and len(ev1) <= 6 and len(ev2) <= 6:
            return lm.instance_id
    return None
