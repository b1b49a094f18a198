"""Stopping the robot when the server ends (Ctrl-C, SIGTERM or an error), without ROS.

rclpy's own signal handlers shut its context down on SIGINT, before a Nav2 goal's
cancellation can be sent and confirmed; the server starts rclpy without them
(`SignalHandlerOptions.NO`) and installs `StopSignals` instead: the first SIGINT or
SIGTERM raises `StopRequested` in the main thread, which unwinds the server (the goal
runner cancels its goal on the way out), and `stop_robot` then cancels whatever still
runs, waits (at most `cancel_wait_s`) until Nav2 says each goal has ended, sends a zero
velocity on the velocity path if there is one, and reports in one line. Only then is
rclpy shut down. Later signals while stopping are ignored, so a second Ctrl-C cannot
cut the wait short.
"""

from __future__ import annotations

import contextlib
import signal
import sys
import time
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Protocol, Sequence

from navprobe_envkit.ros2.actions import VelocityPort
from navprobe_envkit.ros2.safety import Clock, Deadline

SIGNALS = (signal.SIGINT, signal.SIGTERM)
STOP_POLL_S = 0.02  # s between checks while waiting for Nav2
_deferred = {"depth": 0, "signal": ""}  # open `uninterrupted` blocks; a signal come inside


class StopRequested(KeyboardInterrupt):
    """SIGINT or SIGTERM: unwind the server, then stop the robot."""

    def __init__(self, signal_name: str) -> None:
        super().__init__(signal_name)
        self.signal_name = signal_name


class StopSignals:
    """While entered, SIGINT and SIGTERM raise `StopRequested` once (main thread only);
    later ones, or any after `hold()`, print a line and are ignored. The previous
    handlers come back on exit."""

    def __init__(self) -> None:
        self.received: list[str] = []
        self._held = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> StopSignals:
        for sig in SIGNALS:
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    def hold(self) -> None:
        """From now on signals never interrupt: the robot is being stopped."""
        self._held = True

    def _handle(self, signum: int, _frame: object) -> None:
        name = signal.Signals(signum).name
        self.received.append(name)
        if self._held:
            print(f"{name}: already stopping the robot, waiting for Nav2", file=sys.stderr)
            return
        self._held = True
        if _deferred["depth"]:
            _deferred["signal"] = name  # raised when the `uninterrupted` block ends
        else:
            raise StopRequested(name)


@contextlib.contextmanager
def uninterrupted() -> Iterator[None]:
    """A block `StopRequested` cannot cut in two (sending a goal and keeping its future):
    a signal that comes inside is raised when the block ends."""
    _deferred["depth"] += 1
    try:
        yield
    finally:
        _deferred["depth"] -= 1
        name = _deferred["signal"]
        if name and not _deferred["depth"]:
            _deferred["signal"] = ""
            raise StopRequested(name)


class Cancellable(Protocol):
    """One action client's last goal, as `stop_robot` sees it."""

    name: str

    def active(self) -> bool:
        """True while the last goal may still run (sent and not yet ended)."""

    def cancel(self) -> None:
        """Ask for its cancellation once; call again until sent (a goal being accepted)."""

    def refused(self) -> bool:
        """True once the action server has rejected the cancellation."""

    def status(self) -> str:
        """The last goal's end (actions.SUCCEEDED, ABORTED, CANCELED) or ACTIVE."""


@dataclass(frozen=True)
class StopReport:
    """What stopping did: `line` for the operator; `confirmed` False means check the robot."""

    line: str
    confirmed: bool


def stop_robot(goals: Sequence[Cancellable], velocity: VelocityPort | None,
               timeout_s: float, clock: Clock = time.monotonic,
               sleep: Callable[[float], None] = time.sleep) -> StopReport:  # fmt: skip
    """Cancel every active goal, wait at most `timeout_s` until each has ended (or its
    cancellation is refused), then command zero velocity if `velocity` is given."""
    running = [goal for goal in goals if goal.active()]
    deadline = Deadline(timeout_s, clock)
    while True:
        for goal in running:
            goal.cancel()
        waiting = [goal for goal in running if goal.active()]
        refused = [goal.name for goal in waiting if goal.refused()]
        if not waiting or refused or deadline.expired():
            break
        sleep(STOP_POLL_S)
    if velocity is not None:
        velocity.send(0.0)
    zero = "; zero velocity sent" if velocity is not None else ""
    if refused:
        return StopReport(f"{', '.join(refused)} refused the cancel{zero}: check the robot", False)
    if waiting:
        names = ", ".join(goal.name for goal in waiting)
        return StopReport(f"cancel not confirmed within {timeout_s:g} s ({names} still "
                          f"active){zero}: check the robot", False)  # fmt: skip
    if not running:
        return StopReport(f"no goal active{zero}", True)
    ends = ", ".join(f"{goal.name} ended {goal.status()}" for goal in running)
    return StopReport(f"goal cancelled, confirmed ({ends}){zero}", True)
