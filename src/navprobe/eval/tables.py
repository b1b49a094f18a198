"""The paper's result tables from an evaluation folder's rows: per benchmark and
configuration, and an ablation table when a benchmark holds several ablations.

Each run's value of a metric is the mean over that run's episodes; a table cell is the
mean over runs ± the sample std over runs ("–" for one run). OSR, SR, SPL, nDTW and SDTW
are printed in percent, as the paper does. Episodes with `status == "error"` (could not
be evaluated) count as failures in the success-based metrics (OSR, SR, SPL, SDTW: 0),
are excluded from the distance and path-fidelity means (NE, nDTW, DTG), and are always
reported as a count, in the column beside SR. Paper figures (spec section 11) are added
as labelled rows/columns for R2R-CE, RxR-CE and HM3D-ObjectNav.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from navprobe.eval.results import Group, Row, ablation_rank
from navprobe.viz.table_model import Cell, Num, Stat, Table


@dataclass(frozen=True)
class Metric:
    """A column: its results field, its name, whether it is printed ×100, and whether an
    error episode counts as a failure (0) or is left out of the mean."""

    key: str
    name: str
    percent: bool
    error_is_failure: bool

    @property
    def digits(self) -> int:
        return 1 if self.percent else 2


VLN_METRICS = (
    Metric("ne", "NE", False, False),
    Metric("osr", "OSR", True, True),
    Metric("success", "SR", True, True),
    Metric("spl", "SPL", True, True),
    Metric("ndtw", "nDTW", True, False),
    Metric("sdtw", "SDTW", True, True),
)
OBJECTNAV_METRICS = (
    Metric("success", "SR", True, True),
    Metric("spl", "SPL", True, True),
    Metric("dtg", "DTG", False, False),
)
PAPER: dict[tuple[str, str], dict[str, float]] = {  # spec section 11, 3 runs x 100 episodes
    ("R2R-CE", "full"): {"ne": 3.45, "osr": 78.0, "success": 71.7, "spl": 55.8},
    ("R2R-CE", "no_task_state"): {"ne": 3.94, "osr": 72.0, "success": 63.3, "spl": 51.4},
    ("R2R-CE", "no_ekm"): {"ne": 4.20, "osr": 67.7, "success": 65.0, "spl": 51.1},
    ("R2R-CE", "no_retrieval_no_ekm"): {"ne": 4.65, "osr": 69.3, "success": 57.3, "spl": 43.1},
    ("R2R-CE", "full_graph"): {"ne": 3.83, "osr": 70.3, "success": 62.0, "spl": 48.8},
    ("RxR-CE", "full"): {"ne": 5.39, "success": 55.3, "spl": 38.6, "ndtw": 53.9},
    ("HM3D-ObjectNav", "full"): {"success": 79.3, "spl": 43.8},
}
PAPER_RUNS, PAPER_EPISODES = 3, 100
ERROR_NOTE = (
    "Mean ± sample std over runs of each run's episode mean (– for one run). "
    "Error episodes count as failures in OSR/SR/SPL/SDTW and are excluded from NE/nDTW/DTG."
)


def metrics_for(kind: str) -> tuple[Metric, ...]:
    """The metric columns of a task kind (vln or objectnav)."""
    return OBJECTNAV_METRICS if kind == "objectnav" else VLN_METRICS


def run_value(rows: Sequence[Row], metric: Metric) -> float | None:
    """One run's value of `metric` (×100 if a percentage); None if no episode has one."""
    values = []
    for row in rows:
        if row["status"] == "error":
            if metric.error_is_failure:
                values.append(0.0)
        elif isinstance(row.get(metric.key), int | float):
            values.append(float(row[metric.key]))
    if not values:
        return None
    return statistics.fmean(values) * (100.0 if metric.percent else 1.0)


def over_runs(values: Sequence[float | None], digits: int) -> Stat | None:
    """Mean and sample std of the runs' values (runs without a value are left out)."""
    known = [v for v in values if v is not None]
    if not known:
        return None
    std = statistics.stdev(known) if len(known) > 1 else None
    return Stat(statistics.fmean(known), std, digits)


def metric_stat(group: Group, metric: Metric) -> Stat | None:
    """`metric` of one configuration over its runs."""
    runs = group.runs().values()
    return over_runs([run_value(rows, metric) for rows in runs], metric.digits)


