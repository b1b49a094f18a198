"""Episode generators on built-in houses: VLN (instruction following) and ObjectNav.

VLN: start and goal in different rooms, geodesic 5-20 m, the goal in front of a
landmark of the goal room; the simulator's shortest-path follower gives the dense
ground truth (positions after each forward step, 0.25 m apart, and the actions) and a
sparse reference path; the instruction is derived from the route's events.
ObjectNav: a target category present in the house, goal view points within 1.0 m of
every object of that category with a line of sight from camera height.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from navprobe.core.episode import EpisodeSpec, ObjectGoal
from navprobe.core.geometry import heading_to, wrap_angle, yaw_to_quat
from navprobe.sim.follower import ShortestPathFollower
from navprobe.sim.furnish import OBJECTNAV_TARGETS, PlacedObject
from navprobe.sim.furniture_placement import front_direction
from navprobe.sim.house import House, generate_house
from navprobe.sim.instructions import RouteEvent, describe_route
from navprobe.sim.raycast import first_hits
from navprobe.sim.simulator import Action, SimConfig, Simulator

VLN_RADIUS, OBJECTNAV_RADIUS = 0.10, 0.18
VLN_RANGE = (5.0, 20.0)  # geodesic start-goal distance, metres
OBJECTNAV_RANGE = (3.0, 20.0)
VIEW_RADIUS = 1.0  # view points lie within this distance of the object, metres
LANDMARKS = {
    "bed", "sofa", "toilet", "tv_monitor", "plant", "dining_table", "table", "desk",
    "wardrobe", "bookshelf", "bathtub", "refrigerator", "stove", "piano", "fireplace",
    "armchair", "dresser", "washing_machine", "shower", "coffee_table", "sink", "chair",
    "lamp", "kitchen_counter",
}  # fmt: skip
MAX_ACTIONS = 500


def _random_cell(sim: Simulator, rng: np.random.Generator, room=None) -> np.ndarray | None:
    """A navigable position (x, y, z), inside `room` when given."""
    grid = sim.grid
    floor = room.floor if room is not None else int(rng.integers(len(grid.layers)))
    mask = grid.layers[floor].navigable.copy()
    if room is not None:
        keep = np.zeros_like(mask)
        keep[grid.cell_slices(room.rect.inset(0.3))] = True
        mask &= keep
    cells = np.argwhere(mask)
    if len(cells) == 0:
        return None
    i, j = cells[int(rng.integers(len(cells)))]
    x, z = grid.cell_center(int(i), int(j))
    return np.array([x, grid.surface_y(x, z, floor), z])


def in_front_of(sim: Simulator, obj: PlacedObject) -> np.ndarray | None:
    """A navigable point about 0.5 m in front of an object, on its floor."""
    dx, dz = front_direction(obj.facing)
    cx, _, cz = obj.center
    half = (obj.rect.width if dx else obj.rect.depth) / 2
    x, z = cx + dx * (half + 0.5), cz + dz * (half + 0.5)
    if not sim.grid.is_navigable(x, z, obj.floor):
        return None
    return np.array([x, sim.grid.surface_y(x, z, obj.floor), z])


def follow(sim: Simulator, start: np.ndarray, yaw: float, goal: np.ndarray, radius: float = 0.25):
    """Run the follower from `start` to `goal`: (locations, actions) or None.

    Locations are the start and the position after every forward step that moved
    (0.25 m, less when the step ended against geometry), as in VLN-CE gt files.
    """
    sim.reset(start, yaw)
    follower = ShortestPathFollower(sim, goal_radius=radius)
    locations, actions = [sim.pose.position], []
    while len(actions) < MAX_ACTIONS - 1:
        a = follower.next_action(goal)
        if a is None:
            return locations, [*actions, int(Action.STOP)]
        res = sim.step(a)
        actions.append(int(a))
        if a == Action.MOVE_FORWARD and res.pose.position != locations[-1]:
            locations.append(res.pose.position)
    return None


# --- VLN -------------------------------------------------------------------------------


def turn_events(actions: list[int], turn_deg: float) -> list[RouteEvent]:
    """Net turns of at least 60 deg between straight stretches of >= 1 m."""
    events, acc, since, start_idx, loc = [], 0.0, 0.0, 0, 0
    for a in actions:
        if a in (Action.TURN_LEFT, Action.TURN_RIGHT):
            if acc == 0.0:
                start_idx = loc
            acc += turn_deg if a == Action.TURN_LEFT else -turn_deg
            since = 0.0
        elif a == Action.MOVE_FORWARD:
            loc += 1
            since += 0.25
            if since >= 1.0 and acc != 0.0:
                if abs(acc) >= 150:
                    events.append(RouteEvent(start_idx, "turn", side="around"))
                elif abs(acc) >= 60:
                    events.append(
                        RouteEvent(start_idx, "turn", side="left" if acc > 0 else "right")
                    )
                acc = 0.0
    return events


def room_events(house: House, sim: Simulator, locs: np.ndarray) -> list[RouteEvent]:
    rooms = []
    for k, p in enumerate(locs):
        r = house.room_at(p[0], p[2], sim.grid.floor_of(p))
        if r is not None and (not rooms or rooms[-1][1].index != r.index):
            rooms.append((k, r))
    events = [RouteEvent(0, "exit", rooms[0][1].type)] if len(rooms) > 1 else []
    events += [RouteEvent(k, "enter", r.type) for k, r in rooms[1:]]
    floors = [sim.grid.floor_of(p) for p in locs]
    for k in range(1, len(floors)):
        if floors[k] != floors[k - 1]:
            # the climb starts where the path first reaches the stairs
            k0 = next(
                i
                for i in range(k - 1, -1, -1)
                if not sim.grid.on_stairs(locs[i][0], locs[i][2], 0) or i == 0
            )
            events.append(
                RouteEvent(k0, "stairs", side="up" if floors[k] > floors[k - 1] else "down")
            )
    return events


def _pass_events(house, sim, locs, goal_obj, rng) -> list[RouteEvent]:
    """Up to two landmarks the route passes within 1.2 m, with the side they are on."""
    found = []
    for obj in house.objects:
        if obj.category not in LANDMARKS or obj is goal_obj:
            continue
        near = [k for k, p in enumerate(locs) if beside(house, sim, obj, p)]
        if near and 3 <= near[0] <= len(locs) - 4:
            k = near[len(near) // 2]
            found.append(RouteEvent(k, "pass", obj.category, passing_side(locs, k, obj)))
    same = {}
    for ev in found:  # a category that appears twice is ambiguous: keep neither
        same.setdefault(ev.subject, []).append(ev)
    unique = [v[0] for v in same.values() if len(v) == 1]
    rng.shuffle(unique)
    return unique[:2]


def beside(house: House, sim: Simulator, obj: PlacedObject, p) -> bool:
    """True when position `p` is in the object's room and within 1.2 m of it."""
    floor = sim.grid.floor_of(p)
    room = house.room_at(p[0], p[2], floor)
    return (
        floor == obj.floor and room is not None and room.index == obj.room
        and _rect_dist(obj.rect, p[0], p[2]) <= 1.2
    )  # fmt: skip


