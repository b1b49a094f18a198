"""The record ids, paths, landmarks and goal the trace names resolve in the record store."""

from __future__ import annotations

import math

import numpy as np
import pytest

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one, task_of
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory.records import RecordStore
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes

pytestmark = pytest.mark.slow  # whole episodes at full resolution

TOLERANCE = 2e-3  # the trace rounds to mm and mrad


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """A scripted VLN episode with moves, a Backtrack and retrieval rounds (benchmark
    seed 100, episode 1); its spec, trace and record store."""
    folder = tmp_path_factory.mktemp("episode")
    episode = list(iter_episodes("vln", 2, 100))[1]
    agent = NavProbeAgent(make_reasoner(ReasonerOptions(name="scripted", seed=1)),
                          AgentConfig(), lambda cats: SensorDetector(cats, seed=1))  # fmt: skip
    env = BuiltinEnv()
    try:
        run_one(env, episode, agent, folder, {})
    finally:
        env.close()
    store = RecordStore.open(folder / "records")
    yield episode, read_trace(folder), store
    store.close()


def test_the_initial_step_names_the_task_goal(played):
    episode, steps, _ = played
    assert steps[0]["decision"] == -1 and steps[0]["goal"] == task_of(episode).goal


def test_each_decision_names_its_four_views_taken_at_its_pose(played):
    _, steps, store = played
    poses = {s["node"]: s["pose"] for s in steps if "pose" in s}
    decisions = [s for s in steps if s["decision"] >= 0]
    for s in decisions:
        assert len(s["obs_ids"]) == 4
        pose = poses[s["node"]]
        for k, obs in enumerate(s["obs_ids"]):
            meta = store.view_meta(obs)
            assert meta.heading == pytest.approx(k * math.pi / 2)
            assert meta.cam_to_world[[0, 2], 3] == pytest.approx(
                np.asarray(pose["position"])[[0, 2]], abs=TOLERANCE
            )


def test_each_move_names_its_stored_frames_and_its_path(played):
    _, steps, store = played
    moves = [s["action"]["outcome"] for s in steps if "path" in s["action"].get("outcome", {})]
    assert moves
    for outcome in moves:
        assert len(outcome["path"]) == outcome["actions"]
        assert all(len(row) == 4 for row in outcome["path"])
        for fid in outcome["frame_ids"]:
            pose = store.frame_pose(fid)
            assert any(np.allclose([*pose.position, pose.yaw], row, atol=TOLERANCE)
                       for row in outcome["path"])  # fmt: skip
    ids = [f for outcome in moves for f in outcome["frame_ids"]]
    assert ids == [f"f{i}" for i in range(len(ids))] and f"f{len(ids)}" not in store


def test_observed_places_name_their_detections_and_the_landmarks_they_update(played):
    _, steps, _ = played
    observed = [s for s in steps if "pose" in s]
    assert any(s["place_detections"] for s in observed)
    for s in observed:
        dets, landmarks = s["place_detections"], {lm["id"]: lm for lm in s["landmarks"]}
        assert [landmarks[d["landmark"]]["category"] for d in dets] == s["detections"]
        assert set(landmarks) == {d["landmark"] for d in dets}
        for d in dets:
            assert 0 <= d["view"] < 4 and len(d["box"]) == 4
        assert all(len(lm["position"]) == 3 for lm in landmarks.values())


def test_each_retrieval_round_names_the_records_of_its_images(played):
    _, steps, store = played
    rounds = [r for s in steps for r in s["retrieval_rounds"]]
    assert rounds
    for r in rounds:
        assert len(r["image_ids"]) == r["images"]
        assert all(rid in store for ids in r["image_ids"] for rid in ids)
