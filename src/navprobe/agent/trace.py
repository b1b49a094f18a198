"""The episode trace: one JSON line per decision, flushed as soon as it is written.

Every step record has at least `decision`, `retrieval_rounds` (one object per round:
query, items, conclusion, `images` sent and their `image_ids`: per image, the record
ids it was drawn from, [] for a map), `ekm_ops`, `model_calls` (role, tokens, latency,
cache hit; `call_id`, the attempt's line in `records/calls.jsonl`, which holds its request
and raw reply: `reasoning.call_log`) and `action` (type, arguments, outcome). Images are
referenced by record-store ids; positions are world metres and yaws radians, rounded to mm and mrad.

- initial step (decision -1): `goal` (the task goal the agent was given),
  `landmark_categories`, `task_state`.
- a decision at a place it observed: `node`, `pose`, `floor`, `obs_ids` (its 4 views:
  front, left, back, right), `detections` (categories), `place_detections` (landmark,
  view index, pixel box x0 y0 x1 y1, score) and `landmarks` (id, category, position of
  each landmark those detections created or moved); after a Stop with approach "stay"
  the place is reused (`reused_place`, no new views).
- the decision's steps: `terminal_check` (objective, the approach's `frame_ids`, the
  `node` and `obs_ids` of the views it judged, terminal, missing_constraints) when a
  Stop was pending; `working_memory` (kind, text per entry, in order); `skills` (every
  skill choice: type, arguments, the place it planned from); `backtracks` (the places
  switched to); `preparations` (skill choices that failed to ground); `grounding`.
- `action` is the last skill choice (or STOP after a terminal check "done"); a move's
  `action.outcome`: reached, actions, truncated, `frame_ids` (the frames stored while
  moving) and `path` (the agent pose after each action, [x, y, z, yaw]).

Traces written before these fields existed lack them; reports infer what they can. The
file's name and its reader are in `navprobe.core.trace_file`, shared with the reports.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.trace_file import TRACE_FILE

DIGITS = 3  # mm, mrad


def rounded(values: Sequence[float]) -> list[float]:
    """Numbers rounded to `DIGITS` decimals, for the trace."""
    return [round(float(v), DIGITS) for v in values]


def pose_row(pose: Pose) -> list[float]:
    """A pose as the trace's [x, y, z, yaw] row."""
    return rounded((*pose.position, pose.yaw))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class TraceWriter:
    """Appends step records to `<folder>/trace.jsonl` (fsynced per line)."""

    def __init__(self, folder: Path):
        folder.mkdir(parents=True, exist_ok=True)
        self.path = folder / TRACE_FILE
        self._file = self.path.open("a", encoding="utf-8")

    def write(self, record: dict[str, Any]) -> None:
        self._file.write(json.dumps(_jsonable(record), ensure_ascii=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()
