"""What a user reads, as they run the commands: `report` tables that fit 80 and 100
columns without cutting a number, `report/metrics.json` holding what the Markdown table
shows, and `run`'s decision lines within 80 columns."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # a real evaluation and a full-size run

NAVPROBE = Path(sys.executable).with_name("navprobe")


def navprobe(*args: str, columns: int | None = None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    if columns:
        env["COLUMNS"] = str(columns)
    return subprocess.run([str(NAVPROBE), *args], capture_output=True, text=True, env=env,
                          timeout=600)  # fmt: skip


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory) -> Path:
    """Two ablations, two runs: long configuration names and every table of the report."""
    out = tmp_path_factory.mktemp("eval")
    res = navprobe("eval", "--dataset", "builtin:vln:2", "--runs", "2", "--workers", "2",
                   "--ablation", "full,no_ekm", "--max-decisions", "2", "--resolution", "160x90",
                   "--out", str(out), "--force")  # fmt: skip
    assert res.returncode == 0, res.stderr
    return out


def _markdown_rows(text: str) -> list[list[str]]:
    """The cells of every Markdown table row in `text`, headers included."""
    rows = []
    for line in text.splitlines():
        if line.startswith("| ") and not line.startswith("| ---"):
            rows.append([c.strip() for c in line.strip("|").split(" | ")])
    return rows


@pytest.mark.parametrize("columns", [80, 100])
def test_report_tables_fit_the_terminal_and_never_cut_a_number(evaluation, columns):
    res = navprobe("report", str(evaluation), "--force", columns=columns)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert max(len(line.rstrip()) for line in lines) <= columns
    assert "…" not in res.stdout
    shown = res.stdout.replace("│", " ")
    markdown = (evaluation / "report" / "tables.md").read_text()
    numbers = {c for row in _markdown_rows(markdown) for c in row
               if re.fullmatch(r"[\d.]+( ± ([\d.]+|–))?", c)}  # fmt: skip
    assert numbers and all(f" {n} " in shown for n in numbers), numbers
    legend = dict(re.findall(r"^\s+([A-Z]\d*)  (\S.*)$", res.stdout, re.M))
    hashes = {name.rsplit(" · ", 1)[-1] for name in legend.values() if " · " in name}
    assert len(hashes) == 2  # the two configurations
    assert f"{evaluation / 'report' / 'tables.md'}" in res.stdout


def test_metrics_json_holds_the_markdown_results_table(evaluation):
    res = navprobe("report", str(evaluation), "--force")
    assert res.returncode == 0, res.stderr
    summary = json.loads((evaluation / "report" / "metrics.json").read_text())
    bench = summary["benchmarks"]["builtin-vln"]
    assert bench["success_radius_m"] == 3.0
    text = (evaluation / "report" / "tables.md").read_text()
    assert "## builtin-vln: results (success within 3 m)" in text
    table = text.split("## builtin-vln: results")[1].split("##")[0]
    header, *rows = _markdown_rows(table)
    assert len(rows) == len(bench["configurations"]) == 2
    for config_hash, entry in bench["configurations"].items():
        row = next(r for r in rows if r[0] == entry["label"])
        assert config_hash.startswith(row[0][-8:])  # the label ends with the hash's prefix
        cells = dict(zip(header, row, strict=True))
        for name, m in entry["metrics"].items():
            std = "–" if m["std"] is None else f"{m['std']:.{m['digits']}f}"
            assert cells[name] == f"{m['mean']:.{m['digits']}f} ± {std}", name
            runs = [v for v in m["per_run"] if v is not None]
            assert m["mean"] == pytest.approx(sum(runs) / len(runs))
        assert cells["runs"] == str(entry["runs"]) and cells["errors"] == str(entry["errors"])


def test_run_prints_one_line_of_at_most_80_columns_per_decision(tmp_path):
    data = tmp_path / "eps"
    assert navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--seed", "3",
                    "--out", str(data)).returncode == 0  # fmt: skip
    res = navprobe("run", "--episode", str(data / "val" / "val.json.gz"),
                   "--out", str(tmp_path / "run"), columns=80)  # fmt: skip
    assert res.returncode == 0, res.stderr
    decisions = [x for x in res.stdout.splitlines() if re.match(r"\s+\d+  n\d+ ", x)]
    steps = (tmp_path / "run" / "trace.jsonl").read_text().splitlines()
    assert len(decisions) == len(steps) - 1  # every decision, each on one line
    header = next(x for x in res.stdout.splitlines() if "decision" in x and "outcome" in x)
    assert all(len(line) <= 80 for line in [header, *decisions])
    assert header.split() == ["decision", "place", "action", "outcome", "rounds", "calls",
                              "actions"]  # fmt: skip
