"""The `navprobe` command: good runs write what they say; bad input fails in one line."""

from __future__ import annotations

import gzip
import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest


def navprobe(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "navprobe.cli.main", *args],
        capture_output=True, text=True, cwd=cwd, timeout=300,
    )  # fmt: skip


def _one_line_error(res: subprocess.CompletedProcess, *words: str) -> None:
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip()
    assert err.startswith("error:") and "\n" not in err, err
    for w in words:
        assert w in err, err
    assert "Traceback" not in res.stderr


def test_episodes_then_oracle(tmp_path):
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "2", "--seed", "3",
                   "--out", str(tmp_path))  # fmt: skip
    assert res.returncode == 0, res.stderr
    data = tmp_path / "val" / "val.json.gz"
    assert data.exists() and (tmp_path / "val" / "val_gt.json.gz").exists()
    res = navprobe("sim", "oracle", "--episode", f"{data}#1", "--out", str(tmp_path / "o"))
    assert res.returncode == 0, res.stderr
    assert "SUCCESS" in res.stdout and (tmp_path / "o" / "route.png").exists()
    assert "success within 3 m" in res.stdout  # the radius the metrics used


def test_render_writes_panorama_and_plan(tmp_path):
    res = navprobe("sim", "render", "--seed", "2", "--out", str(tmp_path),
                   "--width", "320", "--height", "180")  # fmt: skip
    assert res.returncode == 0, res.stderr
    names = {p.name for p in tmp_path.iterdir()}
    assert {"panorama_rgb.png", "panorama_depth.png", "panorama_ids.png", "plan.png"} <= names


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--kind", "vln", "--count", "-1"], ["--count"]),
        (["--kind", "maze", "--count", "1"], ["--kind", "maze"]),
        (["--kind", "vln", "--count", "1", "--seed", "-4"], ["--seed"]),
    ],
)
def test_episodes_bad_arguments(tmp_path, args, words):
    out = tmp_path / "out"
    _one_line_error(navprobe("sim", "episodes", *args, "--out", str(out)), *words)
    assert not out.exists() or not any(out.iterdir())


def test_unwritable_output_folder(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--out", str(blocker / "x"))
    _one_line_error(res, str(blocker / "x"))


def test_corrupt_episode_file(tmp_path):
    bad = tmp_path / "val.json.gz"
    bad.write_bytes(gzip.compress(b'{"episodes": [{"episode_id": 1'))
    out = tmp_path / "o"
    _one_line_error(
        navprobe("sim", "oracle", "--episode", str(bad), "--out", str(out)), "val.json.gz"
    )
    assert not out.exists()  # input is checked before any folder is created


def test_missing_episode_and_unknown_id(tmp_path):
    _one_line_error(navprobe("sim", "oracle", "--episode", str(tmp_path / "nope.json.gz")))
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--out", str(tmp_path))
    assert res.returncode == 0
    data = tmp_path / "val" / "val.json.gz"
    _one_line_error(navprobe("sim", "oracle", "--episode", f"{data}#999"), "999")


@pytest.mark.slow
def test_demo_runs(tmp_path):
    res = navprobe("demo", "--out", str(tmp_path / "demo"))
    assert res.returncode == 0, res.stderr
    words = ("vln", "objectnav", "decision", "SUCCESS", "trace.jsonl", "success within 3 m",
             "success within 1 m")  # fmt: skip
    for word in words:
        assert word in res.stdout
    for kind in ("vln", "objectnav"):
        assert (tmp_path / "demo" / kind / "trace.jsonl").exists()
        assert (tmp_path / "demo" / kind / "route.png").exists()
        page = tmp_path / "demo" / kind / "report" / "site" / "index.html"
        assert page.is_file() and page.resolve().as_uri() in res.stdout.replace("\n", "")
    assert "Try next" in res.stdout
    config = tmp_path / "demo" / "vln" / "config.json"  # the README's rerun of the demo
    assert "_gt" not in json.loads(config.read_text())["episode"]  # the episode file, not gt
    again = navprobe("run", "--config", str(config), "--out", str(tmp_path / "again"), "--quiet")
    assert again.returncode == 0, again.stderr
    assert (tmp_path / "again" / "metrics.json").is_file()


@pytest.mark.slow
def test_run_with_report_writes_the_episode_page(tmp_path):
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--seed", "3",
                   "--out", str(tmp_path / "eps"))  # fmt: skip
    assert res.returncode == 0, res.stderr
    episode = tmp_path / "eps" / "val" / "val.json.gz"
    res = navprobe("run", "--episode", str(episode), "--out", str(tmp_path / "run"), "--quiet",
                   "--max-decisions", "3", "--report")  # fmt: skip
    assert res.returncode == 0, res.stderr
    page = tmp_path / "run" / "report" / "site" / "index.html"
    assert f"episode page: {page}" in res.stdout.replace("\n", "")
    steps = (tmp_path / "run" / "trace.jsonl").read_text().splitlines()
    assert f'data-decisions="{len(steps) - 1}"' in page.read_text()  # all but the initial step


