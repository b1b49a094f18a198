"""`navprobe report DIR`: the result, ablation, retrieval and cost tables of an evaluation
folder, printed and written to DIR/report (tables.md, one CSV per table, tables.tex)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer
from rich.console import Console
from rich.text import Text

from navprobe.cli import outputs
from navprobe.cli.errors import err_console, fail, user_errors
from navprobe.cli.folder_lock import LOCK_FILE, FolderInUse, check_unlocked

LABELLERS = ("rules", "model")
PIPED_WIDTH = 100  # columns when stdout is not a terminal and COLUMNS is unset


def report(
    folder: Path = typer.Argument(
        ..., help="evaluation folder (holds results.jsonl); with --html also an episode folder"
    ),
    html: bool = typer.Option(False, "--html", help="also write the site DIR/report/site"),
    video: bool = typer.Option(False, "--video", help="with --html: a video per episode"),
    labeller: str = typer.Option("rules", help="query labeller: rules (offline) | model"),
    model: str = typer.Option(None, help="model of the query labeller (--labeller model)"),
    base_url: str = typer.Option(None, help="OpenAI-compatible endpoint (--labeller model)"),
    api_key_env: str = typer.Option("NAVPROBE_API_KEY", help="environment variable of the key"),
    out: Path = typer.Option(None, help="report folder (default DIR/report)"),
    force: bool = outputs.FORCE,
) -> None:
    """Print the paper's tables for an evaluation folder and write them as MD, CSV and LaTeX;
    with --html, write the browsable site (run page and episode pages)."""
    from navprobe.eval.report import REPORT_DIR, build_report

    if labeller not in LABELLERS:
        raise fail(f"--labeller must be one of {', '.join(LABELLERS)}, got {labeller!r}")
    if video and not html:
        raise fail("--video needs --html")
    if labeller == "model" and not model:
        raise fail("--labeller model needs --model NAME (the labeller's model)")
    if folder.is_file():
        raise fail(f"{folder} is a file; report takes an evaluation or episode folder")
    if html and _episode_only(folder):
        with user_errors():
            typer.echo(episode_page(folder, out, video, force))
        return
    target = out or folder / REPORT_DIR
    with user_errors():
        outputs.check_output(target, outputs.REPORT, force)
    with user_errors(), _labeller(labeller, folder, model, base_url, api_key_env) as chosen:
        built = build_report(folder, chosen)
    if still_written(folder):
        built.warnings.insert(0, f"{folder} is still being written (a navprobe command holds "
                              f"{folder / LOCK_FILE}): these figures are partial; report again "
                              "when it ends")  # fmt: skip
    with user_errors(), outputs.claimed(target, outputs.REPORT, force):
        _write(built, target, html, video)


def _write(built, target: Path, html: bool, video: bool) -> None:
    """Print the tables and write them (and with `html` the site) into `target`."""
    from navprobe.eval.console_tables import print_tables
    from navprobe.eval.report import write_report

    for warning in built.warnings:
        err_console.print(Text.assemble(("warning:", "yellow"), " ", warning), soft_wrap=True)
    width = None if sys.stdout.isatty() or "COLUMNS" in os.environ else PIPED_WIDTH
    console = Console(width=width, emoji=False)
    print_tables(built.tables, console, str(target / "tables.md"))
    console.print(f"queries labelled by {built.labeller}", highlight=False, markup=False)
    written = write_report(built, target)
    console.print(f"wrote {', '.join(p.name for p in written)} to {target}", highlight=False,
                  markup=False)  # fmt: skip
    console.print(f"every table, names in full: {target / 'tables.md'}", highlight=False,
                  markup=False)  # fmt: skip
    if html:
        from navprobe.eval.report_site import write_run_site

        with _page_progress() as on_page:
            index = write_run_site(built, target / "site", video, on_page)
        console.print(str(index), highlight=False)


def still_written(folder: Path) -> bool:
    """True while a live command (a running `eval`) holds `folder`'s lock."""
    try:
        check_unlocked(folder)
    except FolderInUse:
        return True
    return False


def episode_page(folder: Path, report_dir: Path | None = None, video: bool = False,
                 force: bool = False) -> Path:  # fmt: skip
    """Write the HTML page of the episode folder `folder` into `report_dir`/site (default
    `folder`/report/site); the path of its index.html. ValueError for a refused folder."""
    from navprobe.eval.report import REPORT_DIR
    from navprobe.viz.html.site import write_episode_site

    target = report_dir or folder / REPORT_DIR
    with outputs.claimed(target, outputs.REPORT, force):
        return write_episode_site(folder, target / "site", video)


@contextmanager
def _page_progress() -> Iterator:
    """A progress bar on stderr for the episode pages; yields its `on_page` callback."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    with Progress("episode pages", BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(),
                  console=err_console, transient=True) as bar:  # fmt: skip
        task = bar.add_task("pages", total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


def _episode_only(folder: Path) -> bool:
    """An episode folder (a trace, no results file) rather than an evaluation folder."""
    from navprobe.eval.results import RESULTS_FILE

    return (folder / "trace.jsonl").is_file() and not (folder / RESULTS_FILE).is_file()


@contextmanager
def _labeller(
    name: str, folder: Path, model: str, base_url: str | None, api_key_env: str
) -> Iterator:
    """The rule labeller, or the model labeller with its backend open for the report."""
    from navprobe.eval.labeller import ModelLabeller, RuleLabeller

    if name == "rules":
        yield RuleLabeller()
        return
    from navprobe.eval.label_store import LABELS_FILE, LabelStore
    from navprobe.reasoning.backend import OpenAIBackend
    from navprobe.reasoning.config import BackendConfig, RoleConfig

    config = BackendConfig(roles={ModelLabeller.role: RoleConfig(model=model, max_tokens=256)},
                           base_url=base_url, api_key_env=api_key_env)  # fmt: skip
    with OpenAIBackend(config) as backend:
        yield ModelLabeller(backend, LabelStore(folder / LABELS_FILE))
