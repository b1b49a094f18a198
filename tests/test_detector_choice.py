"""Choosing the landmark detector for run and eval, and the run summary without an
evaluator (a robot's metrics carry no benchmark numbers)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from navprobe.cli import agent_run
from navprobe.perception.detector import SensorDetector
from navprobe.perception.factory import NO_SEGMENTATION, check_detector, detector_factory


def test_the_sensor_factory_makes_seeded_sensor_detectors():
    make = detector_factory("sensor", 0.7, seed=5)
    det = make(["bed", "sofa"])
    assert isinstance(det, SensorDetector)
    assert (det.threshold, det.seed, det.categories) == (0.7, 5, ("bed", "sofa"))


@pytest.mark.parametrize(
    "name, weights, message",
    [("owl", None, "--detector must be one of"), ("yolo-world", None, "needs --yolo-weights"),
     ("yolo-world", "nowhere.pt", "no such file")],
)  # fmt: skip
def test_bad_detector_choices_are_one_line(tmp_path, name, weights, message):
    with pytest.raises(ValueError, match=message) as e:
        check_detector(name, tmp_path / weights if weights else None)
    assert "\n" not in str(e.value)


def test_yolo_world_without_ultralytics_names_the_extra(tmp_path, monkeypatch):
    weights = tmp_path / "w.pt"
    weights.write_bytes(b"")
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(ValueError, match=r"pip install 'navprobe\[yolo\]'"):
        check_detector("yolo-world", weights)


def test_the_summary_of_a_world_without_an_evaluator_shows_dashes(tmp_path, capsys):
    metrics = {"ended_by": "stop", "decisions": 3, "actions": 40, "success": math.nan}
    agent_run._summary(metrics, "vln", tmp_path, None)
    out = capsys.readouterr().out
    assert "ended by stop after 3 decisions, 40 actions" in out
    assert "nan" not in out.lower() and out.count("-") >= 7


class _NoSegmentation:
    """The built-in world, but its views carry no segmentation (a robot, or Habitat on a
    scene without semantic annotations)."""

    def __init__(self):
        from navprobe.core.camera import CameraConfig
        from navprobe.envs.builtin import BuiltinEnv

        self.env = BuiltinEnv(camera=CameraConfig(width=160, height=90))

    def reset(self, episode):
        obs = self.env.reset(episode)
        view = dataclasses.replace(obs.view, segmentation=None, segment_names=None)
        return dataclasses.replace(obs, view=view)

    def __getattr__(self, name):
        return getattr(self.env, name)


class _CountingModel:
    """A reasoner that records every role it is asked to play and answers nothing."""

    name = "counting"

    def __init__(self):
        self.asked = []

    def __getattr__(self, name):
        if name.startswith("_") or name == "in_use":
            raise AttributeError(name)
        return lambda *args, **kwargs: self.asked.append(name)


def test_the_sensor_detector_is_refused_before_any_model_call_without_segmentation(tmp_path):
    from navprobe.agent.loop import NavProbeAgent
    from navprobe.agent.runner import UNSUPPORTED_WORLD, run_one
    from navprobe.sim.episodes import iter_episodes

    episode = next(iter_episodes("objectnav", 1, seed=3))
    model = _CountingModel()
    agent = NavProbeAgent(model, detector_factory=detector_factory("sensor", 0.6, seed=1))
    metrics = run_one(_NoSegmentation(), episode, agent, tmp_path, {})
    assert model.asked == []
    assert metrics["ended_by"] == "error" and metrics["error_kind"] == UNSUPPORTED_WORLD
    assert metrics["error"] == NO_SEGMENTATION and "\n" not in NO_SEGMENTATION
    assert "--detector yolo-world" in NO_SEGMENTATION
    assert not (tmp_path / "trace.jsonl").exists()  # no decision was taken


def test_only_a_view_without_segmentation_refuses_the_sensor_detector():
    view = dataclasses.replace(_view(), segmentation=None, segment_names=None)
    assert detector_factory("sensor", 0.6, seed=1).refusal(view) == NO_SEGMENTATION
    assert detector_factory("sensor", 0.6, seed=1).refusal(_view()) is None


def _view():
    from navprobe.core.camera import CameraConfig
    from navprobe.envs.builtin import BuiltinEnv
    from navprobe.sim.episodes import iter_episodes

    env = BuiltinEnv(camera=CameraConfig(width=160, height=90))
    return env.reset(next(iter_episodes("vln", 1, seed=3))).view
