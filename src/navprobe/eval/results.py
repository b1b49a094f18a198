"""Reading an evaluation folder's `results.jsonl`: robust parsing, last-wins, grouping.

`results.jsonl` is append-only, one JSON object per finished episode attempt. A torn
last line (a run killed mid-write) is skipped with a warning; any other line that is not
a JSON object with the key fields is an error naming the file and line. When the same
(config_hash, run, benchmark, episode_key) appears more than once (an error retried later), the
last line wins. Rows are grouped by (benchmark, config_hash): one group per table row.
A configuration whose rows several versions of the code wrote is reported as a warning.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navprobe.eval.result_log import RESULTS_FILE, row_key, row_problem

ABLATIONS = ("full", "no_task_state", "no_ekm", "no_retrieval_no_ekm", "full_graph")  # spec 8
Row = dict[str, Any]


@dataclass(frozen=True)
class Results:
    """The deduplicated rows of one folder and the warnings met while reading them."""

    folder: Path
    rows: list[Row]
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Group:
    """Every row of one configuration on one benchmark."""

    benchmark: str
    config_hash: str
    rows: list[Row]

    @property
    def kind(self) -> str:
        return self.rows[0]["kind"]

    @property
    def ablation(self) -> str:
        return self.rows[0]["ablation"]

    @property
    def reasoner(self) -> str:
        """The reasoner name, with its model when it has one: `openai/gpt-4o`."""
        first = self.rows[0]
        name, model = first.get("reasoner") or "?", first.get("model")
        return f"{name}/{model}" if model and name not in ("scripted", "random") else name

    @property
    def label(self) -> str:
        """A short name for table rows: ablation, reasoner and hash prefix."""
        return f"{self.ablation} · {self.reasoner} · {self.config_hash[:8]}"

    @property
    def name(self) -> str:
        """The label with the benchmark, for tables that span benchmarks."""
        return f"{self.benchmark} · {self.label}"

    def runs(self) -> dict[int, list[Row]]:
        """The rows per run index, in run order."""
        out: dict[int, list[Row]] = {}
        for row in sorted(self.rows, key=lambda r: r["run"]):
            out.setdefault(row["run"], []).append(row)
        return out


def read_results(folder: Path) -> Results:
    """The rows of `folder/results.jsonl`, last-wins; ValueError naming file and line."""
    path = Path(folder) / RESULTS_FILE
    if not Path(folder).is_dir():
        raise ValueError(f"{folder}: no such evaluation folder")
    if not path.is_file():
        raise ValueError(f"{path}: no results file (run `navprobe eval` first)")
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read ({e})") from None
    rows, warnings = _parse_lines(path, lines)
    rows = dedup(rows)
    return Results(Path(folder), rows, warnings + mixed_code(rows))


def mixed_code(rows: Iterable[Row]) -> list[str]:
    """A warning per configuration whose rows several versions of the code wrote (the
    row field `code`; "unrecorded" for rows older than it)."""
    codes: dict[tuple[str, str, str], set[str]] = {}
    for r in rows:
        key = (r["benchmark"], r["ablation"], r["config_hash"])
        codes.setdefault(key, set()).add(str(r.get("code") or "unrecorded"))
    return [f"{b} · {a} · {h[:8]}: its rows were written by {len(c)} versions of the code "
            f"({', '.join(sorted(c))}); its figures mix them"
            for (b, a, h), c in codes.items() if len(c) > 1]  # fmt: skip


def dedup(rows: Iterable[Row]) -> list[Row]:
    """One row per job (`result_log.row_key`): the last one."""
    latest: dict[tuple[str, int, str, str], Row] = {}
    for row in rows:
        key = row_key(row)
        latest.pop(key, None)  # the retried row takes the place of the last attempt
        latest[key] = row
    return list(latest.values())


def group_results(rows: Iterable[Row]) -> list[Group]:
    """Rows grouped by (benchmark, config_hash), ordered by benchmark, then ablation as in
    spec section 8, then reasoner and hash."""
    groups: dict[tuple[str, str], list[Row]] = {}
    for row in rows:
        groups.setdefault((row["benchmark"], row["config_hash"]), []).append(row)
    out = [Group(b, h, rs) for (b, h), rs in groups.items()]
    return sorted(
        out, key=lambda g: (g.benchmark, ablation_rank(g.ablation), g.reasoner, g.config_hash)
    )


def ablation_rank(name: str) -> int:
    """The position of an ablation in spec section 8 (unknown names last)."""
    return ABLATIONS.index(name) if name in ABLATIONS else len(ABLATIONS)


def _parse_lines(path: Path, lines: list[str]) -> tuple[list[Row], list[str]]:
    rows: list[Row] = []
    warnings: list[str] = []
    last = max((i for i, line in enumerate(lines) if line.strip()), default=-1)
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        problem = row_problem(line)
        if problem is None:
            rows.append(json.loads(line))
        elif i == last and problem.startswith("not valid JSON"):
            warnings.append(f"{path}:{i + 1}: skipped a torn last line (an interrupted run)")
        else:
            raise ValueError(f"{path}:{i + 1}: {problem} (`navprobe eval --skip-corrupt` on "
                             "the folder sets such lines aside)")  # fmt: skip
    return rows, warnings