def results_table(benchmark: str, groups: Sequence[Group]) -> Table:
    """One row per configuration of `benchmark` (and the paper's row, when it has one);
    the error count stands beside SR, so that no terminal part shows SR without it."""
    metrics = metrics_for(groups[0].kind)
    header = ["configuration", *beside_sr(metrics, [m.name for m in metrics], "errors"),
              "runs", "episodes/run"]  # fmt: skip
    rows: list[list[Cell]] = []
    for g in groups:
        runs, per_run, errors = _counts(g)
        stats = [metric_stat(g, m) for m in metrics]
        rows.append([g.label, *beside_sr(metrics, stats, errors), runs, per_run])
    paper = PAPER.get((benchmark, "full"))
    if paper:
        figures = beside_sr(metrics, [_paper(paper, m) for m in metrics], None)
        rows.append(["paper (NavProbe, full)", *figures, PAPER_RUNS, PAPER_EPISODES])
    title = f"{benchmark}: results{_within(groups)}"
    return Table(f"results_{table_slug(benchmark)}", title, header, rows, ERROR_NOTE)


def ablation_table(benchmark: str, groups: Sequence[Group]) -> Table | None:
    """The ablations of `benchmark` in spec order with the paper's figures as extra
    columns; None when the benchmark holds a single ablation."""
    if len({g.ablation for g in groups}) < 2:
        return None
    metrics = metrics_for(groups[0].kind)
    cited = [
        m for m in metrics if any(m.key in PAPER.get((benchmark, g.ablation), {}) for g in groups)
    ]
    header = ["ablation", "reasoner", *beside_sr(metrics, [m.name for m in metrics], "errors"),
              "runs", *(f"paper {m.name}" for m in cited)]  # fmt: skip
    rows: list[list[Cell]] = []
    ordered = sorted(groups, key=lambda g: (ablation_rank(g.ablation), g.reasoner, g.config_hash))
    for g in ordered:
        paper = PAPER.get((benchmark, g.ablation), {})
        stats = [metric_stat(g, m) for m in metrics]
        runs, _, errors = _counts(g)
        rows.append([g.ablation, g.reasoner, *beside_sr(metrics, stats, errors), runs,
                     *(_paper(paper, m) for m in cited)])  # fmt: skip
    title = f"{benchmark}: ablations{_within(groups)}"
    names = tuple(g.label for g in ordered)
    return Table(f"ablation_{table_slug(benchmark)}", title, header, rows, ERROR_NOTE, names)


def beside_sr(metrics: Sequence[Metric], cells: Sequence[Cell], errors: Cell) -> list[Cell]:
    """The metric `cells` with `errors` inserted right after SR's."""
    k = [m.name for m in metrics].index("SR") + 1
    return [*cells[:k], errors, *cells[k:]]


def success_radii(groups: Sequence[Group]) -> list[float]:
    """The success radii (m) the rows' metrics used, as the worlds reported them."""
    found = {row["success_radius"] for g in groups for row in g.rows
             if isinstance(row.get("success_radius"), int | float)}  # fmt: skip
    return sorted(found)


def _within(groups: Sequence[Group]) -> str:
    """The ' (success within 3 m)' of a table's title; '' when no row says."""
    radii = success_radii(groups)
    return f" (success within {' / '.join(f'{r:g}' for r in radii)} m)" if radii else ""


def metrics_summary(groups: Sequence[Group]) -> dict[str, Any]:
    """The results tables as data: per benchmark and configuration, each metric's mean
    and sample std over runs (null for one run) in the tables' units (OSR, SR, SPL, nDTW,
    SDTW in percent; NE and DTG in metres), its per-run values, and the counts."""
    out: dict[str, Any] = {}
    for g in groups:
        bench = out.setdefault(g.benchmark, {"success_radius_m": None, "configurations": {}})
        radii = success_radii([g])
        bench["success_radius_m"] = radii[0] if len(radii) == 1 else radii or None
        runs, per_run, errors = _counts(g)
        bench["configurations"][g.config_hash] = {
            "label": g.label, "ablation": g.ablation, "reasoner": g.reasoner, "runs": runs,
            "episodes_per_run": per_run, "errors": errors,
            "metrics": {m.name: _metric_summary(g, m) for m in metrics_for(g.kind)},
        }  # fmt: skip
    return out


def _metric_summary(group: Group, metric: Metric) -> dict[str, Any] | None:
    per_run = [run_value(rows, metric) for rows in group.runs().values()]
    stat = over_runs(per_run, metric.digits)
    if stat is None:
        return None
    return {"mean": stat.mean, "std": stat.std, "per_run": per_run, "digits": metric.digits,
            "unit": "%" if metric.percent else "m"}  # fmt: skip


def _counts(group: Group) -> tuple[int, int | str, int]:
    """Runs, episodes per run (n, or "min-max" when runs differ), error episodes."""
    sizes = [len(rows) for rows in group.runs().values()]
    per_run = sizes[0] if min(sizes) == max(sizes) else f"{min(sizes)}-{max(sizes)}"
    errors = sum(row["status"] == "error" for row in group.rows)
    return len(sizes), per_run, errors


def _paper(figures: dict[str, float], metric: Metric) -> Num | None:
    value = figures.get(metric.key)
    return None if value is None else Num(value, metric.digits)


def table_slug(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name.lower()).strip("_")
