"""Issue 23, points 2-4: an environment server that dies during `navprobe eval`, and
`report` on an evaluation that is incomplete or still running, through real processes.

A killed server stops the evaluation after `--max-connection-failures` episodes in a
row, with one line naming the server and how to resume; its rows are `world_connection`
errors that count the decisions the agent played; `--retry-errors` on a new server
finishes the evaluation. `report` says first which configuration has fewer rows than
planned, and that a running evaluation still holds the folder.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from env_servers import TOKEN, start_server

NAVPROBE = Path(sys.executable).with_name("navprobe")
SMALL = ["--runs", "1", "--resolution", "320x180"]


def _env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    return {**env, "NAVPROBE_ENV_TOKEN": TOKEN, "COLUMNS": "80"}


def _eval(out: Path, *args: str) -> list[str]:
    return [str(NAVPROBE), "eval", *SMALL, "--out", str(out), *args]


def _rows(out: Path) -> dict[str, dict]:
    """The last row per episode key."""
    lines = (out / "results.jsonl").read_text().splitlines()
    return {r["episode_key"]: r for r in map(json.loads, lines)}


def _wait_for(predicate, proc: subprocess.Popen, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert proc.poll() is None, "the evaluation ended first"
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.01)


def _trace_lines(out: Path, episode: str) -> int:
    traces = list(out.glob(f"episodes/*/*/run0/*__{episode}/trace.jsonl"))
    return len(traces[0].read_text().splitlines()) if traces else 0


def _last_line(stderr: str) -> str:
    return stderr.strip().splitlines()[-1]


@pytest.mark.slow  # real servers and evaluations
def test_a_server_killed_mid_evaluation_stops_it_and_retry_errors_finishes_it(tmp_path):
    out = tmp_path / "eval"
    server, address = start_server(tmp_path / "server.log")
    command = _eval(out, "--dataset", "builtin:vln:8", "--max-decisions", "6", "--env", address,
                    "--max-connection-failures", "2")  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())  # fmt: skip
    try:  # kill the server in episode 2, once its trace holds 2 decisions
        _wait_for(lambda: _trace_lines(out, "2") >= 3, proc)
    finally:
        server.kill()
        server.wait(10)
    _, stderr = proc.communicate(timeout=120)

    assert proc.returncode == 1, stderr
    line = _last_line(stderr)
    assert line.startswith(f"error: stopped: 2 episodes in a row could not reach the "
                           f"environment server {address} (last: ")  # fmt: skip
    assert "episodes ended by error: 2 of 8 (2 world_connection), 4 not run" in line
    assert line.endswith("when the server answers again, rerun the same command with "
                         "--retry-errors")  # fmt: skip
    rows = _rows(out)
    assert [rows[f"builtin/house_s10000_f1#{k}"]["status"] for k in range(4)] == \
        ["done", "done", "error", "error"] and len(rows) == 4  # fmt: skip
    lost = rows["builtin/house_s10000_f1#2"]
    assert lost["error_kind"] == "world_connection" and address in lost["error"]
    folder = out / lost["folder"]
    metrics = json.loads((folder / "metrics.json").read_text())
    played = [s for s in map(json.loads, (folder / "trace.jsonl").read_text().splitlines())
              if s["decision"] >= 0]  # fmt: skip
    assert metrics["decisions"] == lost["decisions"] == len(played) >= 2
    assert (metrics["ended_by"], metrics["error_kind"]) == ("error", "world_connection")
    assert rows["builtin/house_s10000_f1#3"]["error_kind"] == "world_connection"

    report = subprocess.run([str(NAVPROBE), "report", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=_env())  # fmt: skip
    assert report.returncode == 0, report.stdout
    first = report.stdout.splitlines()[0]
    assert first.startswith("warning: builtin-vln · full · ") and \
        "4 of the 8 planned episodes have a row" in first  # fmt: skip
    header = next(x for x in report.stdout.splitlines() if " SR " in x)
    assert "errors" in header  # beside SR, in the first part of the table at 80 columns

    server, address = start_server(tmp_path / "server2.log")  # back, on another port
    try:
        again = subprocess.run(_eval(out, "--dataset", "builtin:vln:8", "--max-decisions", "6",
                                     "--env", address, "--retry-errors"),
                               capture_output=True, text=True, env=_env(), timeout=300)  # fmt: skip
    finally:
        server.kill()
        server.wait(10)
    assert again.returncode == 0, again.stderr
    rows = _rows(out)
    assert len(rows) == 8 and {r["status"] for r in rows.values()} == {"done"}


@pytest.mark.slow  # real servers and evaluations
def test_eval_exits_1_when_any_episode_ended_by_error(tmp_path):
    out = tmp_path / "eval"
    server, address = start_server(tmp_path / "server.log")
    proc = subprocess.Popen(_eval(out, "--dataset", "builtin:vln:3", "--max-decisions", "2",
                                  "--env", address), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=_env())  # fmt: skip
    try:  # the server dies after the first episode: the other two cannot reach it
        _wait_for(lambda: (out / "results.jsonl").is_file() and
                  (out / "results.jsonl").read_text().count("\n") >= 1, proc)  # fmt: skip
    finally:
        server.kill()
        server.wait(10)
    _, stderr = proc.communicate(timeout=120)
    rows = _rows(out)
    errors = [r for r in rows.values() if r["status"] == "error"]
    assert proc.returncode == 1 and len(rows) == 3 and errors, stderr
    assert {r["error_kind"] for r in errors} == {"world_connection"}
    assert _last_line(stderr) == (f"error: episodes ended by error: {len(errors)} of 3 "
                                  f"({len(errors)} world_connection); fix that, then rerun the "
                                  "same command with --retry-errors")  # fmt: skip


@pytest.mark.slow  # real servers and evaluations
def test_report_on_a_running_evaluation_says_so_first(tmp_path):
    out = tmp_path / "eval"
    proc = subprocess.Popen(_eval(out, "--dataset", "builtin:vln:4", "--max-decisions", "20"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=_env())  # fmt: skip
    try:
        _wait_for(lambda: (out / "results.jsonl").is_file() and
                  (out / "results.jsonl").read_text().count("\n") >= 1, proc)  # fmt: skip
        report = subprocess.run([str(NAVPROBE), "report", str(out)], stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, env=_env(),
                                timeout=120)  # fmt: skip
        still_running = proc.poll() is None
    finally:
        proc.kill()
        proc.wait(10)
    assert still_running and report.returncode == 0, report.stdout
    first, second = report.stdout.splitlines()[:2]
    assert first == (f"warning: {out} is still being written (a navprobe command holds "
                     f"{out / '.navprobe.lock'}): these figures are partial; report again when "
                     "it ends")  # fmt: skip
    assert second.startswith("warning: builtin-vln · full · ")
    assert "of the 4 planned episodes have a row" in second
    assert "> warning: " in (out / "report" / "tables.md").read_text()


def test_eval_help_shows_every_option_name_whole_at_80_columns():
    import typer.main

    from navprobe.cli.main import app

    command = typer.main.get_command(app).commands["eval"]
    names = [o for p in command.params for o in (*p.opts, *p.secondary_opts) if o.startswith("--")]
    res = subprocess.run([str(NAVPROBE), "eval", "--help"], capture_output=True, text=True,
                         env=_env())  # fmt: skip
    assert res.returncode == 0, res.stderr
    shown = set(res.stdout.replace("│", " ").split())
    assert [n for n in names if n not in shown] == []
    assert max(len(x) for x in res.stdout.splitlines()) <= 80


def test_a_server_that_is_down_before_eval_starts_is_one_line_and_no_folder(tmp_path):
    out = tmp_path / "ev"
    res = subprocess.run(_eval(out, "--dataset", "builtin:vln:4", "--env", "remote://127.0.0.1:1"),
                         capture_output=True, text=True, env=_env(), timeout=120)  # fmt: skip
    assert res.returncode == 2
    line = " ".join(res.stderr.split())
    assert line == ("error: environment server remote://127.0.0.1:1: connect: cannot connect "
                    "([Errno 111] Connection refused)")  # fmt: skip
    assert not out.exists()  # checked before any folder or error row is made
