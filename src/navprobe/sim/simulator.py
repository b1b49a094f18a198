"""The built-in simulator: an agent cylinder moving by discrete actions in a house.

Actions and their ids follow VLN-CE: STOP 0, MOVE_FORWARD 1, TURN_LEFT 2, TURN_RIGHT 3.
MOVE_FORWARD advances `forward_step` metres along the heading unless geometry is in
the way, in which case the agent stops at the last free point (no sliding). Turns
change the yaw by `turn_deg` degrees (TURN_LEFT is positive yaw, about +y). Positions
are the agent's base on the walking surface, Habitat world frame.

The simulator steps; walking to a point is the shortest-path follower's job
(`sim.follower`, which drives a simulator and is above it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from navprobe.core.camera import CameraConfig, camera_to_world
from navprobe.core.geometry import Pose, forward_vector
from navprobe.sim.geodesic import Geodesics
from navprobe.sim.house import House
from navprobe.sim.navgrid import NavGrid


class Action(IntEnum):
    STOP = 0
    MOVE_FORWARD = 1
    TURN_LEFT = 2
    TURN_RIGHT = 3


@dataclass(frozen=True)
class SimConfig:
    """Simulator settings (defaults: the paper's Habitat configuration for VLN-CE)."""

    forward_step: float = 0.25  # metres
    turn_deg: float = 30.0
    agent_radius: float = 0.10  # 0.18 for ObjectNav
    grid_res: float = 0.05  # metres per navigation cell
    camera: CameraConfig = field(default_factory=CameraConfig)

    def __post_init__(self) -> None:
        if self.forward_step <= 0 or not 0 < self.turn_deg <= 180:
            raise ValueError("forward_step must be > 0 and turn_deg in (0, 180]")


@dataclass(frozen=True)
class StepResult:
    action: Action
    collided: bool
    pose: Pose


class Simulator:
    """Agent state and motion in one house; rendering is created on first use."""

    def __init__(self, house: House, config: SimConfig | None = None):
        self.house = house
        self.config = config or SimConfig()
        self.grid = NavGrid(house, self.config.agent_radius, self.config.grid_res)
        self.geodesics = Geodesics(self.grid)
        self._renderer = None
        self._pos = np.zeros(3)
        self._yaw = 0.0
        self._floor = 0

    # -- state -------------------------------------------------------------------------
    def reset(self, position, yaw: float) -> Pose:
        """Place the agent at `position` (snapped to the walking surface) facing `yaw`."""
        p = np.asarray(position, float)
        floor = self.grid.floor_of(p)
        if not self.grid.is_navigable(p[0], p[2], floor):
            raise ValueError(f"start position {p.round(3).tolist()} is not navigable")
        self._floor = floor
        self._pos = np.array([p[0], self.grid.surface_y(p[0], p[2], floor), p[2]])
        self._yaw = float(yaw)
        return self.pose

    @property
    def pose(self) -> Pose:
        return Pose(tuple(float(v) for v in self._pos), self._yaw)

    @property
    def floor(self) -> int:
        return self._floor

    # -- motion --------------------------------------------------------------------------
    def step(self, action: Action | int) -> StepResult:
        action = Action(action)
        collided = False
        if action == Action.MOVE_FORWARD:
            collided = self._forward()
        elif action in (Action.TURN_LEFT, Action.TURN_RIGHT):
            sign = 1.0 if action == Action.TURN_LEFT else -1.0
            self._yaw = math.remainder(
                self._yaw + sign * math.radians(self.config.turn_deg), math.tau
            )
        return StepResult(action, collided, self.pose)

    def try_forward(self, distance: float | None = None) -> tuple[np.ndarray, int, bool]:
        """Where MOVE_FORWARD would lead (position, floor, collided) without moving."""
        dist = self.config.forward_step if distance is None else distance
        d = forward_vector(self._yaw)
        n = max(1, math.ceil(dist / (self.grid.res / 2)))
        pos, floor = self._pos.copy(), self._floor
        for k in range(1, n + 1):
            x, z = self._pos[0] + d[0] * dist * k / n, self._pos[2] + d[2] * dist * k / n
            f = self._next_floor(pos, floor, x, z)
            if not self.grid.is_navigable(x, z, f):
                return pos, floor, True
            pos, floor = np.array([x, self.grid.surface_y(x, z, f), z]), f
        return pos, floor, False

    def _forward(self) -> bool:
        self._pos, self._floor, collided = self.try_forward()
        return collided

    def _next_floor(self, pos: np.ndarray, floor: int, x: float, z: float) -> int:
        """Floor after moving from `pos` to (x, z): crossing the stairs' top edge changes it."""
        st = self.grid.stairs
        if st is None:
            return floor
        was, now = st.progress(pos[0], pos[2]), st.progress(x, z)
        across = st.rect.inset(-1e-9)
        lateral = across.contains(x, z) or across.contains(pos[0], pos[2])
        if (
            floor == 0
            and lateral
            and was < st.run <= now
            and self.grid.on_stairs(pos[0], pos[2], 0)
        ):
            return 1
        if floor == 1 and lateral and now < st.run <= was:
            return 0
        return floor

    def reachable_target(self, point) -> tuple[float, float, float]:
        """`point` if reachable, else the nearest cell of the agent's region on its floor
        (where a move towards `point` can end)."""
        p = np.asarray(point, float)
        if math.isfinite(self.geodesics.distance(self._pos, p)):
            return tuple(float(v) for v in p)
        i, j = self.grid.cell(self._pos[0], self._pos[2])
        region = self.grid.island(self._floor, i, j)
        x, z = self.grid.snap(p[0], p[2], self._floor, within=region)
        return (x, self.grid.surface_y(x, z, self._floor), z)

    # -- sensing -------------------------------------------------------------------------
    def renderer(self):
        if self._renderer is None:
            from navprobe.sim.render import Renderer

            self._renderer = Renderer(self.house.scene, self.config.camera)
        return self._renderer

    def render(self, view_yaw: float = 0.0):
        """The camera frame at the current pose, turned by `view_yaw` radians."""
        return self.renderer().render(camera_to_world(self.pose, self.config.camera, view_yaw))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # -- ground truth (evaluator and episode generation only) ------------------------------
    def geodesic_distance(self, a, b) -> float:
        return self.geodesics.distance(a, b)
