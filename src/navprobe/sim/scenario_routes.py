"""The VLN scenario episodes' shared assembly: the follower's route between two object
fronts and the episode of its events, in the generator's plain phrasings.

Positions are world (x, y, z) metres, y up; yaws radians about +y; the dense route is
the follower's locations 0.25 m apart, as in the generated VLN episodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import heading_to, yaw_to_quat
from navprobe.sim.episodes import follow, in_front_of, reference_waypoints, room_events, turn_events
from navprobe.sim.furnish import PlacedObject
from navprobe.sim.house import House
from navprobe.sim.instructions import PHRASES, RouteEvent, pretty
from navprobe.sim.scenario_params import RouteParams, house_and_sim, object_by_id
from navprobe.sim.simulator import Simulator

VLN_GOAL_RADIUS = 3.0  # as the generated VLN episodes (success within 3 m)


@dataclass(frozen=True)
class Route:
    """A follower route: dense locations (0.25 m apart), actions, start yaw, goal."""

    start: np.ndarray
    yaw: float
    goal: np.ndarray
    locs: np.ndarray
    actions: tuple[int, ...]

    def room_events(self, house: House, sim: Simulator) -> list[RouteEvent]:
        """The exits, entries and stairs along the route (`episodes.room_events`)."""
        return room_events(house, sim, self.locs)

    def turn_events(self, sim: Simulator) -> list[RouteEvent]:
        """The route's net turns (`episodes.turn_events`)."""
        return turn_events(list(self.actions), sim.config.turn_deg)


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


def route_of(p: RouteParams, reverse: bool = False) -> tuple[House, Simulator, Route]:
    """The house, simulator and route of `p` (`reverse`: from the goal object to the start
    object); RuntimeError when the route is not walkable."""
    house, sim = house_and_sim(p.house_seed, "vln")
    a, b = object_by_id(house, p.start_object), object_by_id(house, p.goal_object)
    if reverse:
        a, b = b, a
    start, goal = in_front_of(sim, a), in_front_of(sim, b)
    route = None if start is None or goal is None else route_between(sim, start, goal)
    if route is None:
        raise RuntimeError(f"scenario route in house {p.house_seed} is not walkable")
    return house, sim, route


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


def vln_spec(name: str, house: House, sim: Simulator, route: Route,
             events: list[RouteEvent], info: dict) -> EpisodeSpec:  # fmt: skip
    """The VLN episode `name` of `route`, instructed by `events`, `info` added to its info."""
    locs = route.locs
    return EpisodeSpec(
        episode_id=name, scene_id=house.spec.scene_id, kind="vln",
        start_position=tuple(route.start), start_rotation=yaw_to_quat(route.yaw),
        instruction=plain_instruction(events), goal_position=tuple(route.goal),
        goal_radius=VLN_GOAL_RADIUS, reference_path=tuple(map(tuple, reference_waypoints(locs))),
        gt_locations=tuple(map(tuple, locs)), gt_actions=route.actions,
        geodesic_distance=round(sim.geodesic_distance(route.start, route.goal), 4),
        info={"scenario": name, **info},
    )  # fmt: skip


def stop_event(house: House, route: Route, goal_obj: PlacedObject) -> RouteEvent:
    """The route's last event: stop near `goal_obj`."""
    return RouteEvent(len(route.locs) - 1, "stop", goal_obj.category, relation="near")
