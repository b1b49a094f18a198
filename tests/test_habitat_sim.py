"""The Habitat server played for real against habitat-sim 0.3.3 and habitat-lab 0.3.3 on
the CPU (`--gpu -1`), on built-in houses exported as a Habitat data root
(`navprobe sim export-habitat`); skipped, with the reason, where the habitat-sim wheel
is not. Not covered here: a GPU, Matterport3D/HM3D scenes, RxR's other languages."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from habitat_server import TOKEN, requires_habitat, run_module, start_server
from navprobe.core.camera import CameraConfig
from navprobe.envs.builtin import BuiltinEnv
from navprobe.envs.remote import RemoteEnv
from navprobe.episodes.formats import load_episodes
from navprobe.sim import habitat_export
from navprobe.sim.episodes import iter_episodes

# one worker plays this module, so that each Habitat server (half a minute to start) and
# the data root are made once per run, not once per worker
pytestmark = [*requires_habitat, pytest.mark.xdist_group("habitat_sim")]
VLN_DECISIONS = 3  # enough for the VLN episode's detections: it checks that it plays
NAVPROBE = Path(sys.executable).with_name("navprobe")
CROSS_FLOOR = 3  # index of the VLN episode from floor 1 down to floor 0 (seed 7)


@pytest.fixture(scope="module")
def data_root(tmp_path_factory):
    """Two-floor houses' VLN episodes and ObjectNav episodes in one Habitat data root."""
    root = tmp_path_factory.mktemp("habitat_root")
    vln = list(iter_episodes("vln", 5, seed=7, two_floor_share=1.0))
    habitat_export.export("vln", vln, root, "val")
    habitat_export.export("rxr", vln[:1], root, "val")
    habitat_export.export("objectnav", list(iter_episodes("objectnav", 3, seed=2)), root, "val")
    return root


def _episodes(root: Path, kind: str):
    folder = habitat_export.episode_folder(root, kind, "val")
    return load_episodes(folder / "val.json.gz")


@pytest.fixture(scope="module")
def r2r(data_root, tmp_path_factory):
    log = tmp_path_factory.mktemp("r2r_server") / "server.log"
    proc, address = start_server(log, "--config", "r2r", "--split", "val", "--data-root",
                                 str(data_root))  # fmt: skip
    yield address
    proc.terminate()
    proc.wait(30)


@pytest.fixture(scope="module")
def objectnav(data_root, tmp_path_factory):
    log = tmp_path_factory.mktemp("objectnav_server") / "server.log"
    proc, address = start_server(log, "--config", "objectnav", "--split", "val",
                                 "--data-root", str(data_root))  # fmt: skip
    yield address
    proc.terminate()
    proc.wait(30)


def test_rxr_serves_its_guide_episodes(data_root, tmp_path):
    episode = load_episodes(habitat_export.episode_file(data_root, "rxr", "val"))[0]
    assert episode.language == "en-US"
    proc, address = start_server(tmp_path / "server.log", "--config", "rxr", "--split", "val",
                                 "--data-root", str(data_root))  # fmt: skip
    try:
        with _remote(address) as env:
            env.reset(episode)
            env.move_to(episode.goal_position, 300)
            env.stop()
            metrics = env.metrics()
    finally:
        proc.terminate()
        proc.wait(30)
    assert metrics["success"] == 1.0 and metrics["ndtw"] > 0.5, metrics


def _remote(address: str, max_actions: int = 500) -> RemoteEnv:
    return RemoteEnv(address, token=TOKEN, timeout_s=120.0, max_actions=max_actions)


def test_check_install_passes_on_the_cpu(data_root):
    for config in ("r2r", "objectnav"):
        done = run_module("--config", config, "--split", "val", "--data-root", str(data_root),
                          "--gpu", "-1", "--check-install")  # fmt: skip
        assert done.returncode == 0, done.stdout + done.stderr
        assert "OK      EGL (CPU)" in done.stdout and done.stdout.splitlines()[-1] == "all present"


def test_observations_match_the_builtin_renderer(r2r, data_root):
    episode = _episodes(data_root, "vln")[0]
    with _remote(r2r) as env:
        got = env.reset(episode)
        turned = env.turn(30.0)
        assert env.turn(-30.0, observe=False) is None and env.actions_used == 2
        back = env.observe()
        steps = [_forward(env) for _ in range(12)]  # one heading after another, 30 deg apart
    assert back.pose.yaw == pytest.approx(got.pose.yaw, abs=1e-3)
    moved = [s for s in steps if s is not None]
    assert moved and all(s == pytest.approx(0.25, abs=0.01) for s in moved)
    want = BuiltinEnv(camera=CameraConfig()).reset(episode)
    assert got.view.rgb.shape == want.view.rgb.shape == (540, 960, 3)
    assert np.allclose(got.pose.xyz, want.pose.xyz, atol=0.01)
    assert turned.pose.yaw - got.pose.yaw == pytest.approx(np.radians(30.0), abs=1e-3)
    rgb_diff = np.abs(got.view.rgb.astype(float) - want.view.rgb.astype(float)).mean()
    assert rgb_diff < 8.0  # of 255: same colours and textures, no fog (measured 0.9-4.7)
    seen = (want.view.depth > 0.2) & (want.view.depth < 4.5)
    assert np.median(np.abs(got.view.depth[seen] - want.view.depth[seen])) < 0.02
    same_ids = (got.view.segmentation == want.view.segmentation).mean()
    assert same_ids > 0.97  # the semantic camera sees the built-in instance ids
    assert got.view.segment_names == want.view.segment_names


