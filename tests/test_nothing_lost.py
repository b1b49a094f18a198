"""Issue 23, "nothing lost, nothing mislabelled", as a user meets it through real `navprobe`
processes: a file NavProbe did not write is never claimed, read or deleted (with or
without --force); a corrupt line of results.jsonl names its file and line, and
`eval --skip-corrupt` sets it aside and runs its episode again; no lock file stays
after a command ends, and a lock left by a killed command is taken over with a note."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from cli_checks import NAVPROBE, navprobe, one_line_error, written_episodes
from navprobe import DEFAULT_SEED
from navprobe.eval.jobs import set_aside
from navprobe.sim.episodes import iter_episodes
from navprobe.sim.habitat_export import scene_folders

TINY = [
    "--runs",
    "1",
    "--workers",
    "1",
    "--max-decisions",
    "1",
    "--resolution",
    "320x180",
    "--allow-code-change",
]  # a resume here is not about the code: let the tree change
LOCK = ".navprobe.lock"


def tiny_eval(out: Path, *args: str, count: int = 1) -> subprocess.CompletedProcess:
    return navprobe("eval", "--dataset", f"builtin:vln:{count}", *TINY, "--out", str(out), *args)


def files(folder: Path) -> dict[str, bytes]:
    """Every file under `folder` (relative path -> bytes)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> str:
    return written_episodes(tmp_path_factory.mktemp("eps"), "objectnav", 4)


@pytest.mark.parametrize("mine", ["mine\n", '{"a": 1}\n'], ids=["text", "json-not-a-row"])
def test_eval_never_claims_reads_or_deletes_a_results_file_it_did_not_write(tmp_path, mine):
    folder = tmp_path / "d"
    folder.mkdir()
    (folder / "results.jsonl").write_text(mine)
    for force in ([], ["--force"]):
        res = tiny_eval(folder, *force)
        one_line_error(res, 2, f"{folder / 'results.jsonl'} was not written by navprobe",
                       "move it away or choose another --out")  # fmt: skip
        assert files(folder) == {"results.jsonl": mine.encode()}  # no manifest, no lock


# Every command that writes an output folder, with a user's file where it would write.
HABITAT_VLN = "data/datasets/R2R_VLNCE_v1-3_preprocessed/val/val.json.gz"
COMMANDS = {
    "run": (["run", "--episode", "{episode}", "--quiet"], "trace.jsonl"),
    "demo": (["demo"], "vln"),
    "sim episodes": (["sim", "episodes", "--kind", "vln", "--count", "1"], "val/val.json.gz"),
    "sim export-habitat": (["sim", "export-habitat", "--kind", "vln", "--count", "1"], HABITAT_VLN),
    "sim scenarios": (["sim", "scenarios"], "vln/scenarios/scenarios.json.gz"),
    "sim render": (["sim", "render"], "plan.png"),
    "sim oracle": (["sim", "oracle", "--episode", "{episode}"], "route.png"),
    "report": (["report", "--out", "{out}/report", "{out}"], "report/tables.md"),
}


@pytest.mark.parametrize("command", list(COMMANDS))
def test_no_command_claims_or_deletes_a_file_it_did_not_write(tmp_path, episode, command):
    args, name = COMMANDS[command]
    out = tmp_path / "out"
    mine = out / name
    mine.parent.mkdir(parents=True)
    mine.write_bytes(b"the user's own file\n")
    argv = [a.format(episode=episode, out=out) for a in args]
    argv += [] if command == "report" else ["--out", str(out)]
    for force in ([], ["--force"]):
        one_line_error(navprobe(*argv, *force), 2, f"{mine} was not written by navprobe",
                       "move it away")  # fmt: skip
        assert files(out) == {name: b"the user's own file\n"}


