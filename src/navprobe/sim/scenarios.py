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

This module is their catalogue; each scenario is built in its own module
(`scenario_pass`, `scenario_turn`, `scenario_seen_early`), the VLN ones with the shared
route assembly of `scenario_routes`. The fixed parameters (house seed, endpoints) were
found once by each module's `search_*` function with the simulator's own navigation
(`find_all()` re-runs them, about a minute in all) and are written in
`scenario_params.PARAMS` (tests/test_scenarios.py checks, from the house's ground
truth, the property each scenario claims). The episodes are rebuilt from those
parameters, deterministically. Datasets: `builtin:scenario:<name>`,
`builtin:scenario:vln`, `builtin:scenario:objectnav`.
"""

from __future__ import annotations

from collections.abc import Callable

from navprobe.core.episode import EpisodeSpec
from navprobe.sim.scenario_params import RouteParams, SearchParams
from navprobe.sim.scenario_pass import pass_scenario, search_pass
from navprobe.sim.scenario_seen_early import search_seen_early, seen_early_scenario
from navprobe.sim.scenario_turn import search_turn, turn_scenario


def find_all() -> dict[str, RouteParams | SearchParams | None]:
    """Re-run the searches (how `scenario_params.PARAMS` was found)."""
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
