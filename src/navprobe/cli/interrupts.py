"""Ctrl-C and SIGTERM in a command that writes results: stop, keep what was made, say so.

Inside an output folder's claim SIGTERM raises the KeyboardInterrupt that SIGINT raises
(`folder_lock.sigterm_as_interrupt`), so `finally` blocks run and the lock is released
either way; `signal_of` tells the two apart. An episode stopped that way is marked:
its metrics.json says `ended_by` "interrupted" with the decisions its trace holds, and
its trace ends with an `interrupted` line (decision -2, after the initial step's -1 and
the decisions' 0..N, so readers of decisions skip it). Such an episode is no result; a
rerun of the same command replaces it. The command exits with `EXIT_CODE` (128 +
SIGINT, as a shell reports an interrupted command).
"""

from __future__ import annotations

import json
import re
import signal
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import typer

from navprobe.core.trace_file import TRACE_FILE

if TYPE_CHECKING:
    from navprobe.core.episode import EpisodeSpec

INTERRUPTED = "interrupted"  # ended_by and error_kind of an episode stopped by a signal
EXIT_CODE = 130
TRACE_MARK = -2  # the `decision` of the trace line that marks the interruption


def signal_of(exc: KeyboardInterrupt) -> str:
    """The signal behind a KeyboardInterrupt: SIGTERM when the folder lock's handler
    raised it ("signal 15", `folder_lock.sigterm_as_interrupt`), else SIGINT (Ctrl-C)."""
    found = re.fullmatch(r"signal (\d+)", str(exc))
    return signal.Signals(int(found[1])).name if found else "SIGINT"


def mark_interrupted(folder: Path, episode: EpisodeSpec, by: str) -> dict[str, Any]:
    """Write the interrupted episode's metrics.json and the trace's closing mark; the
    metrics. `by` names the signal."""
    from navprobe.agent.runner import decisions_played

    decisions = decisions_played(folder)
    why = f"interrupted by {by} after {decisions} decisions"
    metrics = {"episode_id": episode.episode_id, "scene_id": episode.scene_id,
               "kind": episode.kind, "decisions": decisions, "stopped": False,
               "ended_by": INTERRUPTED, "error": why, "error_kind": INTERRUPTED}  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "metrics.json").write_text(json.dumps(metrics, indent=2))
    mark = {"decision": TRACE_MARK, "step": INTERRUPTED, "signal": by,
            "decisions": decisions, "at": datetime.now(timezone.utc).isoformat()}  # fmt: skip
    with open(folder / TRACE_FILE, "a", encoding="utf-8") as f:
        f.write(json.dumps(mark) + "\n")
    return metrics


def interrupted_decisions(folder: Path) -> int | None:
    """The decisions of the interrupted episode `folder` holds, None if it holds none."""
    try:
        metrics = json.loads((folder / "metrics.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(metrics, dict) or metrics.get("ended_by") != INTERRUPTED:
        return None
    return int(metrics.get("decisions") or 0)


def stopped(exc: KeyboardInterrupt, what: str) -> NoReturn:
    """One line for a command interrupted (by `exc`) outside an episode (`what` it
    kept), and the exit."""
    from navprobe.cli.errors import err_console

    err_console.print(f"interrupted by {signal_of(exc)}: {what}", markup=False, soft_wrap=True)
    raise typer.Exit(EXIT_CODE)