def _corrupt_folder(folder: Path) -> tuple[list[str], str]:
    """An evaluation of two episodes whose first line is cut (a disk fault) and followed
    by a JSON line that is no result row; (the rows as written, the cut line)."""
    assert tiny_eval(folder, count=2).returncode == 0
    rows = (folder / "results.jsonl").read_text().splitlines()
    cut = rows[0][:146]
    (folder / "results.jsonl").write_text("\n".join([cut, '{"note": "an edit"}', rows[1]]) + "\n")
    return rows, cut


def test_a_corrupt_line_names_file_and_line_and_skip_corrupt_sets_it_aside(tmp_path):
    folder = tmp_path / "eval"
    rows, cut = _corrupt_folder(folder)
    before = (folder / "results.jsonl").read_bytes()
    refused = tiny_eval(folder, count=2)
    one_line_error(refused, 2, f"{folder / 'results.jsonl'}:1: not valid JSON",
                   "and 1 more corrupt lines", "--skip-corrupt")  # fmt: skip
    assert (folder / "results.jsonl").read_bytes() == before
    assert not (folder / LOCK).exists()  # an error exit releases the lock too
    traces = {p.parent: p.read_bytes() for p in folder.glob("episodes/**/trace.jsonl")}
    resumed = tiny_eval(folder, "--skip-corrupt", count=2)
    assert resumed.returncode == 0, resumed.stderr
    warnings = [x for x in resumed.stderr.splitlines() if x.startswith("warning:")]
    assert len(warnings) == 2 and "results.jsonl:1: not valid JSON" in warnings[0]
    assert "results.jsonl:2: field 'config_hash'" in warnings[1] and "runs again" in warnings[1]
    assert "1 episodes run, 1 already done" in resumed.stderr
    aside = [json.loads(x) for x in (folder / "results.corrupt.jsonl").read_text().splitlines()]
    assert aside == [{"line": 1, "text": cut}, {"line": 2, "text": '{"note": "an edit"}'}]
    now = [json.loads(x) for x in (folder / "results.jsonl").read_text().splitlines()]
    assert now[0] == json.loads(rows[1]) and [r["episode_id"] for r in now] == ["1", "0"]
    rerun = folder / now[1]["folder"]  # the episode run again; its first folder kept aside
    aside = rerun.with_name(rerun.name + ".superseded-1")
    assert (aside / "trace.jsonl").read_bytes() == traces[rerun] and (aside / "records").is_dir()
    assert (rerun / "trace.jsonl").is_file() and (rerun / "metrics.json").is_file()
    assert navprobe("report", str(folder)).returncode == 0


def test_a_torn_last_line_is_still_set_aside_without_the_option(tmp_path):
    folder = tmp_path / "eval"
    assert tiny_eval(folder).returncode == 0
    with (folder / "results.jsonl").open("a") as f:
        f.write('{"config_hash": "ab')  # a crash mid-write
    res = tiny_eval(folder)
    assert res.returncode == 0 and "0 episodes run, 1 already done" in res.stderr, res.stderr
    assert (folder / "results.jsonl.torn").read_text() == '{"config_hash": "ab\n'
    warnings = [x for x in res.stderr.splitlines() if x.startswith("warning:")]
    assert warnings == [f"warning: {folder / 'results.jsonl'}: a torn last line (19 bytes, an "
                        f"interrupted write) moved to {folder / 'results.jsonl.torn'}"]  # fmt: skip


def test_no_lock_file_stays_after_a_command_ends(tmp_path):
    data = tmp_path / "data"
    assert navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--out",
                    str(data)).returncode == 0  # fmt: skip
    assert not (data / "val" / LOCK).exists()
    manifest = json.loads((data / "val" / ".navprobe.json").read_text())
    assert manifest["written"] == ["val.json.gz", "val_gt.json.gz"]  # names, not patterns
    out = tmp_path / "eval"
    assert tiny_eval(out).returncode == 0 and not (out / LOCK).exists()
    assert navprobe("report", str(out)).returncode == 0 and not (out / "report" / LOCK).exists()


