"""Scenarios `turn_after_room` / `turn_before_room`: a VLN route enters a named room and
only then turns ("enter the living room, then turn right ..."), or turns just before
entering it; the same turn taken on the other side of the entry leads somewhere else
(more than the success radius from the goal). Positions metres, headings radians.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import heading_to
from navprobe.sim.episodes import LANDMARKS, in_front_of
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
from navprobe.sim.scenario_routes import (
    VLN_GOAL_RADIUS,
    Route,
    route_between,
    route_of,
    stop_event,
    vln_spec,
)
from navprobe.sim.simulator import Action, Simulator

# When each turn scenario turns: after or before entering its room.
ORDERS = {"turn_after_room": "after", "turn_before_room": "before"}


def _entered(house: House, route: Route, sim: Simulator, room_index: int) -> RouteEvent | None:
    """The route's entry into room `room_index` when it enters it exactly once."""
    enters = [
        e for e in route.room_events(house, sim)
        if e.kind == "enter" and house.room_at(*route.locs[e.index][[0, 2]], 0).index == room_index
    ]  # fmt: skip
    return enters[0] if len(enters) == 1 else None


def turn_around_room(
    house: House, sim: Simulator, route: Route, room_index: int, order: str
) -> tuple[RouteEvent, RouteEvent] | None:
    """(enter, turn) when the route enters room `room_index` once and, for `order`
    "after", its next turn is made in that room (at least 0.5 m in); for "before", its
    last turn before the entry is made in the room it leaves (0.5 m or more before)."""
    enter = _entered(house, route, sim, room_index)
    if enter is None:
        return None
    turns = [t for t in route.turn_events(sim) if t.side != "around"]
    if order == "after":
        turns = [t for t in turns if t.index > enter.index]
        turn = turns[0] if turns else None
        ok = turn is not None and turn.index >= enter.index + 2
    else:
        turns = [t for t in turns if t.index < enter.index]
        turn = turns[-1] if turns else None
        ok = turn is not None and 0 < turn.index <= enter.index - 2
    if not ok:
        return None
    at, before = route.locs[turn.index], route.locs[enter.index - 1]
    room = house.room_at(at[0], at[2], 0)
    wanted = room_index if order == "after" else house.room_at(before[0], before[2], 0).index
    return (enter, turn) if room is not None and room.index == wanted else None


def straight_from(
    sim: Simulator, position: np.ndarray, yaw: float, max_m: float = 10.0
) -> np.ndarray:
    """Where walking straight from `position` facing `yaw` ends (blocked, or `max_m`)."""
    sim.reset(position, yaw)
    for _ in range(int(max_m / sim.config.forward_step)):
        if sim.step(Action.MOVE_FORWARD).collided:
            break
    return np.asarray(sim.pose.position)


def other_turn_end(
    sim: Simulator, route: Route, enter: RouteEvent, turn: RouteEvent, order: str
) -> np.ndarray:
    """Where the same turn (90 deg to its side) taken on the other side of the room's
    entry, then a straight walk, leads: at the last place before the room for a turn
    made after it, at the second place inside for a turn made before it."""
    k = enter.index - 1 if order == "after" else min(enter.index + 1, len(route.locs) - 2)
    heading = heading_to(route.locs[max(k - 1, 0)], route.locs[k + 1])
    turned = heading + (math.pi / 2 if turn.side == "left" else -math.pi / 2)
    return straight_from(sim, route.locs[k], turned)


def turn_scenario(name: str) -> EpisodeSpec:
    """The turn episode `name` (a key of `ORDERS`), from its `PARAMS`."""
    p = PARAMS[name]
    assert isinstance(p, RouteParams) and p.room is not None
    order = ORDERS[name]
    house, sim, route = route_of(p)
    found = turn_around_room(house, sim, route, p.room, order)
    if found is None:
        raise RuntimeError(f"{name}: the route no longer turns {order} the room")
    _, turn = found
    events = route.room_events(house, sim) + route.turn_events(sim)
    events = sorted(events, key=lambda e: e.index)
    goal_obj = object_by_id(house, p.goal_object)
    info = {"room_index": p.room, "room_type": house.rooms[p.room].type,
            "turn_side": turn.side, "turn_order": order}  # fmt: skip
    return vln_spec(name, house, sim, route, [*events, stop_event(house, route, goal_obj)], info)


def search_turn(order: str = "after", seeds: Iterable[int] = range(0, 60)) -> RouteParams | None:
    """The first route between two landmark fronts (unique categories) that enters a room
    of a type unique in the house and turns after (or before) entering it, with at
    most five events, whose turn taken on the other side of the entry ends more than
    the success radius + 1 m from the goal, outside the goal room."""
    for seed in seeds:
        house, sim = house_and_sim(seed, "vln")
        types = [r.type for r in house.rooms]
        ends = [o for o in house.objects if o.category in LANDMARKS and unique_in_house(house, o)]
        for a in ends:
            for b in ends:
                if a.room == b.room:
                    continue
                start, goal = in_front_of(sim, a), in_front_of(sim, b)
                if start is None or goal is None:
                    continue
                if not 5.0 <= sim.geodesic_distance(start, goal) <= 14.0:
                    continue
                route = route_between(sim, start, goal)
                if route is None:
                    continue
                for room in house.rooms:
                    if room.index in (a.room, b.room) or types.count(room.type) != 1:
                        continue
                    if _turn_fits(house, sim, route, room.index, b, order):
                        return RouteParams(seed, a.instance_id, b.instance_id, room=room.index)
    return None


def _turn_fits(
    house: House, sim: Simulator, route: Route, room_index: int, goal_obj: PlacedObject, order: str
) -> bool:
    """True when `route` turns `order` entering room `room_index` with at most five events,
    and the same turn on the other side of the entry ends far from the goal, outside its room."""
    found = turn_around_room(house, sim, route, room_index, order)
    if found is None:
        return False
    events = route.room_events(house, sim) + route.turn_events(sim)
    if len(events) > 5:
        return False
    end = other_turn_end(sim, route, *found, order)
    room = house.room_at(end[0], end[2], 0)
    far = sim.geodesic_distance(end, route.goal) > VLN_GOAL_RADIUS + 1.0
    return far and (room is None or room.index != goal_obj.room)
