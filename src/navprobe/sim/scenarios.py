"""Purpose-written built-in episodes whose instructions depend on the past.

Each scenario is a real `EpisodeSpec` on a built-in house, made so that checking one
predicate needs memory of what was seen earlier:

- `pass_left` / `pass_right`: a VLN route that passes a landmark on one side and turns
  after it ("... pass the sofa on your left, then turn right ..."); the twin walks
  the same stretch the other way, so the same landmark is on the other side.
- `turn_after_room`: a VLN route that enters a named room and only then turns
  ("enter the living room, then turn right ..."); the same turn taken before the room
  leads somewhere else (more than the success radius from the goal).
  `turn_before_room`: the converse, a turn made just before entering a named room
  ("turn right, then enter the living room"); turning once inside leads elsewhere.
- `seen_early`: an ObjectNav episode whose target (the only one of its category in
  the house) is in view from the start, through a door, while the start room's
  nearest door leads away from it: returning needs remembering where it was seen.

The fixed parameters (house seed, endpoints) were found once by the `search_*`
functions below with the simulator's own navigation (`find_all()` re-runs them,
about a minute in all) and are written in `PARAMS`; `facts(name)` recomputes, from the
house's ground truth, the property each scenario claims (tests check it). The
episodes are rebuilt from those parameters, deterministically. Datasets:
`builtin:scenario:<name>`, `builtin:scenario:vln`, `builtin:scenario:objectnav`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from navprobe.core.camera import CameraConfig, camera_to_world
from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import heading_to, quat_to_yaw, wrap_angle, yaw_to_quat
from navprobe.sim.episodes import (
    LANDMARKS,
    OBJECTNAV_RADIUS,
    VLN_RADIUS,
    _beside,
    _in_front_of,
    _room_events,
    _side,
    _sparse,
    _turn_events,
    follow,
    object_goals,
)
from navprobe.sim.furnish import OBJECTNAV_TARGETS, PlacedObject
from navprobe.sim.house import House, HouseSpec, doors_of, generate_house
from navprobe.sim.instructions import PHRASES, RouteEvent, pretty
from navprobe.sim.layout import Door
from navprobe.sim.simulator import Action, SimConfig, Simulator

VLN_GOAL_RADIUS = 3.0  # as the generated VLN episodes (success within 3 m)
VIEW_CAMERA = CameraConfig(width=320, height=180)  # renders for the visibility check
MIN_SHARE = 0.004  # the target's share of a start view's pixels (detector: >= 0.002)
AWAY_DEG = 90.0  # the nearest door and the way to the target differ by at least this


# --- parameters found by search --------------------------------------------------------


@dataclass(frozen=True)
class RouteParams:
    """A VLN route between the fronts of two objects (instance ids) of one house."""

    house_seed: int
    start_object: int
    goal_object: int
    landmark: int | None = None  # the passed landmark (pass scenarios)
    room: int | None = None  # the room whose entry the turn follows or precedes


@dataclass(frozen=True)
class SearchParams:
    """An ObjectNav start (x, z on floor 0) and yaw in a house, for one category."""

    house_seed: int
    category: str
    start_xz: tuple[float, float]
    yaw: float


# Found once by find_all() (search_pass(), search_turn("after" | "before"), and
# search_seen_early() with the `accept` of tests/test_scenarios.py: the largest and
# the nearest frontier of the agent's start-panorama map also lead away from the
# target), over their default house seeds (0 up, one floor): the first fitting route
# or start. Search times here: 4, 2, 16 and 32 s.
PARAMS: dict[str, RouteParams | SearchParams] = {
    "pass_left": RouteParams(1, start_object=36, goal_object=41, landmark=49),
    "turn_after_room": RouteParams(0, start_object=52, goal_object=55, room=5),
    "turn_before_room": RouteParams(1, start_object=41, goal_object=36, room=3),
    "seen_early": SearchParams(0, "bed", start_xz=(9.5, 2.5), yaw=1.0951),
}


# --- houses ----------------------------------------------------------------------------


@lru_cache(maxsize=8)
def house_and_sim(seed: int, kind: str) -> tuple[House, Simulator]:
    """The one-floor house of `seed` and a simulator with the agent radius of `kind`."""
    house = generate_house(seed, floors=1)
    radius = VLN_RADIUS if kind == "vln" else OBJECTNAV_RADIUS
    return house, Simulator(house, SimConfig(agent_radius=radius))


def _object(house: House, instance_id: int) -> PlacedObject:
    return next(o for o in house.objects if o.instance_id == instance_id)


def _unique(house: House, obj: PlacedObject) -> bool:
    return sum(o.category == obj.category for o in house.objects) == 1


# --- VLN routes ------------------------------------------------------------------------


@dataclass(frozen=True)
class Route:
    """A follower route: dense locations (0.25 m apart), actions, start yaw, goal."""

    start: np.ndarray
    yaw: float
    goal: np.ndarray
    locs: np.ndarray
    actions: tuple[int, ...]

    def room_events(self, house: House, sim: Simulator) -> list[RouteEvent]:
        return _room_events(house, sim, self.locs)

    def turn_events(self, sim: Simulator) -> list[RouteEvent]:
        return _turn_events(list(self.actions), sim.config.turn_deg)


def route_between(sim: Simulator, start: np.ndarray, goal: np.ndarray) -> Route | None:
    """The follower's route from `start` to `goal`, starting yaw along the path's first
    metre (so no turn on the spot opens the route)."""
    first = follow(sim, start, 0.0, goal)
    if first is None or len(first[0]) < 5:
        return None
    yaw = heading_to(start, np.asarray(first[0][4]))
    route = follow(sim, start, yaw, goal)
    if route is None:
        return None
    return Route(start, yaw, goal, np.asarray(route[0]), tuple(route[1]))


def _route_of(p: RouteParams, reverse: bool = False) -> tuple[House, Simulator, Route]:
    house, sim = house_and_sim(p.house_seed, "vln")
    a, b = _object(house, p.start_object), _object(house, p.goal_object)
    if reverse:
        a, b = b, a
    start, goal = _in_front_of(sim, a), _in_front_of(sim, b)
    route = None if start is None or goal is None else route_between(sim, start, goal)
    if route is None:
        raise RuntimeError(f"scenario route in house {p.house_seed} is not walkable")
    return house, sim, route


def pass_event(house: House, sim: Simulator, locs: np.ndarray, obj: PlacedObject):
    """The route's pass of `obj` (as the generator finds passes), or None."""
    near = [k for k, p in enumerate(locs) if _beside(house, sim, obj, p)]
    if not near or not 3 <= near[0] <= len(locs) - 4:
        return None
    k = near[len(near) // 2]
    return RouteEvent(k, "pass", obj.category, _side(locs, k, obj))


def closest_side(locs: np.ndarray, point) -> tuple[int, str]:
    """(index, side) of a point at the path's closest approach: the sign of the vertical
    component of (path direction x offset to the point); positive is left (y up)."""
    xz = np.asarray(locs)[:, [0, 2]]
    p = np.asarray(point, float)[[0, 2]]
    k = int(np.argmin(np.linalg.norm(xz - p, axis=1)))
    d = xz[min(k + 1, len(xz) - 1)] - xz[max(k - 1, 0)]
    o = p - xz[k]
    cross_y = d[1] * o[0] - d[0] * o[1]
    return k, "left" if cross_y > 0 else "right"


def plain_instruction(events: list[RouteEvent]) -> str:
    """The instruction of `events` in the generator's phrasings, always the first one
    of each (and the sided form of a pass): two clauses a sentence, joined by ", then "."""

    def clause(ev: RouteEvent) -> str:
        s = pretty(ev.subject)
        if ev.kind == "turn":
            return PHRASES[f"turn_{ev.side}"][0]
        if ev.kind == "pass":
            return PHRASES["pass_side"][0].format(s=s, d=ev.side)
        if ev.kind == "stop":
            return PHRASES[f"stop_{ev.relation or 'near'}"][0].format(s=s)
        return PHRASES[ev.kind][0].format(s=s)

    clauses = [clause(e) for e in events]
    pairs = [", then ".join(clauses[k : k + 2]) for k in range(0, len(clauses), 2)]
    return " ".join(p[:1].upper() + p[1:] + "." for p in pairs)


def _vln_spec(name: str, house: House, sim: Simulator, route: Route,
              events: list[RouteEvent], info: dict) -> EpisodeSpec:  # fmt: skip
    locs = route.locs
    return EpisodeSpec(
        episode_id=name, scene_id=house.spec.scene_id, kind="vln",
        start_position=tuple(route.start), start_rotation=yaw_to_quat(route.yaw),
        instruction=plain_instruction(events), goal_position=tuple(route.goal),
        goal_radius=VLN_GOAL_RADIUS, reference_path=tuple(map(tuple, _sparse(locs))),
        gt_locations=tuple(map(tuple, locs)), gt_actions=route.actions,
        geodesic_distance=round(sim.geodesic_distance(route.start, route.goal), 4),
        info={"scenario": name, **info},
    )  # fmt: skip


def _stop(house: House, route: Route, goal_obj: PlacedObject) -> RouteEvent:
    return RouteEvent(len(route.locs) - 1, "stop", goal_obj.category, relation="near")


# -- passed on one side -------------------------------------------------------------------


def _pass_events(house, sim, route: Route, landmark: PlacedObject) -> list[RouteEvent] | None:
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
    p = PARAMS["pass_left"]
    assert isinstance(p, RouteParams) and p.landmark is not None
    house, sim, route = _route_of(p, reverse)
    landmark = _object(house, p.landmark)
    goal_obj = _object(house, p.start_object if reverse else p.goal_object)
    events = _pass_events(house, sim, route, landmark)
    if events is None:
        raise RuntimeError(f"{name}: the route no longer passes the landmark before a turn")
    side = next(e.side for e in events if e.kind == "pass")
    info = {"landmark_object_id": landmark.instance_id, "landmark_side": side}
    return _vln_spec(name, house, sim, route, [*events, _stop(house, route, goal_obj)], info)


def search_pass(seeds=range(0, 60)) -> RouteParams | None:
    """The first route between two landmark fronts that passes a landmark unique in the
    house before a turn, both ways (left one way, right the other)."""
    for seed in seeds:
        house, sim = house_and_sim(seed, "vln")
        ends = [o for o in house.objects if o.category in LANDMARKS and _unique(house, o)]
        for a in ends:
            for b in ends:
                if a.room == b.room or a.instance_id >= b.instance_id:
                    continue
                found = _pass_pair(house, sim, a, b, ends)
                if found is not None:
                    return RouteParams(seed, a.instance_id, b.instance_id, landmark=found)
    return None


def _pass_pair(house, sim, a, b, landmarks) -> int | None:
    start, goal = _in_front_of(sim, a), _in_front_of(sim, b)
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


# -- a turn after a room ------------------------------------------------------------------


def _entered(house, route: Route, sim, room_index: int) -> RouteEvent | None:
    """The route's entry into room `room_index` when it enters it exactly once."""
    enters = [
        e for e in route.room_events(house, sim)
        if e.kind == "enter" and house.room_at(*route.locs[e.index][[0, 2]], 0).index == room_index
    ]  # fmt: skip
    return enters[0] if len(enters) == 1 else None


def turn_around_room(
    house, sim, route: Route, room_index: int, order: str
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


def straight_from(sim: Simulator, position, yaw: float, max_m: float = 10.0) -> np.ndarray:
    """Where walking straight from `position` facing `yaw` ends (blocked, or `max_m`)."""
    sim.reset(position, yaw)
    for _ in range(int(max_m / sim.config.forward_step)):
        if sim.step(Action.MOVE_FORWARD).collided:
            break
    return np.asarray(sim.pose.position)


def other_turn_end(sim, route: Route, enter: RouteEvent, turn: RouteEvent, order: str):
    """Where the same turn (90 deg to its side) taken on the other side of the room's
    entry, then a straight walk, leads: at the last place before the room for a turn
    made after it, at the second place inside for a turn made before it."""
    k = enter.index - 1 if order == "after" else min(enter.index + 1, len(route.locs) - 2)
    heading = heading_to(route.locs[max(k - 1, 0)], route.locs[k + 1])
    turned = heading + (math.pi / 2 if turn.side == "left" else -math.pi / 2)
    return straight_from(sim, route.locs[k], turned)


def turn_scenario(name: str) -> EpisodeSpec:
    p = PARAMS[name]
    assert isinstance(p, RouteParams) and p.room is not None
    order = ORDERS[name]
    house, sim, route = _route_of(p)
    found = turn_around_room(house, sim, route, p.room, order)
    if found is None:
        raise RuntimeError(f"{name}: the route no longer turns {order} the room")
    _, turn = found
    events = route.room_events(house, sim) + route.turn_events(sim)
    events = sorted(events, key=lambda e: e.index)
    goal_obj = _object(house, p.goal_object)
    info = {"room_index": p.room, "room_type": house.rooms[p.room].type,
            "turn_side": turn.side, "turn_order": order}  # fmt: skip
    return _vln_spec(name, house, sim, route, [*events, _stop(house, route, goal_obj)], info)


ORDERS = {"turn_after_room": "after", "turn_before_room": "before"}


def search_turn(order: str = "after", seeds=range(0, 60)) -> RouteParams | None:
    """The first route between two landmark fronts (unique categories) that enters a room
    of a type unique in the house and turns after (or before) entering it, with at
    most five events, whose turn taken on the other side of the entry ends more than
    the success radius + 1 m from the goal, outside the goal room."""
    for seed in seeds:
        house, sim = house_and_sim(seed, "vln")
        types = [r.type for r in house.rooms]
        ends = [o for o in house.objects if o.category in LANDMARKS and _unique(house, o)]
        for a in ends:
            for b in ends:
                if a.room == b.room:
                    continue
                start, goal = _in_front_of(sim, a), _in_front_of(sim, b)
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


def _turn_fits(house, sim, route: Route, room_index: int, goal_obj, order: str) -> bool:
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


# -- an ObjectNav target seen early and left behind ---------------------------------------


def start_views(sim: Simulator, position, yaw: float) -> list[np.ndarray]:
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


def nearest_door(house: House, sim: Simulator, position) -> tuple[Door, np.ndarray] | None:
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


def first_heading(sim: Simulator, start, goal_points) -> float:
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
    p = PARAMS[name]
    assert isinstance(p, SearchParams)
    return seen_early_episode(p, name)


def seen_early_episode(p: SearchParams, name: str = "seen_early") -> EpisodeSpec:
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
    seeds=range(0, 60), per_house: int = 60, accept: Callable[[EpisodeSpec], bool] | None = None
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
            if obj.category not in OBJECTNAV_TARGETS or not _unique(house, obj):
                continue
            goals = object_goals(house, sim, obj.category)
            if not goals:
                continue
            for found in _seen_early_starts(house, sim, obj, goals, per_house):
                params = SearchParams(seed, obj.category, *found)
                if accept is None or accept(seen_early_episode(params)):
                    return params
    return None


def _seen_early_starts(house, sim, obj, goals, limit: int):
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


# --- facts (ground truth, for tests) ----------------------------------------------------


def facts(name: str) -> dict:
    """What the scenario claims, recomputed from the house's ground truth."""
    spec = SCENARIOS[name]()
    if spec.kind == "objectnav":
        return _seen_facts(spec)
    house, sim = house_and_sim(house_seed_of(spec), "vln")
    locs = np.asarray(spec.gt_locations)
    if "landmark_object_id" in spec.info:
        obj = _object(house, spec.info["landmark_object_id"])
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
        "target_room": _object(house, goal.object_id).room,
    }  # fmt: skip


def house_seed_of(spec: EpisodeSpec) -> int:
    return HouseSpec.parse(spec.scene_id).seed


def find_all() -> dict[str, RouteParams | SearchParams | None]:
    """Re-run the searches (how `PARAMS` was found)."""
    return {
        "pass_left": search_pass(),
        "turn_after_room": search_turn("after"),
        "turn_before_room": search_turn("before"),
        "seen_early": search_seen_early(),
    }


# --- the catalogue ------------------------------------------------------------------------

SCENARIOS: dict[str, Callable[[], EpisodeSpec]] = {
    "pass_left": lambda: pass_scenario("pass_left", reverse=False),
    "pass_right": lambda: pass_scenario("pass_right", reverse=True),
    "turn_after_room": lambda: turn_scenario("turn_after_room"),
    "turn_before_room": lambda: turn_scenario("turn_before_room"),
    "seen_early": seen_early_scenario,
}
GROUPS = {
    "vln": ("pass_left", "pass_right", "turn_after_room", "turn_before_room"),
    "objectnav": ("seen_early",),
}


def scenario(name: str) -> EpisodeSpec:
    """The scenario episode `name` (one of SCENARIOS)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r} (expected one of {', '.join(SCENARIOS)})")
    return SCENARIOS[name]()


def scenario_set(name: str) -> tuple[EpisodeSpec, ...]:
    """The episodes of a scenario name or group ("vln", "objectnav")."""
    return tuple(scenario(n) for n in GROUPS.get(name, (name,)))
