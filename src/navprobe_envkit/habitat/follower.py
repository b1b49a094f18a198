"""The `move_to` control loop, written against injected callables so it runs without
habitat (the backend binds them to habitat-lab's ShortestPathFollower and the Env).

Actions are habitat's discrete ids: STOP 0, MOVE_FORWARD 1, TURN_LEFT 2, TURN_RIGHT 3.
Points are world-frame (x, y, z), y up, metres; arrival is judged by planar (x-z)
distance, as the authors' adapter does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

STOP, MOVE_FORWARD, TURN_LEFT, TURN_RIGHT = 0, 1, 2, 3
STOP_RADIUS = 0.3  # metres


@dataclass(frozen=True)
class FollowResult:
    """Actions taken, whether the agent ended within the stop radius, and whether the
    episode's action budget ran out on the way."""

    actions: int
    reached: bool
    truncated: bool


def follow(
    goal: Sequence[float],
    next_action: Callable[[Sequence[float]], int],
    step: Callable[[int], bool],
    distance: Callable[[Sequence[float]], float],
    max_actions: int,
    stop_radius: float = STOP_RADIUS,
) -> FollowResult:
    """Walk towards `goal` with at most `max_actions` actions.

    `next_action(goal)` is the follower's next action (STOP once within its goal radius or
    when it cannot plan; STOP is never executed here: ending the episode is the agent's
    call); `step(action)` acts and returns False when the episode's budget is spent;
    `distance(goal)` is the agent's planar distance to `goal` now (metres).
    """
    actions, truncated = 0, False
    while actions < max_actions:
        action = next_action(goal)
        if action == STOP:
            break
        if not step(action):
            truncated = True
            break
        actions += 1
    return FollowResult(actions, distance(goal) < stop_radius, truncated)


NAVIGABLE_Y_DELTA = 0.5  # metres: habitat-sim's `is_navigable` default height tolerance
SNAP_MAX_HEIGHT_DELTA = 0.5  # metres: a snapped goal further above or below is another floor


def planar_distance(a: Sequence[float], b: Sequence[float]) -> float:
    """Horizontal (x-z) distance between world points, metres."""
    return math.hypot(float(a[0]) - float(b[0]), float(a[2]) - float(b[2]))


def snap_to_island(
    goal: Sequence[float],
    agent_position: Sequence[float],
    snap: Callable[[Sequence[float], int], Sequence[float]],
    island_of: Callable[[Sequence[float]], int],
) -> list | None:
    """The navigable point nearest `goal` on the agent's navmesh island, or None when there
    is none (habitat-sim's `snap_point` answers NaNs then)."""
    snapped = [float(v) for v in snap(goal, island_of(agent_position))]
    return snapped if all(math.isfinite(v) for v in snapped) else None


def choose_goal(
    goal: Sequence[float],
    agent_position: Sequence[float],
    is_navigable: Callable[[Sequence[float], float], bool],
    snap: Callable[[Sequence[float], int], Sequence[float]],
    island_of: Callable[[Sequence[float]], int],
) -> list | None:
    """The point `move_to` walks to, never on another floor than the agent's for a goal
    that is not navigable.

    `goal` itself when it is navigable (within NAVIGABLE_Y_DELTA of the navmesh,
    `is_navigable(point, max_y_delta)`) on the agent's island, as given. Otherwise the
    nearest navigable point of the agent's island if it is within SNAP_MAX_HEIGHT_DELTA
    of the agent's height; else the nearest one to the goal's (x, z) at the agent's
    height, if that is; else None (stay). The authors keep the raw goal in that last
    case, but habitat's path planner then snaps it itself, onto the other floor: on an
    exported two-floor house, 2 of 3 goals 1.8 m above a blocked floor-0 spot were
    walked to on floor 1.
    """
    point = [float(v) for v in goal]
    if is_navigable(point, NAVIGABLE_Y_DELTA) and island_of(point) == island_of(agent_position):
        return point
    agent_y = float(agent_position[1])
    for query in (point, [point[0], agent_y, point[2]]):
        snapped = snap_to_island(query, agent_position, snap, island_of)
        if snapped is not None and abs(snapped[1] - agent_y) <= SNAP_MAX_HEIGHT_DELTA:
            return snapped
    return None