def _eval_holding_its_lock(out: Path) -> subprocess.Popen:
    """A long evaluation, once it holds its folder's lock and wrote its first row."""
    proc = subprocess.Popen([str(NAVPROBE), "eval", "--dataset", "builtin:vln:20", *TINY,
                             "--out", str(out)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        if (out / LOCK).is_file() and (out / "results.jsonl").is_file() and \
                (out / "results.jsonl").read_text().endswith("\n"):  # fmt: skip
            return proc
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the evaluation did not start")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_an_interrupted_eval_removes_its_lock(tmp_path, sig):
    out = tmp_path / "eval"
    proc = _eval_holding_its_lock(out)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    errors = [x for x in err.splitlines() if x.startswith("error:")]
    assert errors == ["error: interrupted; finished episodes are saved, rerun the command to "
                      "resume"]  # fmt: skip
    assert not (out / LOCK).exists() and (out / "results.jsonl").read_text().strip()


def test_a_lock_left_by_a_killed_eval_is_taken_over_with_a_note(tmp_path):
    out = tmp_path / "eval"
    proc = _eval_holding_its_lock(out)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=60)
    left = json.loads((out / LOCK).read_text())
    assert left["pid"] == proc.pid
    with pytest.raises(ProcessLookupError):
        os.kill(proc.pid, 0)
    done = len((out / "results.jsonl").read_text().splitlines())
    res = navprobe("eval", "--dataset", "builtin:vln:20", *TINY, "--limit", str(done),
                   "--out", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    notes = [x for x in res.stderr.splitlines() if x.startswith("note:")]
    assert notes == [f"note: took over the lock on {out} left by navprobe eval (pid {proc.pid} "
                     f"on {left['host']}, started {left['started']}), which ended without "
                     "releasing it"]  # fmt: skip
    assert f"0 episodes run, {done} already done" in res.stderr
    assert not (out / LOCK).exists()


def test_a_replaced_episode_folder_is_set_aside_under_the_first_free_name(tmp_path):
    folder = tmp_path / "run0" / "house_s1__0"
    for k in (1, 2):
        folder.mkdir(parents=True)
        (folder / "trace.jsonl").write_text(f"run {k}\n")
        assert set_aside(folder) == folder.with_name(f"house_s1__0.superseded-{k}")
    assert not folder.exists()
    kept = sorted(p.name for p in folder.parent.iterdir())
    assert kept == ["house_s1__0.superseded-1", "house_s1__0.superseded-2"]
    assert (folder.parent / kept[1] / "trace.jsonl").read_text() == "run 2\n"


def test_export_habitat_never_claims_a_users_file_in_a_house_scene_folder(tmp_path):
    root = tmp_path / "root"
    house = scene_folders(list(iter_episodes("vln", 1, DEFAULT_SEED, 0.3)), root)[0]
    mine, notes = house / f"{house.name}.glb", house / "notes.txt"
    house.mkdir(parents=True)
    mine.write_bytes(b"the user's own scene\n")
    notes.write_text("the user's notes\n")
    export = ["sim", "export-habitat", "--kind", "vln", "--count", "1", "--out", str(root)]
    for force in ([], ["--force"]):
        one_line_error(navprobe(*export, *force), 2, f"{mine} was not written by navprobe",
                       "move it away")  # fmt: skip
        assert mine.read_bytes() == b"the user's own scene\n"
    mine.unlink()  # a name the export does not write: the folder is not empty, and with
    # --force that file stays
    one_line_error(navprobe(*export), 2, f"{house} is not empty (notes.txt)", "--force")
    assert navprobe(*export, "--force").returncode == 0
    assert notes.read_text() == "the user's notes\n" and mine.stat().st_size > 1000
    notes.unlink()
    (house / ".navprobe.json").unlink()  # as an export from before manifests left it
    assert navprobe(*export, "--force").returncode == 0  # recognised as navprobe's files
    again = navprobe("sim", "export-habitat", "--kind", "objectnav", "--count", "1",
                     "--out", str(root))  # another kind shares the root's houses  # fmt: skip
    assert again.returncode == 0, again.stderr
