"""Safety checks of the robot server: goal radius, staleness and deadlines.

Positions are Habitat world points (metres); times are seconds. Clocks are injected
(any callable returning seconds), so tests need no real time. Message stamps are
compared with the node's ROS clock: system time, or the simulator's /clock under
`use_sim_time` (a stamp 1.7e9 s old means one side is sim time and the other is not).
"""

from __future__ import annotations

import math
import time
from typing import Callable, Sequence

Clock = Callable[[], float]
CLOCK_MISMATCH_S = 1e8  # s (3 years) between a stamp and the clock: not one time base


class GoalRefused(ValueError):
    """A goal the robot will not drive to (the agent's client raises ValueError)."""


class StaleData(RuntimeError):
    """A camera image or TF transform that is missing or older than allowed."""


class ActionTimeout(RuntimeError):
    """An action that did not finish before its deadline (it has been cancelled)."""


def planar_distance(a: Sequence[float], b: Sequence[float]) -> float:
    """Distance (metres) on the floor plane (Habitat x and z) between two points."""
    return math.hypot(float(a[0]) - float(b[0]), float(a[2]) - float(b[2]))


def check_goal(robot: Sequence[float], goal: Sequence[float], max_distance: float) -> float:
    """The floor distance from `robot` to `goal`; GoalRefused beyond `max_distance`."""
    if not all(math.isfinite(float(v)) for v in goal):
        raise GoalRefused(f"goal {list(goal)} is not a finite point")
    distance = planar_distance(robot, goal)
    if distance > max_distance:
        raise GoalRefused(f"goal ({goal[0]:.2f}, {goal[1]:.2f}, {goal[2]:.2f}) is "
                          f"{distance:.2f} m from the robot, beyond the safety radius "
                          f"max_goal_distance = {max_distance:g} m")  # fmt: skip
    return distance


def check_fresh(what: str, stamp_s: float | None, now_s: float, max_age_s: float,
                sim_time: bool = False) -> None:  # fmt: skip
    """StaleData if `what` never arrived (`stamp_s` None), is older than `max_age_s`, or is
    stamped so far from `now_s` (the node's clock: sim time from /clock if `sim_time`, else
    system time) that stamps and clock cannot share a time base. A stamp up to
    `CLOCK_MISMATCH_S` in the future counts as fresh (localisers post-date TF)."""
    if stamp_s is None:
        raise StaleData(f"no {what} received yet: check that it is published")
    age = now_s - stamp_s
    clock = "sim time (/clock)" if sim_time else "system clock"
    if age > max_age_s:
        hint = ("its stamps look like simulation time: start the server with --use-sim-time"
                if age > CLOCK_MISMATCH_S and not sim_time
                else "check that it is still published")  # fmt: skip
        raise StaleData(f"{what} is {age:.2f} s old (at most {max_age_s:g} s allowed) by the "
                        f"node's {clock}: {hint}")  # fmt: skip
    if -age > CLOCK_MISMATCH_S:
        hint = ("its stamps look like wall time: drop --use-sim-time (use_sim_time: false)"
                if sim_time else "check the publisher's clock")  # fmt: skip
        raise StaleData(f"{what} is stamped {-age:.3g} s ahead of the node's {clock}: {hint}")


class Deadline:
    """A point in time `seconds` after creation, on `clock`."""

    def __init__(self, seconds: float, clock: Clock = time.monotonic) -> None:
        self.seconds, self._clock = seconds, clock
        self._end = clock() + seconds

    def remaining(self) -> float:
        """Seconds left (negative once passed)."""
        return self._end - self._clock()

    def expired(self) -> bool:
        return self.remaining() <= 0.0