def _rect_dist(rect, x: float, z: float) -> float:
    dx = max(rect.x0 - x, 0.0, x - rect.x1)
    dz = max(rect.z0 - z, 0.0, z - rect.z1)
    return math.hypot(dx, dz)


def passing_side(locs: np.ndarray, k: int, obj: PlacedObject) -> str:
    a, b = locs[max(k - 1, 0)], locs[min(k + 1, len(locs) - 1)]
    h = heading_to(a, b)
    rel = wrap_angle(heading_to(locs[k], np.asarray(obj.center)) - h)
    return "left" if rel > 0 else "right"


def vln_episode(house: House, sim: Simulator, rng: np.random.Generator, episode_id: int,
                tries: int = 40) -> EpisodeSpec | None:  # fmt: skip
    """One VLN episode in `house`, or None if no valid route was found."""
    for _ in range(tries):
        start_room, goal_room = rng.choice(len(house.rooms), 2, replace=False)
        objs = [o for o in house.objects if o.room == goal_room and o.category in LANDMARKS]
        start = _random_cell(sim, rng, house.rooms[start_room])
        if start is None or not objs:
            continue
        goal_obj = objs[int(rng.integers(len(objs)))]
        goal = in_front_of(sim, goal_obj)
        if goal is None:
            continue
        d = sim.geodesic_distance(start, goal)
        if not VLN_RANGE[0] <= d <= VLN_RANGE[1]:
            continue
        yaw = float(rng.uniform(-math.pi, math.pi))
        route = follow(sim, start, yaw, goal)
        if route is None:
            continue
        locs, actions = np.asarray(route[0]), route[1]
        ambiguous = sum(o.category == goal_obj.category and o.room == goal_room for o in objs) > 1
        subject = house.rooms[goal_room].type if ambiguous else goal_obj.category
        stop = RouteEvent(len(locs) - 1, "stop", subject, relation="in" if ambiguous else "near")
        events = room_events(house, sim, locs) + turn_events(actions, sim.config.turn_deg)
        events += _pass_events(house, sim, locs, goal_obj, rng)
        events = [*sorted(events, key=lambda e: e.index), stop]
        return EpisodeSpec(
            episode_id=str(episode_id), trajectory_id=episode_id, scene_id=house.spec.scene_id,
            kind="vln", start_position=tuple(start), start_rotation=yaw_to_quat(yaw),
            instruction=describe_route(events, rng), goal_position=tuple(goal), goal_radius=3.0,
            reference_path=tuple(map(tuple, reference_waypoints(locs))),
            gt_locations=tuple(map(tuple, locs)), gt_actions=tuple(actions),
            geodesic_distance=round(d, 4),
        )  # fmt: skip
    return None


