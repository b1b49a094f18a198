"""An episode folder read for reports: the decisions of its trace with the records they
name, its metrics, its configuration and its call log (`records/calls.jsonl`, by id).

The trace names each decision's views (`obs_ids`), its place's detections and the
landmarks they updated, each move's frames (`frame_ids`) and path, and the records of
each retrieval round's images. Traces written before those fields existed are read
with the inference at the end of this module (marked there).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import DIRECTIONS
from navprobe.core.trace_file import TRACE_FILE, read_trace
from navprobe.memory.records import RECORDS, RecordStore
from navprobe.reasoning.call_log import read_call_log

Step = dict[str, Any]
POSE_TOLERANCE_M = 0.05  # a place's front view must sit this close to the decision pose
MAX_FRAME_EVERY = 10


@dataclass(frozen=True)
class Decision:
    """One decision step and the records it names: the 4 views of the place it assessed,
    that place's detections (landmark, view index, pixel box, score), and the stored
    frames and agent poses of the move it made."""

    step: Step
    obs_ids: tuple[str, ...]
    frame_ids: tuple[str, ...]
    path: tuple[Pose, ...]
    detections: tuple[Step, ...] = ()

    @property
    def index(self) -> int:
        return int(self.step["decision"])

    @property
    def action(self) -> dict[str, Any]:
        return self.step.get("action") or {}

    @property
    def outcome(self) -> dict[str, Any]:
        return self.action.get("outcome") or {}

    @property
    def moved(self) -> bool:
        """Whether the action walked (GoToWaypoint, VerticalMove, Stop with approach)."""
        return isinstance(self.outcome.get("actions"), int)


@dataclass(frozen=True)
class Episode:
    """What a report shows of one episode folder."""

    folder: Path
    initial: Step
    decisions: list[Decision]
    metrics: dict[str, Any]
    config: dict[str, Any]
    store: RecordStore
    calls: dict[int, Step] = field(default_factory=dict)  # the call log's lines by id

    @property
    def goal(self) -> str | None:
        """The task goal the agent was given (older traces: from the initial task state,
        None when the ablation has none)."""
        return self.initial.get("goal") or (self.initial.get("task_state") or {}).get("goal")

    @property
    def title(self) -> str:
        m = self.metrics
        return f"{m.get('kind', 'episode')} {m.get('scene_id', '?')} #{m.get('episode_id', '?')}"


def is_episode_folder(folder: Path) -> bool:
    return (Path(folder) / TRACE_FILE).is_file()


def load_episode(folder: Path) -> Episode:
    """Read an episode folder; ValueError naming the folder when it has no trace."""
    folder = Path(folder)
    if not is_episode_folder(folder):
        raise ValueError(f"{folder}: no {TRACE_FILE} (not an episode folder)")
    steps = read_trace(folder)
    initial = next((s for s in steps if s.get("decision") == -1), {})
    taken = [s for s in steps if s.get("decision", -1) >= 0]
    store = RecordStore.open(folder / RECORDS)
    recorded = all("obs_ids" in s for s in taken)
    decisions = _recorded(taken) if recorded else _inferred(store, taken)
    return Episode(folder, initial, decisions, _json(folder / "metrics.json"),
                   _json(folder / "config.json"), store,
                   read_call_log(folder / RECORDS))  # fmt: skip


def _json(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}


def _recorded(taken: list[Step]) -> list[Decision]:
    """The decisions with the records their trace names; a stored place (re-assessed
    after Backtrack) shows the detections recorded when it was observed."""
    dets = {s["node"]: tuple(s.get("place_detections") or ()) for s in taken if "pose" in s}
    out = []
    for s in taken:
        outcome = (s.get("action") or {}).get("outcome") or {}
        path = tuple(Pose(tuple(row[:3]), row[3]) for row in outcome.get("path") or ())
        out.append(Decision(s, tuple(s["obs_ids"]), tuple(outcome.get("frame_ids") or ()), path,
                            dets.get(s.get("node"), ())))  # fmt: skip
    return out


# -- traces written before obs_ids, frame_ids and path: inferred ----------------------------
# Place node `n<k>` holds the views `o<4k>`..`o<4k+3>` (front, left, back, right), checked
# against the decision's pose. A move was stored (as an edge, with a frame every
# `frame_every`-th action, `f<i>` in order) when the next decision observed its new place;
# the episode's last move never was, and is drawn straight to its target when reached.
# Detections and landmarks are not known.
def _inferred(store: RecordStore, taken: list[Step]) -> list[Decision]:
    poses = {s["node"]: s["pose"] for s in taken if "pose" in s}
    frames = _frames_by_move(store, taken, _stored_moves(taken))
    out = []
    for k, s in enumerate(taken):
        views = _place_views(store, s.get("node"), poses.get(s.get("node")))
        path = tuple(store.frame_pose(f) for f in frames.get(k, ()))
        outcome = (s.get("action") or {}).get("outcome") or {}
        if k == len(taken) - 1 and outcome.get("reached") and outcome.get("target"):
            path += (Pose(tuple(outcome["target"]), path[-1].yaw if path else 0.0),)
        out.append(Decision(s, views, frames.get(k, ()), path))
    return out


def _place_views(store: RecordStore, node: str | None, pose: Step | None) -> tuple[str, ...]:
    """The view ids of place `node`, or () when the store does not hold them at its pose."""
    if not node or not node[1:].isdigit() or pose is None:
        return ()
    k = int(node[1:]) * len(DIRECTIONS)
    ids = tuple(f"o{k + i}" for i in range(len(DIRECTIONS)))
    if not all(i in store for i in ids):
        return ()
    where = store.view_meta(ids[0]).cam_to_world[[0, 2], 3]
    near = np.hypot(*(where - np.asarray(pose["position"])[[0, 2]])) <= POSE_TOLERANCE_M
    return ids if near else ()


def _stored_moves(taken: list[Step]) -> list[int]:
    """Positions (in `taken`) of the decisions whose move became an edge: a move followed
    by a decision that observed its new place."""
    out = []
    for k, s in enumerate(taken[:-1]):
        outcome = (s.get("action") or {}).get("outcome") or {}
        if isinstance(outcome.get("actions"), int) and "pose" in taken[k + 1]:
            out.append(k)
    return out


def _frames_by_move(store: RecordStore, taken: list[Step], moves: list[int]) -> dict[int, tuple]:
    """Frame ids per stored move, split by action counts; {} when no frame rate explains
    the number of stored frames."""
    total = 0
    while f"f{total}" in store:
        total += 1
    counts = [taken[k]["action"]["outcome"]["actions"] for k in moves]
    every = next((e for e in range(1, MAX_FRAME_EVERY + 1)
                  if sum(n // e for n in counts) == total), None)  # fmt: skip
    if every is None:
        return {}
    out, start = {}, 0
    for k, n in zip(moves, counts, strict=True):
        out[k] = tuple(f"f{i}" for i in range(start, start + n // every))
        start += n // every
    return out
