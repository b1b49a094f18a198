"""Ctrl-C and SIGTERM as a user sends them, to real `navprobe` processes: `run` stops
with one line saying what it kept, marks the episode interrupted (metrics.json, the
trace's closing line, the page) and exits 130; the same command replaces it;
`sim episodes` keeps the episodes it finished."""

from __future__ import annotations

import gzip
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from navprobe.core.trace_file import read_trace

NAVPROBE = Path(sys.executable).with_name("navprobe")
RUN = ["--max-decisions", "6", "--quiet"]


def _start(*args: str) -> subprocess.Popen:
    return subprocess.Popen([str(NAVPROBE), *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip


def _when(proc: subprocess.Popen, ready, timeout_s: float = 120) -> None:
    """Wait until `ready()` holds while `proc` still runs."""
    deadline = time.monotonic() + timeout_s
    while not ready():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the process never got there"
        time.sleep(0.05)


def _decisions(folder: Path) -> int:
    try:
        return sum(1 for line in (folder / "trace.jsonl").read_text().splitlines()
                   if '"decision": -1' not in line)  # fmt: skip
    except OSError:
        return 0


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp("eps")
    made = subprocess.run([str(NAVPROBE), "sim", "episodes", "--kind", "vln", "--count", "1",
                           "--seed", "4", "--out", str(out)],
                          capture_output=True, text=True)  # fmt: skip
    assert made.returncode == 0, made.stderr
    return str(out / "val" / "val.json.gz") + "#0"


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_is_marked_kept_and_replaced_by_the_same_command(tmp_path, episode,
                                                                           sig):  # fmt: skip
    out = tmp_path / "run"
    command = ["run", "--episode", episode, "--out", str(out), *RUN]
    proc = _start(*command)
    _when(proc, lambda: _decisions(out) >= 2)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    metrics = json.loads((out / "metrics.json").read_text())
    steps = read_trace(out)
    played = sum(s["decision"] >= 0 for s in steps)
    assert metrics["ended_by"] == "interrupted" and metrics["decisions"] == played >= 2
    assert steps[-1] == {**steps[-1], "decision": -2, "step": "interrupted",
                         "signal": sig.name, "decisions": played}  # fmt: skip
    line = f"interrupted by {sig.name} after {played} decisions; kept trace.jsonl"
    assert line in " ".join(err.split()) and len(err.strip().splitlines()) == 1, err
    page = subprocess.run([str(NAVPROBE), "report", str(out), "--html"], capture_output=True,
                          text=True)  # fmt: skip
    assert page.returncode == 0, page.stderr
    html = (out / "report" / "site" / "index.html").read_text()
    assert "interrupted" in html and "episode ?" not in html
    again = subprocess.run([str(NAVPROBE), *command], capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert f"replacing the interrupted run in {out} ({played} decisions)" in again.stdout
    assert json.loads((out / "metrics.json").read_text())["ended_by"] != "interrupted"
    assert not any(s["decision"] == -2 for s in read_trace(out))


@pytest.mark.slow
def test_an_interrupted_sim_episodes_keeps_the_episodes_it_finished(tmp_path):
    out = tmp_path / "eps"
    proc = _start("sim", "episodes", "--kind", "objectnav", "--count", "100000", "--out", str(out))
    time.sleep(8)  # a few houses' episodes
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    said = " ".join(err.split())
    finished = int(said.split("interrupted by SIGINT: ")[1].split(" of 100000")[0])
    assert finished > 0 and len(err.strip().splitlines()) == 1, err
    content = [_gz_json(p) for p in (out / "val" / "content").iterdir()]
    assert sum(len(c["episodes"]) for c in content) == finished
    assert "episodes" in _gz_json(out / "val" / "val.json.gz")


def _gz_json(path: Path) -> dict:
    with gzip.open(path) as f:
        return json.load(f)
