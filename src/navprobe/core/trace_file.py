"""The episode trace file: its name in an episode folder and its reader.

One JSON object per line, one line per decision, in order (`agent.trace` writes it and
documents the fields of a step record). It lives here, below every layer, so that the
agent that writes traces and the reports and evaluation that read them share one
definition without viz or eval importing the agent.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

TRACE_FILE = "trace.jsonl"


def read_trace(folder: Path) -> list[dict[str, Any]]:
    """The step records of an episode folder, in order."""
    path = Path(folder) / TRACE_FILE
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line]
