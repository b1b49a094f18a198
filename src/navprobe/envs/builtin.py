"""The built-in simulator behind the `Environment` protocol.

Observations are rendered camera views plus the agent's exact pose (an ideal
odometry); the sensor detector may read each view's segmentation. Goals, geodesics
and the house layout stay here and reach only `metrics()`.
"""

from __future__ import annotations

import numpy as np

from navprobe.core.camera import CameraConfig, camera_to_world
from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import quat_to_yaw
from navprobe.core.observation import MoveFrame, MoveOutcome, Observation, View
from navprobe.envs.base import EpisodeOver
from navprobe.sim.follower import ShortestPathFollower
from navprobe.sim.house import HouseSpec, generate_house
from navprobe.sim.oracle import Trajectory, episode_metrics, goal_field
from navprobe.sim.scene import CATEGORIES
from navprobe.sim.simulator import Action, SimConfig, Simulator

AGENT_RADIUS = {"vln": 0.10, "objectnav": 0.18}


class BuiltinEnv:
    """An `Environment` over built-in houses (scene ids `builtin/house_s<seed>_f<n>`)."""

    def __init__(
        self, camera: CameraConfig | None = None, turn_deg: float = 30.0,
        max_actions: int = 500, frame_every: int = 2, stop_radius: float = 0.3,
    ):  # fmt: skip
        self.camera = camera or CameraConfig()
        self.turn_deg, self.max_actions = turn_deg, max_actions
        self.frame_every, self.stop_radius = frame_every, stop_radius
        self.sim: Simulator | None = None
        self._sims: dict[tuple[str, float], Simulator] = {}
        self.episode: EpisodeSpec | None = None
        self._traj: Trajectory | None = None
        self._lut = None  # instance id -> category index of the current house

    # -- protocol ------------------------------------------------------------------------
    def reset(self, episode: EpisodeSpec) -> Observation:
        self.sim = self._simulator(episode)
        self._lut = self.sim.house.scene.category_lut()
        self.episode = episode
        self.sim.reset(episode.start_position, quat_to_yaw(episode.start_rotation))
        self._traj = Trajectory([self.sim.pose.position], [self.sim.floor], [], False)
        return self.observe()

    def observe(self) -> Observation:
        sim = self._live()
        return Observation(sim.pose, self._view(sim), len(self._traj.actions))

    def turn(self, degrees: float, observe: bool = True) -> Observation | None:
        n = round(abs(degrees) / self.turn_deg)
        action = Action.TURN_LEFT if degrees > 0 else Action.TURN_RIGHT
        for _ in range(n):
            if not self._act(action):
                break
        return self.observe() if observe else None

    def move_to(self, point, max_actions: int) -> MoveOutcome:
        sim = self._live()
        follower = ShortestPathFollower(sim, self.stop_radius)
        target = sim.reachable_target(point)
        path, frames, n = [], [], 0
        while n < max_actions and not self.done:
            a = follower.next_action(target)
            if a is None:
                break
            self._act(a)
            n += 1
            path.append(sim.pose)
            if n % self.frame_every == 0:
                frames.append(MoveFrame(self._render(sim, 0.0).rgb, sim.pose))
        reached = sim.geodesic_distance(sim.pose.position, target) < self.stop_radius
        return MoveOutcome(path, frames, n, reached, truncated=self._truncated)

    def stop(self) -> None:
        """End the episode. A STOP sent once the action budget is spent is recorded but
        does not count as stopping (success and SPL stay 0), as in habitat-lab, where
        the episode is already over and the STOP action never runs."""
        self._live()
        counted = not self._truncated
        self._traj.actions.append(int(Action.STOP))
        self._traj.stop_called = counted

    @property
    def trajectory(self) -> Trajectory:
        """Positions, floors and actions so far (evaluator and pictures only)."""
        return self._traj

    @property
    def actions_used(self) -> int:
        return len(self._traj.actions) if self._traj else 0

    @property
    def done(self) -> bool:
        return self._traj is not None and (self._traj.stop_called or self._truncated)

    def metrics(self) -> dict[str, float]:
        if self.sim is None or self.episode is None:
            raise EpisodeOver("metrics() needs an episode: call reset() first")
        return episode_metrics(self.sim, self.episode, self._traj)

    def close(self) -> None:
        for sim in self._sims.values():
            sim.close()
        self._sims.clear()

    # -- internals -------------------------------------------------------------------------
    @property
    def _truncated(self) -> bool:
        return self._traj is not None and len(self._traj.actions) >= self.max_actions

    def _live(self) -> Simulator:
        if self.sim is None or self._traj is None:
            raise EpisodeOver("no episode: call reset() first")
        return self.sim

    def _act(self, action: Action) -> bool:
        sim = self._live()
        if self._traj.stop_called:
            raise EpisodeOver("the episode has ended (STOP was called)")
        if self._truncated:
            return False
        sim.step(action)
        self._traj.actions.append(int(action))
        self._traj.positions.append(sim.pose.position)
        self._traj.floors.append(sim.floor)
        return True

    def _simulator(self, episode: EpisodeSpec) -> Simulator:
        radius = AGENT_RADIUS[episode.kind]
        key = (episode.scene_id, radius)
        if key not in self._sims:
            spec = HouseSpec.parse(episode.scene_id)
            house = generate_house(spec.seed, spec.floors)
            cfg = SimConfig(turn_deg=self.turn_deg, agent_radius=radius, camera=self.camera)
            self.close()
            self._sims[key] = Simulator(house, cfg)
        return self._sims[key]

    def _render(self, sim: Simulator, view_yaw: float):
        return sim.renderer().render(camera_to_world(sim.pose, self.camera, view_yaw))

    def _view(self, sim: Simulator) -> View:
        frame = self._render(sim, 0.0)
        ids = np.flatnonzero(np.bincount(frame.instance.ravel()))  # ids in view, fast
        names = {int(i): CATEGORIES[int(self._lut[i])] for i in ids if i}
        return View(
            rgb=frame.rgb, depth=frame.depth, intrinsics=self.camera.intrinsics,
            cam_to_world=camera_to_world(sim.pose, self.camera), heading=0.0,
            min_depth=self.camera.min_depth, max_depth=self.camera.max_depth,
            segmentation=frame.instance, segment_names=names,
        )  # fmt: skip

    def goal_distance(self) -> float:
        """Geodesic distance to the goal now (evaluator and tests only)."""
        sim = self._live()
        return goal_field(sim, self.episode).at(sim.pose.position)