def _forward(env) -> float | None:
    """Turn 30 deg, then one action towards a point 1 m straight ahead (yaw 0 looks along
    -z, positive yaw turns left): the distance moved when that action is a forward step
    on the same heading, None when the way ahead is blocked (the follower turns)."""
    pose = env.turn(30.0).pose
    here = np.asarray(pose.xyz)
    ahead = here + np.array([-np.sin(pose.yaw), 0.0, -np.cos(pose.yaw)])
    step = env.move_to(tuple(ahead), 1)
    end = step.path[-1]
    if abs(end.yaw - pose.yaw) > 1e-3:
        return None
    return float(np.linalg.norm(np.asarray(end.xyz) - here))


def test_an_oracle_down_the_stairs_succeeds_with_a_high_ndtw(r2r, data_root):
    episode = _episodes(data_root, "vln")[CROSS_FLOOR]
    assert episode.start_position[1] == pytest.approx(3.0) and episode.goal_position[1] == 0.0
    with _remote(r2r) as env:
        env.reset(episode)
        for point in episode.reference_path[1:]:
            env.move_to(point, 200)
        end = env.observe().pose.xyz
        env.stop()
        metrics = env.metrics()
    assert end[1] == pytest.approx(0.0, abs=0.05)  # down on floor 0: the stairs connect
    assert metrics["success"] == 1.0 and metrics["ndtw"] > 0.8, metrics
    assert metrics["path_length"] == pytest.approx(episode.geodesic_distance, rel=0.35)


def test_a_stop_after_the_budget_is_not_a_stop(r2r, data_root):
    episode = _episodes(data_root, "vln")[CROSS_FLOOR]
    with _remote(r2r) as env:
        env.reset(episode)
        move = env.move_to(episode.goal_position, 400)
        needed = move.actions
    assert move.reached
    with _remote(r2r, max_actions=needed) as env:  # the budget ends on arrival
        env.reset(episode)
        env.move_to(episode.goal_position, 400)
        assert env.done
        env.stop()
        spent = env.metrics()
    assert spent["success"] == 0.0 and spent["spl"] == 0.0 and spent["ne"] < 3.0


def test_a_goal_above_a_blocked_spot_is_walked_to_on_the_agents_floor(r2r, data_root):
    # Found on this house: the nearest navmesh point to this goal is on floor 1.
    episode = _episodes(data_root, "vln")[1]
    assert episode.start_position[1] == 0.0
    with _remote(r2r) as env:
        env.reset(episode)
        move = env.move_to((3.036, 1.8, 0.356), 200)
    assert move.path and all(abs(p.xyz[1]) < 0.3 for p in move.path)


def _run(address: str, episode_ref: str, out: Path, *flags: str) -> dict:
    cmd = [str(NAVPROBE), "run", "--env", address, "--episode", episode_ref, "--out", str(out),
           *flags]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                          env={"NAVPROBE_ENV_TOKEN": TOKEN, "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    return json.loads((out / "metrics.json").read_text())


def _detections(out: Path) -> int:
    lines = [json.loads(line) for line in (out / "trace.jsonl").read_text().splitlines()]
    return sum(len(line.get("detections") or []) for line in lines)


def test_scripted_agent_plays_a_vln_episode_on_habitat(r2r, data_root, tmp_path):
    folder = habitat_export.episode_folder(data_root, "vln", "val")
    got = _run(r2r, f"{folder / 'val.json.gz'}#0", tmp_path / "vln", "--max-decisions",
               str(VLN_DECISIONS))  # fmt: skip
    assert got["error"] is None and {"success", "spl", "ndtw", "path_length"} <= set(got)
    assert _detections(tmp_path / "vln") > 0  # the sensor detector saw Habitat's segmentation


def test_scripted_agent_plays_an_objectnav_episode_on_habitat(objectnav, data_root, tmp_path):
    folder = habitat_export.episode_folder(data_root, "objectnav", "val")
    got = _run(objectnav, f"{folder / 'val.json.gz'}#0", tmp_path / "objectnav")
    assert got["error"] is None and {"success", "spl", "dtg"} <= set(got)
    assert _detections(tmp_path / "objectnav") > 0


@pytest.fixture(scope="module")
def r2r_without_semantics(data_root, tmp_path_factory):
    log = tmp_path_factory.mktemp("plain_server") / "server.log"
    proc, address = start_server(log, "--config", "r2r", "--split", "val", "--data-root",
                                 str(data_root), "--no-semantic")  # fmt: skip
    yield address
    proc.terminate()
    proc.wait(30)


def test_the_sensor_detector_is_refused_where_habitat_sends_no_segmentation(
    r2r_without_semantics, data_root, tmp_path
):
    episodes = habitat_export.episode_folder(data_root, "vln", "val") / "val.json.gz"
    out = tmp_path / "eval"
    cmd = [str(NAVPROBE), "eval", "--dataset", str(episodes), "--env", r2r_without_semantics,
           "--out", str(out)]  # fmt: skip
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600,
                          env={"NAVPROBE_ENV_TOKEN": TOKEN, "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert done.returncode == 1
    assert "stopped: the world sends no segmentation" in done.stderr.replace("\n", " ")
    rows = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(rows) == 1 and rows[0]["error_kind"] == "unsupported_world"  # then it stopped
    assert rows[0].get("costs", {}).get("calls", 0) == 0