def reference_waypoints(locs: np.ndarray, every: int = 8) -> np.ndarray:
    """Reference waypoints about 2 m apart (as R2R's), always with start and end."""
    idx = sorted({*range(0, len(locs), every), len(locs) - 1})
    return locs[idx]


# --- ObjectNav -----------------------------------------------------------------------


def view_points(house: House, sim: Simulator, obj: PlacedObject, spacing: float = 0.25):
    """Navigable positions within VIEW_RADIUS of `obj` that see it from camera height."""
    grid = sim.grid
    r = obj.rect.inset(-VIEW_RADIUS)
    rows, cols = grid.cell_slices(r)
    step = max(1, round(spacing / grid.res))
    out = []
    for i in range(rows.start, rows.stop, step):
        for j in range(cols.start, cols.stop, step):
            x, z = grid.cell_center(i, j)
            if grid.layers[obj.floor].navigable[i, j] and _rect_dist(obj.rect, x, z) <= VIEW_RADIUS:
                out.append((x, grid.surface_y(x, z, obj.floor), z))
    if not out:
        return []
    eyes = np.asarray(out) + np.array([0.0, sim.config.camera.height_m, 0.0])
    target = np.asarray(obj.center)
    seen = first_hits(house.scene, eyes, target[None, :] - eyes) == obj.instance_id
    return [p for p, ok in zip(out, seen, strict=True) if ok]


def object_goals(house: House, sim: Simulator, category: str) -> list[ObjectGoal]:
    """Every object of `category` in `house` that has view points, as ObjectNav goals."""
    out = []
    for obj in (o for o in house.objects if o.category == category):
        vps = view_points(house, sim, obj)
        if vps:
            out.append(ObjectGoal(object_id=obj.instance_id, object_category=category,
                                  position=obj.center, view_points=tuple(vps)))  # fmt: skip
    return out


def objectnav_episode(house: House, sim: Simulator, rng: np.random.Generator, episode_id: int,
                      tries: int = 40) -> EpisodeSpec | None:  # fmt: skip
    """One ObjectNav episode in `house`, or None if none was found."""
    category = str(rng.choice(OBJECTNAV_TARGETS))
    goals = object_goals(house, sim, category)
    if not goals:
        return None
    field = sim.geodesics.field_to_any([vp for g in goals for vp in g.view_points])
    for _ in range(tries):
        start = _random_cell(sim, rng)
        if start is None:
            continue
        d = field.at(start)
        if OBJECTNAV_RANGE[0] <= d <= OBJECTNAV_RANGE[1]:
            yaw = float(rng.uniform(-math.pi, math.pi))
            closest = min(goals, key=lambda g: sim.geodesics.field_to_any(g.view_points).at(start))
            return EpisodeSpec(
                episode_id=str(episode_id), scene_id=house.spec.scene_id, kind="objectnav",
                start_position=tuple(start), start_rotation=yaw_to_quat(yaw),
                object_category=category, object_goals=tuple(goals), geodesic_distance=round(d, 4),
                info={"euclidean_distance": round(float(np.linalg.norm(
                    np.asarray(closest.position) - start)), 4),
                    "closest_goal_object_id": closest.object_id},
            )  # fmt: skip
    return None


# --- batches ---------------------------------------------------------------------------


def iter_episodes(kind: str, count: int, seed: int, two_floor_share: float = 0.3,
                  per_house: int = 5) -> Iterator[EpisodeSpec]:  # fmt: skip
    """`count` episodes of `kind` ("vln" | "objectnav") over houses drawn from `seed`."""
    if kind not in ("vln", "objectnav"):
        raise ValueError(f"unknown episode kind {kind!r} (expected vln or objectnav)")
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    make: Callable = vln_episode if kind == "vln" else objectnav_episode
    radius = VLN_RADIUS if kind == "vln" else OBJECTNAV_RADIUS
    made, house_k = 0, 0
    while made < count:
        house = generate_house(seed * 10_000 + house_k, two_floor_share=two_floor_share)
        sim = Simulator(house, SimConfig(agent_radius=radius))
        rng = np.random.default_rng([seed, house_k])
        for _ in range(min(per_house, count - made)):
            ep = make(house, sim, rng, made)
            if ep is not None:
                made += 1
                yield ep
        house_k += 1
