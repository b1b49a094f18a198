"""The retrieval analysis of spec section 10, computed from the episode traces.

Per configuration, pooled over its runs and evaluated episodes: the share of decisions
that invoke retrieval (one or more rounds), the same share excluding each episode's
first decision (where retrieval is never offered), the mean rounds at decisions that
retrieve, and the share of queries in each labelled dimension and with >= 2 of them.
Shares of dimensions are over the labelled query occurrences (a query asked twice
counts twice); unlabelled queries are counted apart.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navprobe.core.trace_file import read_trace
from navprobe.eval.label_store import DIMENSIONS, QueryLabel
from navprobe.eval.results import Group
from navprobe.viz.table_model import Cell, Num, Table

Step = dict[str, Any]
PAPER_RETRIEVAL = {"share": 46.71, "share_later": 53.79, "rounds": 1.82, "action": 68.44,
                   "spatial": 55.72, "landmark": 29.05, "multi": 48.24}  # fmt: skip


@dataclass(frozen=True)
class RetrievalStats:
    """Decision and query counts of one configuration."""

    episodes: int
    decisions: int
    retrieving: int
    later_decisions: int  # decisions after each episode's first
    later_retrieving: int
    rounds: int  # summed over the decisions that retrieve
    queries: tuple[str, ...]  # every round's query, in trace order

    @property
    def share(self) -> float | None:
        return _percent(self.retrieving, self.decisions)

    @property
    def share_later(self) -> float | None:
        return _percent(self.later_retrieving, self.later_decisions)

    @property
    def mean_rounds(self) -> float | None:
        return self.rounds / self.retrieving if self.retrieving else None


@dataclass(frozen=True)
class DimensionShares:
    """Percent of labelled queries per dimension and with >= 2 dimensions."""

    labelled: int
    unlabelled: int
    shares: dict[str, float | None]
    multi: float | None


def decisions(steps: Iterable[Step]) -> list[Step]:
    """The decision steps of a trace (the initial step, decision -1, left out)."""
    return [s for s in steps if s.get("decision", -1) >= 0]


def retrieval_stats(episodes: Iterable[Sequence[Step]]) -> RetrievalStats:
    """Counts over the traces of several episodes."""
    n = total = retrieving = later = later_retrieving = rounds = 0
    queries: list[str] = []
    for steps in episodes:
        n += 1
        for k, step in enumerate(decisions(steps)):
            done = step.get("retrieval_rounds") or []
            total += 1
            later += k > 0
            if done:
                retrieving += 1
                later_retrieving += k > 0
                rounds += len(done)
                queries += [r["query"] for r in done if isinstance(r.get("query"), str)]
    return RetrievalStats(n, total, retrieving, later, later_retrieving, rounds, tuple(queries))


def dimension_shares(queries: Sequence[str], labels: Mapping[str, QueryLabel]) -> DimensionShares:
    """Dimension shares of the query occurrences that have a label."""
    labelled = [labels[q].dimensions for q in queries if labels[q].dimensions is not None]
    count = len(labelled)
    shares = {d: _percent(sum(d in dims for dims in labelled), count) for d in DIMENSIONS}
    multi = _percent(sum(len(dims) >= 2 for dims in labelled), count)
    return DimensionShares(count, len(queries) - count, shares, multi)


def group_traces(folder: Path, group: Group, warnings: list[str]) -> list[list[Step]]:
    """The traces of a configuration's evaluated episodes; a missing or unreadable trace
    is left out with a warning."""
    traces = []
    for row in group.rows:
        if row["status"] != "done" or not row.get("folder"):
            continue
        path = Path(folder) / row["folder"]
        try:
            traces.append(read_trace(path))
        except (OSError, ValueError) as e:
            warnings.append(f"{path}: trace left out of the retrieval analysis ({e})")
    return traces


def retrieval_table(
    entries: Sequence[tuple[str, RetrievalStats, DimensionShares]], labeller: str
) -> Table:
    """One row per (configuration label, stats, shares), then the paper's row."""
    header = ["configuration", "episodes", "decisions", "retrieve %", "retrieve % (excl. first)",
              "rounds", "queries", "action %", "spatial %", "landmark %", "≥2 dims %",
              "unlabelled"]  # fmt: skip
    rows: list[list[Cell]] = [_row(label, stats, dims) for label, stats, dims in entries]
    p = PAPER_RETRIEVAL
    rows.append(["paper (R2R-CE, full)", None, None, Num(p["share"], 2), Num(p["share_later"], 2),
                 Num(p["rounds"], 2), None, *(Num(p[d], 2) for d in DIMENSIONS),
                 Num(p["multi"], 2), None])  # fmt: skip
    note = (f"Queries labelled by {labeller}. Pooled over runs; dimension shares are over "
            "labelled queries and are non-exclusive.")  # fmt: skip
    return Table("retrieval", "Retrieval analysis", header, rows, note)


def _row(label: str, stats: RetrievalStats, dims: DimensionShares) -> list[Cell]:
    shares = [_num(dims.shares[d]) for d in DIMENSIONS]
    return [label, stats.episodes, stats.decisions, _num(stats.share), _num(stats.share_later),
            _num(stats.mean_rounds), len(stats.queries), *shares, _num(dims.multi),
            dims.unlabelled]  # fmt: skip


def _num(value: float | None) -> Num | None:
    return None if value is None else Num(value, 2)


def _percent(part: int, whole: int) -> float | None:
    return 100.0 * part / whole if whole else None
