"""The run site of an evaluation folder: the run page (tables, plots, one row per
episode) and a page per evaluated episode, under `DIR/report/site/` by default."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from navprobe.core.trace_file import read_trace
from navprobe.eval.results import Row, dedup, group_results, read_results
from navprobe.viz.html.episode_data import is_episode_folder
from navprobe.viz.html.run_page import EpisodeEntry, run_page
from navprobe.viz.html.site import PAGE, SITE_DIR, write_episode_site
from navprobe.viz.table_model import Report


def write_run_site(report: Report, out: Path | None = None, video: bool = False,
                   on_page: Callable[[int, int], None] | None = None) -> Path:  # fmt: skip
    """Write the run page of the evaluation `report` was built from, and a page per
    evaluated episode (its last attempt) under the same relative folder as in the
    evaluation (default `<folder>/report/site`); the path of the run page. `on_page` is
    told (pages done, pages in all) after each episode page."""
    out = Path(out) if out is not None else report.folder / SITE_DIR
    out.mkdir(parents=True, exist_ok=True)
    index = out / PAGE
    rows = dedup(read_results(report.folder).rows)
    entries = []
    for k, row in enumerate(rows, 1):
        entries.append(_entry(report.folder, row, out, index, video))
        if on_page:
            on_page(k, len(rows))
    labels = {(g.benchmark, g.config_hash): g.name for g in group_results(rows)}
    index.write_text(run_page(report, entries, labels), encoding="utf-8")
    return index


def _entry(folder: Path, row: Row, out: Path, index: Path, video: bool) -> EpisodeEntry:
    """An episode's page (when its folder has a trace) and its rounds per decision."""
    source = folder / row["folder"] if row.get("folder") else None
    if source is None or not is_episode_folder(source):
        return EpisodeEntry(row, (), None)
    page = write_episode_site(source, out / row["folder"], video, back=index)
    steps = [s for s in read_trace(source) if s.get("decision", -1) >= 0]
    rounds = tuple(len(s.get("retrieval_rounds") or []) for s in steps)
    return EpisodeEntry(row, rounds, page.relative_to(out).as_posix())
