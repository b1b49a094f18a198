"""The fixed parameters of the scenario episodes, found once by each scenario's search,
and the one-floor houses and simulators the episodes are built on.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from navprobe.sim.episodes import OBJECTNAV_RADIUS, VLN_RADIUS
from navprobe.sim.furnish import PlacedObject
from navprobe.sim.house import House, generate_house
from navprobe.sim.simulator import SimConfig, Simulator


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


@lru_cache(maxsize=8)
def house_and_sim(seed: int, kind: str) -> tuple[House, Simulator]:
    """The one-floor house of `seed` and a simulator with the agent radius of `kind`."""
    house = generate_house(seed, floors=1)
    radius = VLN_RADIUS if kind == "vln" else OBJECTNAV_RADIUS
    return house, Simulator(house, SimConfig(agent_radius=radius))


def object_by_id(house: House, instance_id: int) -> PlacedObject:
    """The object of `house` with `instance_id` (StopIteration when there is none)."""
    return next(o for o in house.objects if o.instance_id == instance_id)


def unique_in_house(house: House, obj: PlacedObject) -> bool:
    """True when `obj` is the only object of its category in `house`."""
    return sum(o.category == obj.category for o in house.objects) == 1