def test_serve_env_habitat_says_how_to_start_the_habitat_server():
    res = navprobe("serve-env", "habitat", "--config", "objectnav", "--split", "val")
    assert res.returncode == 2, res.stderr
    assert "-m navprobe_envkit.habitat --config objectnav" in res.stdout
    assert "--check-install" in res.stdout and "docs/habitat.md" in res.stdout


def test_export_habitat_writes_a_data_root_the_habitat_configs_read(tmp_path):
    root = tmp_path / "root"
    for kind in ("vln", "rxr", "objectnav"):
        res = navprobe("sim", "export-habitat", "--kind", kind, "--count", "2", "--out", str(root))
        assert res.returncode == 0, res.stderr
    assert "--config objectnav --split val --data-root" in " ".join(res.stdout.split())
    data = root / "data"
    assert (data / "datasets/R2R_VLNCE_v1-3_preprocessed/val/val_gt.json.gz").is_file()
    assert (data / "datasets/RxR_VLNCE_v0/val/val_guide_gt.json.gz").is_file()
    assert list((data / "datasets/objectnav/hm3d/v2/val/content").glob("house_s*.json.gz"))
    houses = sorted(p.name for p in (data / "scene_datasets/builtin").iterdir())
    assert houses and all((data / "scene_datasets/builtin" / h / f"{h}.glb").is_file()
                          for h in houses)  # fmt: skip
    bad = navprobe("sim", "export-habitat", "--kind", "mp3d", "--count", "1", "--out", str(root))
    assert bad.returncode != 0 and "--kind must be one of vln, rxr, objectnav" in bad.stderr


@pytest.mark.parametrize("command", [["run"], ["eval"], ["sim", "export-habitat"]])
def test_help_descriptions_wrap_as_paragraphs_at_80_columns(command):
    """Each paragraph of a command's description is reflowed to the terminal: no line
    ends where the next word would have fitted (a docstring's own line breaks are not
    kept)."""
    from typer.testing import CliRunner

    from navprobe.cli.main import app

    res = CliRunner().invoke(app, [*command, "--help"], env={"COLUMNS": "80"})
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    start = next(i for i, line in enumerate(lines) if "Usage:" in line) + 1
    description = [line.strip() for line in lines[start:] if not line.startswith("╭")]
    description = description[: next(i for i, line in enumerate(lines[start:])
                                     if line.startswith("╭"))]  # fmt: skip
    paragraphs = "\n".join(description).strip().split("\n\n")
    assert len(paragraphs) >= 2
    for paragraph in paragraphs:
        rows = paragraph.splitlines()
        for line, following in itertools.pairwise(rows):  # the next word would have fitted
            assert len(line) + 1 + len(following.split()[0]) > 78, paragraph
