"""The report of an evaluation folder: every table, built from its results and traces,
and written as Markdown, CSV (one file per table) and LaTeX."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from navprobe.eval.cost_table import cost_table
from navprobe.eval.labeller import Labeller
from navprobe.eval.paired import difference_table, differences_summary
from navprobe.eval.planned import shortfalls
from navprobe.eval.report_writers import to_csv, to_latex, to_markdown
from navprobe.eval.results import RESULTS_FILE, Group, group_results, read_results
from navprobe.eval.retrieval_analysis import (
    dimension_shares,
    group_traces,
    retrieval_stats,
    retrieval_table,
)
from navprobe.eval.tables import ablation_table, metrics_summary, results_table
from navprobe.viz.table_model import Report, Table

REPORT_DIR = "report"


def build_report(folder: Path, labeller: Labeller) -> Report:
    """Every table of `folder`, and warnings that qualify them (configurations with fewer
    rows than planned first); ValueError (one line, naming the file) for bad input."""
    results = read_results(folder)
    if not results.rows:
        raise ValueError(f"{Path(folder) / RESULTS_FILE}: no finished episodes yet")
    groups = group_results(results.rows)
    warnings = [*shortfalls(Path(folder), results.rows), *results.warnings]
    tables = benchmark_tables(groups)
    tables.append(retrieval_section(Path(folder), groups, labeller, warnings))
    tables.append(cost_table(groups))
    summary = metrics_summary(groups)
    for bench, entry in summary.items():
        entry["differences"] = differences_summary([g for g in groups if g.benchmark == bench])
    return Report(Path(folder), tables, warnings, labeller.description, summary)


def benchmark_tables(groups: Sequence[Group]) -> list[Table]:
    """Per benchmark: its results table, then its ablation and difference tables when it
    holds several configurations."""
    tables: list[Table] = []
    for benchmark in dict.fromkeys(g.benchmark for g in groups):
        mine = [g for g in groups if g.benchmark == benchmark]
        more = (ablation_table(benchmark, mine), difference_table(benchmark, mine))
        tables += [results_table(benchmark, mine), *(t for t in more if t is not None)]
    return tables


def retrieval_section(
    folder: Path, groups: Sequence[Group], labeller: Labeller, warnings: list[str]
) -> Table:
    """The retrieval analysis of every configuration, its queries labelled by `labeller`."""
    stats = [(g.name, retrieval_stats(group_traces(folder, g, warnings))) for g in groups]
    labels = labeller.label(q for _, s in stats for q in s.queries)
    entries = [(name, s, dimension_shares(s.queries, labels)) for name, s in stats]
    return retrieval_table(entries, labeller.description)


def write_report(report: Report, out: Path) -> list[Path]:
    """Write `tables.md` (the report's warnings, then the tables), `tables.tex`, one
    `<table>.csv` per table and `metrics.json` (the results tables' aggregates per
    benchmark and configuration, and the paired differences from full) into `out`."""
    out.mkdir(parents=True, exist_ok=True)
    head = f"# NavProbe report: {report.folder}\n\nQueries labelled by {report.labeller}.\n\n"
    head += "".join(f"> warning: {w}\n\n" for w in report.warnings)
    files = {"tables.md": head + to_markdown(report.tables), "tables.tex": to_latex(report.tables)}
    files["metrics.json"] = json.dumps({"folder": str(report.folder),
                                        "benchmarks": report.metrics}, indent=2,
                                       ensure_ascii=False) + "\n"  # fmt: skip
    files |= {f"{t.slug}.csv": to_csv(t) for t in report.tables}
    for name, text in files.items():
        (out / name).write_text(text, encoding="utf-8")
    return [out / name for name in files]
