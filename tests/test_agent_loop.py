"""The decision cycle end to end on built-in episodes (offline reasoners)."""

from __future__ import annotations

import json

import pytest

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one, task_of
from navprobe.core.camera import CameraConfig
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.local import respond
from navprobe.reasoning.random_policy import RandomReasoner
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)
REQUIRED = ("decision", "retrieval_rounds", "ekm_ops", "model_calls", "action")


@pytest.fixture(scope="module")
def vln_episode():
    return next(iter_episodes("vln", 1, seed=4))


def _agent(reasoner, **cfg) -> NavProbeAgent:
    config = AgentConfig(**cfg)
    return NavProbeAgent(reasoner, config, lambda cats: SensorDetector(cats))


def test_random_baseline_runs_and_every_step_record_has_the_required_fields(tmp_path, vln_episode):
    env = BuiltinEnv(camera=CAM)
    metrics = run_one(env, vln_episode, _agent(RandomReasoner(3)), tmp_path, {"test": True})
    steps = read_trace(tmp_path)
    decisions = [s for s in steps if s["decision"] >= 0]
    assert len(decisions) == metrics["decisions"] >= 1
    for s in decisions:
        for key in REQUIRED:
            assert key in s
        assert s["action"]["type"] in ("GoToWaypoint", "Stop", "Backtrack", "VerticalMove", "STOP")
        roles = {c["role"] for c in s["model_calls"]}
        stopped = s["action"]["type"] == "STOP"  # a terminal check "done" ends the decision
        assert roles >= ({"executive"} if stopped else {"executive", "skill_policy"})
    assert [s["decision"] for s in decisions] == list(range(len(decisions)))
    assert metrics["actions"] == env.actions_used and metrics["ended_by"] in (
        "stop", "action budget", "decision budget")  # fmt: skip
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert set(saved) >= {"ne", "osr", "success", "spl", "ndtw", "sdtw", "path_length"}
    assert (tmp_path / "config.json").exists() and any((tmp_path / "records").iterdir())


def test_budgets_end_the_episode_without_stop(tmp_path, vln_episode):
    env = BuiltinEnv(camera=CAM)
    reasoner = RandomReasoner(0, stop_rate=0.0)
    metrics = run_one(env, vln_episode, _agent(reasoner, max_decisions=3), tmp_path, {})
    assert metrics["decisions"] == 3 and not metrics["stopped"] and metrics["success"] == 0.0
    env = BuiltinEnv(camera=CAM, max_actions=40)
    metrics = run_one(env, vln_episode, _agent(reasoner, max_actions=40), tmp_path / "b", {})
    assert metrics["ended_by"] == "action budget" and metrics["actions"] <= 40


class FailingExecutive(RandomReasoner):
    """A reasoner whose executive reply never passes validation."""

    def executive(self, ctx, check):
        return respond("executive", lambda: None, lambda _: "malformed reply", model="broken")


def test_a_failing_role_ends_the_episode_with_its_reason(tmp_path, vln_episode):
    env = BuiltinEnv(camera=CAM)
    metrics = run_one(env, vln_episode, _agent(FailingExecutive(0)), tmp_path, {})
    assert metrics["ended_by"] == "error" and "executive" in metrics["error"]
    assert not metrics["stopped"] and metrics["success"] == 0.0


class BrokenWorld(BuiltinEnv):
    """A world whose reset, or whose scoring, fails."""

    def __init__(self, fail_in: str):
        super().__init__(camera=CAM)
        self.fail_in = fail_in

    def reset(self, episode):
        if self.fail_in == "reset":
            raise ConnectionError("the scene did not load")
        return super().reset(episode)

    def metrics(self):
        if self.fail_in == "metrics":
            raise RuntimeError("no geodesic distance")
        return super().metrics()


@pytest.mark.parametrize("fail_in", ["reset", "metrics"])
def test_a_world_that_fails_is_a_recorded_crash_without_metrics(tmp_path, vln_episode, fail_in):
    metrics = run_one(BrokenWorld(fail_in), vln_episode, _agent(RandomReasoner(3), max_decisions=2),
                      tmp_path, {})  # fmt: skip
    assert metrics["ended_by"] == "crash" and metrics["error_kind"] == "crash"
    assert "success" not in metrics and (tmp_path / "error.txt").is_file()
    assert json.loads((tmp_path / "metrics.json").read_text())["ended_by"] == "crash"


def test_the_agent_is_told_only_the_task_goal(vln_episode):
    task = task_of(vln_episode)
    assert task.goal == vln_episode.instruction and task.kind == "vln"
    assert not hasattr(task, "goal_position")
