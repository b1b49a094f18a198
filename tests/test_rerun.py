"""Rerunning from a written configuration, as a user does: `run --config OUT/config.json`
and `eval --config DIR/configs/<hash>.json` give the same configuration hash; flags the
file sets are refused beside it; one default seed; `--log-level`."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from navprobe import DEFAULT_SEED
from navprobe.episodes import load_episodes

NAVPROBE = Path(sys.executable).with_name("navprobe")
SMALL = ["--max-decisions", "2", "--resolution", "160x90", "--runs", "1"]


def navprobe(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(NAVPROBE), *args], capture_output=True, text=True, timeout=600)


def one_line_error(res: subprocess.CompletedProcess, *words: str) -> None:
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert err.startswith("error:") and "\n" not in err, err
    assert all(w in err for w in words), err


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp("eps")
    res = navprobe("sim", "episodes", "--kind", "objectnav", "--count", "1", "--out", str(out))
    assert res.returncode == 0, res.stderr
    return f"{out / 'val' / 'val.json.gz'}#0"


@pytest.mark.slow
def test_run_config_reruns_with_the_same_configuration_hash(tmp_path, episode):
    first = navprobe("run", "--episode", episode, "--ablation", "no_ekm", "--seed", "5",
                     "--max-decisions", "3",
                     "--out", str(tmp_path / "first"), "--quiet")  # fmt: skip
    assert first.returncode == 0, first.stderr
    written = tmp_path / "first" / "config.json"
    again = navprobe("run", "--config", str(written), "--out", str(tmp_path / "again"), "--quiet")
    assert again.returncode == 0, again.stderr
    before = json.loads(written.read_text())
    after = json.loads((tmp_path / "again" / "config.json").read_text())
    assert after["config_hash"] == before["config_hash"]
    assert f"configuration {before['config_hash']}, as written in {written}" in again.stdout
    assert (after["agent"]["ablation"], after["reasoner"]["seed"]) == ("no_ekm", 5)
    elsewhere = navprobe("run", "--episode", episode, "--ablation", "no_ekm", "--seed", "5",
                         "--max-decisions", "3",
                         "--cache-path", str(tmp_path / "other.sqlite"), "--out",
                         str(tmp_path / "third"), "--quiet")  # fmt: skip
    assert elsewhere.returncode == 0, elsewhere.stderr
    third = json.loads((tmp_path / "third" / "config.json").read_text())
    assert third["reasoner"]["cache_path"] != before["reasoner"]["cache_path"]
    assert third["config_hash"] == before["config_hash"]  # the cache does not change results
    assert after["agent"]["max_decisions"] == 3
    for flag in (["--seed", "2"], ["--episode", episode], ["--ablation", "full"],
                 ["--max-decisions", "5"]):  # fmt: skip
        one_line_error(navprobe("run", "--config", str(written), *flag, "--out",
                                str(tmp_path / "refused")), flag[0], "--config")  # fmt: skip
    assert not (tmp_path / "refused").exists()


@pytest.mark.slow
def test_eval_config_reruns_with_the_same_configuration_hash(tmp_path):
    first = tmp_path / "first"
    res = navprobe("eval", "--dataset", "builtin:vln:1", *SMALL, "--ablation", "no_ekm",
                   "--seed", "3", "--out", str(first))  # fmt: skip
    assert res.returncode == 0, res.stderr
    (written,) = (first / "configs").iterdir()
    again = tmp_path / "again"
    res = navprobe("eval", "--dataset", "builtin:vln:1", "--runs", "1", "--config", str(written),
                   "--out", str(again))  # fmt: skip
    assert res.returncode == 0, res.stderr
    assert [p.name for p in (again / "configs").iterdir()] == [written.name]
    assert f"configuration {written.stem}, as written in {written}" in res.stderr
    rows = [json.loads(x) for x in (again / "results.jsonl").read_text().splitlines()]
    assert [r["config_hash"] for r in rows] == [written.stem]
    one_line_error(navprobe("eval", "--dataset", "builtin:vln:1", "--config", str(written),
                            "--resolution", "320x180", "--out", str(tmp_path / "refused")),
                   "--resolution", "--config")  # fmt: skip
    one_line_error(navprobe("eval", "--dataset", "builtin:vln:1", "--config", str(first / "nope"),
                            "--out", str(tmp_path / "refused")), "nope")  # fmt: skip


@pytest.mark.slow
def test_every_command_and_the_built_in_datasets_share_one_default_seed(tmp_path):
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "2", "--out", str(tmp_path))
    assert res.returncode == 0, res.stderr
    written = load_episodes(tmp_path / "val" / "val.json.gz")
    res = navprobe("dataset", "show", "builtin:vln:2")
    assert f"builtin:vln:2:{DEFAULT_SEED}" in res.stdout.replace("\n", "")
    from navprobe.eval.datasets import open_dataset

    assert [e.instruction for e in open_dataset("builtin:vln:2").episodes] == [
        e.instruction for e in written]  # fmt: skip
    for command in (["run"], ["eval"], ["demo"], ["sim", "episodes"], ["sim", "render"]):
        env = {**os.environ, "COLUMNS": "200"}
        shown = subprocess.run([str(NAVPROBE), *command, "--help"], capture_output=True,
                               text=True, env=env).stdout  # fmt: skip
        rows = shown.splitlines()
        at = next(i for i, x in enumerate(rows) if "--seed" in x)
        option = " ".join(rows[at : at + 2])  # its help, then its default on the next row
        assert f"[default: {DEFAULT_SEED}]" in option, (command, option)


def test_log_level_is_checked_and_applied(tmp_path):
    one_line_error(navprobe("--log-level", "loud", "sim", "render", "--out", str(tmp_path)),
                   "--log-level", "loud")  # fmt: skip
    env = {**os.environ, "NAVPROBE_ENV_TOKEN": "t0k3n"}
    quiet = subprocess.Popen([str(NAVPROBE), "--log-level", "error", "serve-env", "builtin",
                              "--resolution", "64x36"], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, env=env)  # fmt: skip
    address = quiet.stdout.readline().split()[-1]
    from navprobe.envs.remote import RemoteEnv

    with pytest.raises(ConnectionError, match="auth"):
        RemoteEnv(address, token="wrong", timeout_s=5)
    quiet.terminate()
    _, log = quiet.communicate(timeout=10)
    assert "refused a client" not in log  # a warning, below --log-level error
