"""A shortest-path follower, as Habitat's ShortestPathFollower: discrete actions along
the geodesic towards a goal until within `goal_radius` (geodesic metres), and
`walk_to`, the simulator's move to a point with it. The follower drives a `Simulator`;
the simulator knows nothing of it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navprobe.core.geometry import heading_to, wrap_angle
from navprobe.sim.geodesic import DistanceField
from navprobe.sim.simulator import Action, Simulator

LOOKAHEAD_CELLS = 40  # how far along the descent path an aim point may lie (2 m at 5 cm)
NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


@dataclass(frozen=True)
class MoveResult:
    """Outcome of `walk_to`: the actions taken and where they led."""

    target: tuple[float, float, float]  # the goal actually pursued (snapped if needed)
    actions: list[int]
    positions: list[tuple[float, float, float]]  # after each action
    reached: bool  # within the follower's goal radius of `target`


def walk_to(sim: Simulator, point, max_actions: int = 100, goal_radius: float = 0.3) -> MoveResult:
    """Walk `sim`'s agent towards `point` with the shortest-path follower until within
    `goal_radius` (geodesic metres) or `max_actions` actions; no STOP is emitted.

    A goal off the navigable space, or unreachable from here, is replaced by the
    nearest navigable point of the agent's own connected region.
    """
    target = sim.reachable_target(point)
    follower = ShortestPathFollower(sim, goal_radius)
    actions, positions = [], []
    while len(actions) < max_actions:
        a = follower.next_action(target)
        if a is None:
            break
        sim.step(a)
        actions.append(int(a))
        positions.append(sim.pose.position)
    reached = sim.geodesics.distance(sim.pose.xyz, target) < goal_radius
    return MoveResult(target, actions, positions, reached)


class ShortestPathFollower:
    """Greedy follower of the geodesic towards one goal on one simulator."""

    def __init__(self, sim: Simulator, goal_radius: float = 0.3):
        self.sim, self.goal_radius = sim, goal_radius
        self._plan: list[Action] = []

    def next_action(self, goal) -> Action | None:
        """The next action towards the point `goal`, or None once within `goal_radius`."""
        return self.next_action_on(self.sim.geodesics.field(goal))

    def next_action_on(self, field: DistanceField) -> Action | None:
        """The next action down a distance field, or None once within `goal_radius`.

        The agent turns towards the farthest point of the descent path in straight
        sight and walks; when that forward step would not get closer (a corner, a door
        jamb), it commits to the turn-then-forward sequence with the most progress per
        action, as a greedy geodesic follower does.
        """
        pos = self.sim.pose.xyz
        d = field.at(pos)
        if d < self.goal_radius or not math.isfinite(d):
            self._plan.clear()
            return None
        if self._plan:
            return self._plan.pop(0)
        aim = self._aim_point(field, pos)
        err = wrap_angle(heading_to(pos, aim) - self.sim.pose.yaw)
        half = math.radians(self.sim.config.turn_deg) / 2
        if abs(err) > half + 1e-6:
            return Action.TURN_LEFT if err > 0 else Action.TURN_RIGHT
        if self._progress(field, d, 0) > 0.02 or self._onto_goal_floor(field):
            return Action.MOVE_FORWARD
        self._plan = self._greedy_plan(field, d)
        return self._plan.pop(0)

    def _progress(self, field: DistanceField, d: float, turns: int) -> float:
        """Geodesic progress (m) of one forward step after `turns` turns (+ = left)."""
        return self._step_gain(field, d, turns)[0]

    def _step_gain(self, field: DistanceField, d: float, turns: int) -> tuple[float, bool]:
        """Progress of one forward step after `turns` turns, and whether it collides. A step
        over the stairs' top edge off the floor of all the goals gains -inf: a field is
        offset there by the nearest link's distance only, so it looks closer than it is."""
        yaw = self.sim.pose.yaw
        self.sim._yaw = yaw + turns * math.radians(self.sim.config.turn_deg)
        try:
            nxt, floor, collided = self.sim.try_forward()
        finally:
            self.sim._yaw = yaw
        if floor != self.sim.floor and self._goal_floor(field) == self.sim.floor:
            return -math.inf, collided
        return d - field.at(nxt), collided

    def _greedy_plan(self, field: DistanceField, d: float) -> list[Action]:
        n = round(360 / self.sim.config.turn_deg)
        best, plan = 0.0, [Action.TURN_LEFT]
        least_loss, escape = -math.inf, None
        for k in range(-(n // 2), n // 2 + 1):
            progress, collided = self._step_gain(field, d, k)
            turn = Action.TURN_LEFT if k > 0 else Action.TURN_RIGHT
            moves = [turn] * abs(k) + [Action.MOVE_FORWARD]
            if k != 0 and progress / (abs(k) + 1) > best + 1e-9:
                best, plan = progress / (abs(k) + 1), moves
            elif not collided and progress > least_loss:
                least_loss, escape = progress, moves
        # Wedged against geometry (no step gets closer): take the free step that loses the
        # least rather than turn on the spot forever.
        return plan if best > 0.0 or escape is None else escape

    def _goal_floor(self, field: DistanceField) -> int | None:
        """The floor of all the goals of `field`; None when they lie on both floors."""
        floors = {self.sim.grid.floor_of(g) for g in field.goals}
        return floors.pop() if len(floors) == 1 else None

    def _onto_goal_floor(self, field: DistanceField) -> bool:
        """True when a free forward step crosses the stairs' top edge onto the floor of all
        the goals: the way on, although the offset field may not look closer there."""
        _, floor, collided = self.sim.try_forward()
        return not collided and floor != self.sim.floor and floor == self._goal_floor(field)

    def _aim_point(self, field: DistanceField, pos: np.ndarray) -> np.ndarray:
        """Farthest point along the steepest-descent path still in straight sight."""
        grid, floor = self.sim.grid, self.sim.floor
        f = field.fields[floor]
        i, j = grid.cell(pos[0], pos[2])
        path = []
        for _ in range(LOOKAHEAD_CELLS):
            best = min(
                ((f[i + di, j + dj], i + di, j + dj) for di, dj in NEIGHBOURS
                 if grid.in_bounds(i + di, j + dj)),
                default=(np.inf, i, j),
            )  # fmt: skip
            if not best[0] < f[i, j]:
                break
            _, i, j = best
            path.append(grid.cell_center(i, j))
        if not path:
            return self._across_stairs(pos, floor)
        for x, z in reversed(path):
            if _line_clear(grid, floor, pos[0], pos[2], x, z):
                return np.array([x, pos[1], z])
        x, z = path[0]
        return np.array([x, pos[1], z])

    def _across_stairs(self, pos: np.ndarray, floor: int) -> np.ndarray:
        """At the top edge of the stairs the way on is across it (up from floor 0): towards
        the middle of the flight 0.5 m past the edge, clear of its sides and railing."""
        st = self.sim.grid.stairs
        sign = 1.0 if floor == 0 else -1.0
        if st is None:
            return pos
        (cx, cz), (dx, dz) = st.rect.center, st.direction
        reach = st.run / 2 + sign * 0.5
        return np.array([cx + dx * reach, pos[1], cz + dz * reach])


def _line_clear(grid, floor: int, x0: float, z0: float, x1: float, z1: float) -> bool:
    n = max(1, math.ceil(math.hypot(x1 - x0, z1 - z0) / (grid.res / 2)))
    return all(
        grid.is_navigable(x0 + (x1 - x0) * k / n, z0 + (z1 - z0) * k / n, floor)
        for k in range(1, n + 1)
    )
