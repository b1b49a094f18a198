"""Entry point of the `navprobe` command."""

from __future__ import annotations

import logging

import typer

from navprobe.cli import dataset, demo, evaluate, report, run, serve_env, sim
from navprobe.cli.errors import fail

LOG_LEVELS = ("debug", "info", "warning", "error")

app = typer.Typer(help="NavProbe: evidence-grounded zero-shot navigation.", no_args_is_help=True,
                  pretty_exceptions_enable=False, add_completion=False,
                  rich_markup_mode="markdown")  # fmt: skip
app.add_typer(sim.app, name="sim")
app.add_typer(dataset.app, name="dataset")
app.add_typer(serve_env.app, name="serve-env")
app.command("demo")(demo.demo)
app.command("run")(run.run)
app.command("eval")(evaluate.evaluate)
app.command("report")(report.report)


@app.callback()
def main(
    log_level: str = typer.Option(
        None, "--log-level", help=f"log messages from this level on: {' | '.join(LOG_LEVELS)} "
        "[warning; info for serve-env]"),
) -> None:  # fmt: skip
    """NavProbe: evidence-grounded zero-shot navigation."""
    if log_level is None:
        return
    if log_level.lower() not in LOG_LEVELS:
        raise fail(f"--log-level must be one of {', '.join(LOG_LEVELS)}, got {log_level!r}")
    logging.basicConfig(level=log_level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")  # fmt: skip


if __name__ == "__main__":
    app()
