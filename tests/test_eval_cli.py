"""`navprobe eval` as a user runs it: a real process, killed with SIGKILL and restarted."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from importlib.util import find_spec
from pathlib import Path

import pytest
from typer.testing import CliRunner

from navprobe.cli.main import app
from r2r_sample import SAMPLE_FILE

SMALL = ["--max-decisions", "3", "--resolution", "320x180"]


def _eval_command(out: Path, *extra: str) -> list[str]:
    exe = Path(sys.executable).with_name("navprobe")
    return [str(exe), "eval", "--dataset", "builtin:vln:6", "--runs", "1", "--workers", "2",
            *SMALL, "--out", str(out), *extra]  # fmt: skip


def _lines(out: Path) -> list[dict]:
    path = out / "results.jsonl"
    return [json.loads(x) for x in path.read_text().splitlines()] if path.exists() else []


@pytest.mark.slow
def test_sigkill_during_a_run_then_a_restart_runs_every_episode_exactly_once(tmp_path):
    proc = subprocess.Popen(_eval_command(tmp_path), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    deadline = time.monotonic() + 120
    while len(_lines(tmp_path)) < 2 and time.monotonic() < deadline:
        assert proc.poll() is None, "the evaluation ended before it could be killed"
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_with = len(_lines(tmp_path))
    assert 2 <= killed_with < 6
    done = subprocess.run(_eval_command(tmp_path), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"{killed_with} episodes already in" in done.stderr
    rows = _lines(tmp_path)
    assert sorted(r["episode_id"] for r in rows) == [str(i) for i in range(6)]
    assert all(r["status"] == "done" for r in rows)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--dataset", "builtin:car"], "builtin"),
        (["--dataset", "nowhere.json.gz"], "nowhere.json.gz"),
        (["--dataset", "builtin:vln:3", "--ablation", "fly"], "--ablation"),
        (["--dataset", "builtin:vln:3", "--runs", "0"], "--runs"),
        (["--dataset", "builtin:vln:3", "--workers", "0"], "--workers"),
        (["--dataset", "builtin:vln:3", "--executor", "slurm"], "--executor"),
        (["--dataset", "builtin:vln:3", "--reasoner", "oracle"], "--reasoner"),
        (["--dataset", "builtin:vln:3", "--resolution", "big"], "--resolution"),
        (["--dataset", "builtin:vln:3", "--cache", "replay"], "cache.sqlite"),
        (["--dataset", "builtin:vln:3", "--detector", "yolo-world"], "--yolo-weights"),
        (["--dataset", "builtin:vln:3", "--detector", "owl"], "--detector"),
        (["--dataset", "builtin:vln:3", "--env-timeout", "0"], "--env-timeout"),
        (["--dataset", "builtin:vln:3", "--executor", "ray", "--ray-address", "127.0.0.1:9"],
         # an unreachable address, or the missing extra where Ray is not installed
         "127.0.0.1:9" if find_spec("ray") else "pip install 'navprobe[ray]'"),
    ],
)  # fmt: skip
def test_bad_input_is_one_line_and_exit_code_2(tmp_path, args, message):
    result = CliRunner().invoke(app, ["eval", *args, "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    lines = [x for x in result.output.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0]
    assert not (tmp_path / "o" / "results.jsonl").exists()


def test_an_episode_list_with_unknown_ids_is_refused_and_results_are_untouched(tmp_path):
    out = tmp_path / "o"
    small = ["--runs", "1", "--max-decisions", "1", "--resolution", "320x180", "--out", str(out)]
    first = CliRunner().invoke(app, ["eval", "--dataset", "builtin:vln:1", *small])
    assert first.exit_code == 0, first.output
    kept = (out / "results.jsonl").read_bytes()  # an evaluation folder NavProbe wrote
    listing = tmp_path / "list.json"
    scene = "builtin/house_s10000_f1"  # builtin:vln:3 at the default seed
    listing.write_text(json.dumps([{"id": 0, "scene_id": scene}, {"id": 99, "scene_id": scene}]))
    result = CliRunner().invoke(app, ["eval", "--dataset", "builtin:vln:3", "--episodes",
                                      str(listing), *small])  # fmt: skip
    assert result.exit_code == 2
    assert "99" in result.output and "list.json" in result.output
    assert (out / "results.jsonl").read_bytes() == kept


def test_a_missing_scene_is_named_before_anything_runs(tmp_path):
    if not SAMPLE_FILE.is_file():
        pytest.skip(f"{SAMPLE_FILE} is not here")
    result = CliRunner().invoke(
        app, ["eval", "--dataset", str(SAMPLE_FILE), "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "is not a built-in house" in result.output and "mp3d/" in result.output
    assert not os.path.exists(tmp_path / "results.jsonl")
