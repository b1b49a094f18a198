"""Output folders as a user meets them: a second evaluation on a folder is refused while the
first finishes, a non-empty folder is refused without --force, and --force replaces only
what NavProbe wrote (real `navprobe` processes, real folders)."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest

from cli_checks import NAVPROBE, navprobe, one_line_error, written_episodes

SMALL_EVAL = ["--dataset", "builtin:vln:4", "--runs", "1", "--max-decisions", "3",
              "--resolution", "320x180"]  # fmt: skip
SHORT = [
    "--max-decisions",
    "3",
]  # what these tests check needs a few decisions, not a whole episode


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> str:
    return written_episodes(tmp_path_factory.mktemp("eps"), "objectnav", 4)


def _lock_held(folder: Path) -> bool:
    try:
        return bool(json.loads((folder / ".navprobe.lock").read_text() or "null"))
    except (OSError, ValueError):
        return False


@pytest.mark.slow
def test_a_second_eval_on_one_folder_is_refused_while_the_first_runs_every_episode_once(
    tmp_path,
):
    out = tmp_path / "eval"
    first = subprocess.Popen([str(NAVPROBE), "eval", *SMALL_EVAL, "--workers", "2",
                              "--out", str(out)], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while not _lock_held(out) and time.monotonic() < deadline:
        assert first.poll() is None, first.stderr.read()
        time.sleep(0.05)
    second = navprobe("eval", *SMALL_EVAL, "--out", str(out))
    still_running = first.poll() is None
    _, first_err = first.communicate(timeout=300)
    assert first.returncode == 0, first_err
    assert still_running, "the first evaluation ended before the second was refused"
    one_line_error(second, 2, str(out), "in use by navprobe eval", f"pid {first.pid}")
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert sorted(r["episode_id"] for r in rows) == ["0", "1", "2", "3"]
    again = navprobe("eval", *SMALL_EVAL, "--out", str(out))  # the lock went with the process
    assert again.returncode == 0 and "0 episodes run, 4 already done" in again.stderr


@pytest.mark.slow
def test_run_refuses_a_used_folder_and_force_replaces_only_what_navprobe_wrote(tmp_path, episode):
    out = tmp_path / "run"
    assert navprobe("run", "--episode", episode, "--out", str(out), "--quiet", *SHORT,
                    "--report").returncode == 0  # fmt: skip
    (out / "notes.txt").write_text("mine")
    stale = out / "records" / "stale-from-the-first-run.bin"
    stale.write_bytes(b"old")
    trace = (out / "trace.jsonl").read_bytes()
    refused = navprobe("run", "--episode", episode, "--out", str(out), "--quiet")
    one_line_error(refused, 2, str(out), "not empty", "--force")
    assert (out / "trace.jsonl").read_bytes() == trace and stale.exists()
    forced = navprobe("run", "--episode", episode, "--out", str(out), "--quiet", *SHORT,
                      "--force")  # fmt: skip
    assert forced.returncode == 0, forced.stderr
    assert (out / "notes.txt").read_text() == "mine"
    assert not stale.exists() and not (out / "report").exists()  # no old page, no old image
    assert (out / "trace.jsonl").is_file() and (out / "metrics.json").is_file()


def test_force_never_deletes_a_file_navprobe_did_not_write(tmp_path, episode):
    out = tmp_path / "run"
    out.mkdir()
    (out / "trace.jsonl").write_text("the user's own file\n")
    res = navprobe("run", "--episode", episode, "--out", str(out), "--quiet", "--force")
    one_line_error(res, 2, str(out / "trace.jsonl"), "not written by navprobe")
    assert (out / "trace.jsonl").read_text() == "the user's own file\n"
    assert sorted(p.name for p in out.iterdir()) == ["trace.jsonl"]


@pytest.mark.slow
def test_sim_commands_refuse_a_used_folder_and_keep_other_splits(tmp_path, episode):
    render = ["sim", "render", "--seed", "2", "--width", "160", "--height", "90",
              "--out", str(tmp_path / "render")]  # fmt: skip
    assert navprobe(*render).returncode == 0
    one_line_error(navprobe(*render), 2, "not empty")
    assert navprobe(*render, "--force").returncode == 0
    oracle = ["sim", "oracle", "--episode", episode, "--out", str(tmp_path / "oracle")]
    assert navprobe(*oracle).returncode == 0
    one_line_error(navprobe(*oracle), 2, "not empty")
    data = ["sim", "episodes", "--kind", "vln", "--count", "1", "--out", str(tmp_path / "data")]
    assert navprobe(*data).returncode == 0
    one_line_error(navprobe(*data), 2, str(tmp_path / "data" / "val"), "not empty")
    assert navprobe(*data, "--split", "train").returncode == 0  # another split: its own folder
    assert (tmp_path / "data" / "val" / "val.json.gz").is_file()


@pytest.mark.slow
def test_eval_resumes_its_own_folder_but_refuses_another_commands(tmp_path, episode):
    run_out = tmp_path / "run"
    assert navprobe("run", "--episode", episode, "--out", str(run_out), "--quiet",
                    *SHORT).returncode == 0  # fmt: skip
    one_line_error(navprobe("eval", *SMALL_EVAL, "--out", str(run_out)), 2, "no eval to resume")
    assert not (run_out / "results.jsonl").exists()


@pytest.mark.parametrize(
    "args",
    [
        ["sim", "oracle", "--episode", "missing.json.gz"],
        ["run", "--episode", "missing.json.gz"],
        ["sim", "episodes", "--kind", "vln", "--count", "0"],
        ["sim", "render", "--width", "0"],
        ["eval", "--dataset", "builtin:vln:2", "--runs", "0"],
        ["demo", "--reasoner", "openai"],
    ],
)
def test_bad_input_creates_no_folder(tmp_path, args):
    out = tmp_path / "never"
    one_line_error(navprobe(*args, "--out", str(out)), 2)
    assert not out.exists()


def test_an_output_path_that_is_a_file_is_called_a_file(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    one_line_error(navprobe("sim", "render", "--out", str(blocker)), 2, f"{blocker} is a file")
    one_line_error(navprobe("report", str(blocker)), 2, f"{blocker} is a file")
    assert blocker.read_text() == "not a folder" and os.listdir(tmp_path) == ["file"]


def test_a_report_replaces_its_own_earlier_report_without_force(tmp_path):
    from navprobe.cli.outputs import REPORT, claimed

    folder = tmp_path / "report"
    with claimed(folder, REPORT, force=False):
        (folder / "tables.md").write_text("old")
        (folder / "ablation_x.csv").write_text("old")  # a table the next report no longer has
    with claimed(folder, REPORT, force=False):  # its own report: replaced
        (folder / "tables.md").write_text("new")
    assert (folder / "tables.md").read_text() == "new" and not (folder / "ablation_x.csv").exists()


def test_a_report_never_replaces_files_it_did_not_write(tmp_path):
    from navprobe.cli.outputs import REPORT, RUN, claimed

    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "tables.md").write_text("the user's")
    with pytest.raises(ValueError, match="was not written"), claimed(mine, REPORT, force=False):
        pass
    other = tmp_path / "run"
    with claimed(other, RUN, force=False):
        (other / "metrics.json").write_text("{}")
    with pytest.raises(ValueError, match="not empty"), claimed(other, REPORT, force=False):
        pass
    assert (mine / "tables.md").read_text() == "the user's"
    assert (other / "metrics.json").exists()
