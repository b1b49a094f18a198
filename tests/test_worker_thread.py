"""A new panorama's map update and FSS search run on the episode's worker thread: the
map and the candidates are those computed in place, and the worker's errors surface."""

from __future__ import annotations

import numpy as np

from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one, task_of
from navprobe.agent.state import EpisodeMemory, StepRecord
from navprobe.core.camera import CameraConfig
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.fss import CandidateSearch
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)


def _agent() -> NavProbeAgent:
    return NavProbeAgent(make_reasoner(ReasonerOptions(name="scripted", seed=0)),
                         detector_factory=lambda cats: SensorDetector(cats))  # fmt: skip


def _memory(tmp_path, episode) -> EpisodeMemory:
    task = task_of(episode)
    mem = EpisodeMemory.create(task.goal, task.kind, tmp_path)
    mem.detector = SensorDetector(["chair", "stairs"])
    return mem


def test_the_worker_maps_and_searches_as_the_main_thread_would(tmp_path):
    episode = next(iter_episodes("vln", 1, seed=4))
    env = BuiltinEnv(camera=CAM)
    env.reset(episode)
    mem, plain = _memory(tmp_path, episode), OccupancyMap()
    try:
        places = []
        for k in range(3):  # three places along the way, each mapped on the worker
            step = StepRecord(k)
            place = _agent()._observe(env, mem, step)
            node = mem.graph.nodes[place.node_id]
            plain.integrate_views(place.views, node.pose)
            for a, b in zip(mem.occupancy.levels, plain.levels, strict=True):
                assert a.origin == b.origin
                assert np.array_equal(a.free, b.free) and np.array_equal(a.obstacle, b.obstacle)
            assert place.search is not None
            visited = {n: p.pose.position for n, p in mem.graph.nodes.items() if n != place.node_id}
            found = place.search.result().candidates(visited)
            fresh = CandidateSearch(plain, place.views, node.pose).candidates(visited)
            assert [(c.label, c.position, c.pixels) for c in found] == [
                (c.label, c.position, c.pixels) for c in fresh
            ]
            places.append(found)
            env.move_to(found[0].position, 40)
        assert all(places)
    finally:
        mem.close()
        env.close()


def test_an_error_of_the_map_update_ends_the_episode_as_a_crash(tmp_path, monkeypatch):
    def broken(self, views, pose):
        raise RuntimeError("map update failed on the worker")

    monkeypatch.setattr(OccupancyMap, "integrate_views", broken)
    episode = next(iter_episodes("objectnav", 1, seed=4))
    metrics = run_one(BuiltinEnv(camera=CAM), episode, _agent(), tmp_path, {})
    assert metrics["ended_by"] == "crash" and metrics["decisions"] == 0
    assert "map update failed on the worker" in (tmp_path / "error.txt").read_text()
