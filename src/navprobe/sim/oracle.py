"""The oracle: the simulator's own shortest-path follower run on an episode.

It knows the goal (privileged), so it is an upper bound for agents, and the reference
that the demo and the benchmarks compare against.
"""

from __future__ import annotations

from dataclasses import dataclass

from navprobe.core.episode import EpisodeSpec
from navprobe.core.geometry import quat_to_yaw
from navprobe.metrics import objectnav_episode_metrics, vln_episode_metrics
from navprobe.sim.follower import ShortestPathFollower
from navprobe.sim.simulator import Action, Simulator


@dataclass
class Trajectory:
    """Agent positions after every action (start first), their floors and the actions."""

    positions: list[tuple[float, float, float]]
    floors: list[int]
    actions: list[int]
    stop_called: bool


def goal_field(sim: Simulator, episode: EpisodeSpec):
    """Distance field to the episode's goal (VLN) or to any goal view point (ObjectNav)."""
    if episode.kind == "vln":
        return sim.geodesics.field(episode.goal_position)
    return sim.geodesics.field_to_any([vp for g in episode.object_goals for vp in g.view_points])


def run_oracle(sim: Simulator, episode: EpisodeSpec, max_actions: int = 500) -> Trajectory:
    """Follow the geodesic to the goal (or the nearest view point) and call STOP."""
    sim.reset(episode.start_position, quat_to_yaw(episode.start_rotation))
    field = goal_field(sim, episode)
    follower = ShortestPathFollower(sim, goal_radius=0.25 if episode.kind == "vln" else 0.1)
    traj = Trajectory([sim.pose.position], [sim.floor], [], False)
    while len(traj.actions) < max_actions:
        a = follower.next_action_on(field)
        if a is None:
            traj.actions.append(int(Action.STOP))
            traj.stop_called = True
            break
        sim.step(a)
        traj.actions.append(int(a))
        traj.positions.append(sim.pose.position)
        traj.floors.append(sim.floor)
    return traj


SUCCESS_RADIUS = {"vln": 3.0, "objectnav": 1.0}  # m: to the goal, or to a goal view point


def episode_metrics(sim: Simulator, episode: EpisodeSpec, traj: Trajectory) -> dict[str, float]:
    """The benchmark's metrics of a trajectory (VLN-CE or ObjectNav definitions), with the
    success radius they used (`success_radius`, metres of geodesic distance)."""
    field = goal_field(sim, episode)
    dists = [field.at(p) for p in traj.positions]
    radius = SUCCESS_RADIUS[episode.kind]
    if episode.kind == "vln":
        ref = episode.gt_locations or (episode.start_position, episode.goal_position)
        found = vln_episode_metrics(traj.positions, ref, dists, traj.stop_called, radius)
    else:
        found = objectnav_episode_metrics(traj.positions, dists, traj.stop_called, radius)
    return {**found, "success_radius": radius}
