"""What an episode folder keeps of its records after the episode (issue 24 item 5):
compact copies by default, everything with `--keep-records all`, nothing during it."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.cli.main import app
from navprobe.cli.report import episode_page
from navprobe.core.geometry import Pose
from navprobe.core.observation import MoveFrame
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory import records_kept
from navprobe.memory.records import RecordStore
from navprobe.memory.records_kept import KEPT_FILE, keep_records, read_kept
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes

CALL_IMAGE = b"\xff\xd8 the exact bytes a model was sent \xff\xd9"


def _digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != KEPT_FILE}  # fmt: skip


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[Path, list, list]:
    """A record folder as an episode leaves it: one panorama (960x540), three move frames
    and a call log image; the views and frames as they were captured."""
    env = BuiltinEnv()
    env.reset(next(iter_episodes("vln", 1, 3)))
    views = list(capture_panorama(env).views)
    env.close()
    folder = tmp_path_factory.mktemp("episode") / "records"
    store = RecordStore(folder)
    for view in views:
        store.add_view(view)
    frames = [MoveFrame(views[k].rgb, Pose((float(k), 0.0, 0.0), 0.0)) for k in range(3)]
    for frame in frames:
        store.add_frame(frame)
    store.close()
    (folder / "calls").mkdir()
    (folder / "calls" / "0123456789abcdef.jpg").write_bytes(CALL_IMAGE)
    (folder / "calls.jsonl").write_text('{"id": 0}\n')
    return folder, views, frames


def _copy(src: Path, dst: Path) -> Path:
    for p in src.rglob("*"):
        if p.is_file():
            (dst / p.relative_to(src)).parent.mkdir(parents=True, exist_ok=True)
            (dst / p.relative_to(src)).write_bytes(p.read_bytes())
    return dst


def test_compact_keeps_every_record_smaller_and_the_call_log_exactly(written, tmp_path):
    source, views, frames = written
    folder = _copy(source, tmp_path / "records")
    summary = keep_records(folder)
    assert summary.mode == "compact" and summary.rewritten == 3 + 2 * len(views)
    assert summary.bytes_after < summary.bytes_before / 4
    assert read_kept(folder)["bytes_after"] == summary.bytes_after
    store = RecordStore.open(folder)
    for k, original in enumerate(views):
        small = store.rgb(f"o{k}")
        assert small.shape[1] == records_kept.VIEW_WIDTH
        back = store.view(f"o{k}")  # at the camera's size again, the camera unchanged
        assert back.rgb.shape == original.rgb.shape
        assert np.abs(back.rgb.astype(int) - original.rgb).mean() < 8
        stored = RecordStore.open(source).depth(f"o{k}")
        assert np.abs(store.depth(f"o{k}") - stored).max() <= 0.0051  # metres, rounded to cm
        np.testing.assert_array_equal(store.view_meta(f"o{k}").intrinsics, original.intrinsics)
    for k in range(len(frames)):
        assert store.rgb(f"f{k}").shape[1] == records_kept.FRAME_WIDTH
        assert store.frame_pose(f"f{k}") == frames[k].pose
    assert (folder / "calls" / "0123456789abcdef.jpg").read_bytes() == CALL_IMAGE
    assert (folder / "calls.jsonl").read_text() == '{"id": 0}\n'


def test_compacting_again_rewrites_nothing_and_an_interrupted_one_finishes(written, tmp_path):
    source, views, _ = written
    folder = _copy(source, tmp_path / "records")
    first = _copy(source, tmp_path / "first")
    keep_records(first)
    (folder / "o0.jpg").write_bytes((first / "o0.jpg").read_bytes())  # done before a kill
    summary = keep_records(folder)
    assert summary.rewritten == 3 + 2 * len(views) - 1
    assert _digests(folder) == _digests(first)
    assert keep_records(folder).rewritten == 0


def test_all_keeps_every_file_as_written(written, tmp_path):
    source, _, _ = written
    folder = _copy(source, tmp_path / "records")
    summary = keep_records(folder, "all")
    assert summary.rewritten == 0 and summary.bytes_after == summary.bytes_before
    assert _digests(folder) == _digests(source)
    assert read_kept(folder)["mode"] == "all"
    with pytest.raises(ValueError, match="not one of compact, all"):
        keep_records(folder, "half")


def _play(folder: Path, keep: str, monkeypatch) -> tuple[dict, list[int]]:
    """One short scripted episode through run_one; its metrics and the widths of its
    views when the records were kept (the agent's store closed by then)."""
    widths: list[int] = []
    original = records_kept.keep_records

    def spy(records: Path, mode: str = "compact", decisions: int | None = None):
        assert not (records.parent / "metrics.json").exists() and decisions == 2
        store = RecordStore.open(records)
        widths.extend(store.rgb(f"o{k}").shape[1] for k in range(4))
        return original(records, mode, decisions)

    monkeypatch.setattr("navprobe.agent.runner.keep_records", spy)
    episode = next(iter_episodes("vln", 1, 100))
    reasoner = make_reasoner(ReasonerOptions(name="scripted", seed=0))
    agent = NavProbeAgent(reasoner, AgentConfig(max_decisions=2), lambda c: SensorDetector(c))
    env = BuiltinEnv()
    try:
        return run_one(env, episode, agent, folder, {}, keep=keep), widths
    finally:
        env.close()


@pytest.mark.parametrize("keep", ["compact", "all"])
def test_an_episode_keeps_full_records_until_it_is_over(tmp_path, monkeypatch, keep):
    metrics, widths = _play(tmp_path / "ep", keep, monkeypatch)
    assert metrics["decisions"] == 2 and widths == [960] * 4  # everything, while it ran
    kept = read_kept(tmp_path / "ep" / "records")
    assert kept["mode"] == keep
    width = RecordStore.open(tmp_path / "ep" / "records").rgb("o0").shape[1]
    assert width == (records_kept.VIEW_WIDTH if keep == "compact" else 960)
    page = episode_page(tmp_path / "ep").read_text()  # drawn from what was kept
    assert ("compact copies kept after the episode" in page) == (keep == "compact")


def test_run_says_what_it_kept_and_refuses_an_unknown_choice(tmp_path):
    runner = CliRunner()
    demo = runner.invoke(app, ["sim", "episodes", "--kind", "vln", "--count", "1",
                               "--out", str(tmp_path / "eps")])  # fmt: skip
    assert demo.exit_code == 0, demo.output
    (episode,) = (p for p in (tmp_path / "eps").rglob("*.json.gz") if "_gt" not in p.name)
    args = ["run", "--episode", f"{episode}#0", "--max-decisions", "1", "--quiet"]
    bad = runner.invoke(app, [*args, "--keep-records", "half", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "--keep-records must be compact or all, got 'half'" in bad.output
    assert not (tmp_path / "x").exists()
    kept = runner.invoke(app, [*args, "--keep-records", "all", "--out", str(tmp_path / "a")])
    assert kept.exit_code == 0, kept.output
    assert "records  kept as written" in kept.output
    compact = runner.invoke(app, [*args, "--out", str(tmp_path / "c")])
    assert "records  compacted" in compact.output and "kB per decision" in compact.output
    assert json.loads((tmp_path / "c" / "records" / KEPT_FILE).read_text())["mode"] == "compact"


def test_eval_keeps_records_as_asked_under_the_same_configuration(tmp_path):
    runner, hashes = CliRunner(), {}
    for keep in ("compact", "all"):
        out = tmp_path / keep
        result = runner.invoke(app, ["eval", "--dataset", "builtin:vln:1", "--runs", "1",
                                     "--max-decisions", "1", "--keep-records", keep,
                                     "--out", str(out)])  # fmt: skip
        assert result.exit_code == 0, result.output
        (kept,) = out.glob(f"episodes/*/*/run0/*/records/{KEPT_FILE}")
        assert json.loads(kept.read_text())["mode"] == keep
        hashes[keep] = sorted(p.name for p in (out / "configs").iterdir())
    assert hashes["compact"] == hashes["all"]  # what is kept does not change results


def _records_bytes(folder: Path) -> int:
    """Bytes of the record folder's own files (the call log aside), as the budget counts."""
    own = [p for p in folder.iterdir() if p.is_file() and p.name != KEPT_FILE]
    return sum(p.stat().st_size for p in own if not p.name.startswith("calls"))


def _frame_widths(folder: Path) -> set[int]:
    store = RecordStore.open(folder)
    return {store.rgb(f"f{k}").shape[1] for k in range(len(store) - 4)}


def test_frames_keep_their_width_when_the_records_fit_the_budget(written, tmp_path):
    folder = _copy(written[0], tmp_path / "records")
    keep_records(folder, "compact", decisions=1)  # 4 views and 3 frames: well under 130 kB
    assert _records_bytes(folder) <= records_kept.RECORDS_KB_PER_DECISION * 1000
    assert _frame_widths(folder) == {records_kept.FRAME_WIDTH}
    assert read_kept(folder)["frame_width"] == records_kept.FRAME_WIDTH


def _long_walk(views: list, folder: Path) -> Path:
    """A record folder of one decision with 40 move frames (a long walk)."""
    store = RecordStore(folder)
    for view in views:
        store.add_view(view)
    for k in range(40):  # each frame a view's picture, every other one mirrored
        store.add_frame(MoveFrame(views[k % 4].rgb[:, ::-1].copy() if k % 2 else views[k % 4].rgb,
                                  Pose((0.1 * k, 0.0, 0.0), 0.0)))  # fmt: skip
    store.close()
    return folder


def _tight_budget(folder: Path, scratch: Path, monkeypatch) -> float:
    """A budget (kB per decision) 30 % under what plain compaction leaves of `folder`."""
    plain = _copy(folder, scratch)
    keep_records(plain, "compact")
    budget = _records_bytes(plain) * 0.7 / 1000
    monkeypatch.setattr(records_kept, "RECORDS_KB_PER_DECISION", budget)
    return budget


def test_a_long_walk_shrinks_its_frames_to_fit_the_budget(written, tmp_path, monkeypatch):
    """Many frames per decision (a long walk): the frames are scaled down together until
    the records fit the budget, and compacting again changes nothing."""
    folder = _long_walk(written[1], tmp_path / "records")
    budget = _tight_budget(folder, tmp_path / "plain", monkeypatch)
    keep_records(folder, "compact", decisions=1)
    widths = _frame_widths(folder)
    assert len(widths) == 1 and records_kept.MIN_FRAME_WIDTH <= widths.pop() < 320
    assert _records_bytes(folder) <= budget * 1000
    assert read_kept(folder)["frame_width"] < records_kept.FRAME_WIDTH
    before = _digests(folder)
    assert keep_records(folder, "compact", decisions=1).rewritten == 0
    assert _digests(folder) == before


def test_compaction_on_threads_writes_the_bytes_of_one_at_a_time(written, tmp_path, monkeypatch):
    source = _long_walk(written[1], tmp_path / "records")  # its frames are narrowed too
    _tight_budget(source, tmp_path / "plain", monkeypatch)
    threaded = _copy(source, tmp_path / "threaded")
    monkeypatch.setattr(records_kept, "COMPACT_THREADS", 4)
    assert keep_records(threaded, "compact", decisions=1).rewritten
    monkeypatch.setattr(records_kept, "COMPACT_THREADS", 1)
    single = _copy(source, tmp_path / "single")
    keep_records(single, "compact", decisions=1)
    assert _digests(threaded) == _digests(single)
    assert (threaded / KEPT_FILE).read_text() == (single / KEPT_FILE).read_text()
