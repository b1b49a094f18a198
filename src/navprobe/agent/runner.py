"""Running one episode end to end: reset the world, run the agent, score it, save it.

An episode folder holds `config.json` (the resolved run configuration and its hash),
`trace.jsonl` (one line per decision), `records/` (images) and `metrics.json` (the
benchmark's metrics plus how the episode ended). A failing agent never raises: the
episode is recorded as failed with its reason.
"""

from __future__ import annotations

import hashlib
import json
import traceback
from pathlib import Path
from typing import Any

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import EpisodeOutcome, NavProbeAgent, Task
from navprobe.core.episode import EpisodeSpec
from navprobe.core.observation import Observation
from navprobe.core.trace_file import TRACE_FILE, read_trace
from navprobe.envs.base import Environment
from navprobe.envs.remote import EnvironmentConnectionError
from navprobe.memory.records import RECORDS
from navprobe.memory.records_kept import KEPT_FILE, KeepRecords, keep_records

UNSUPPORTED_WORLD = "unsupported_world"  # error_kind: the world cannot serve the detector
WORLD_CONNECTION = "world_connection"  # error_kind: the world's server could not be reached


def task_of(episode: EpisodeSpec) -> Task:
    """What the agent may know of an episode."""
    return Task(episode.kind, episode.task_goal(), episode.object_category)


def config_hash(config: dict[str, Any]) -> str:
    """Short sha256 of a canonical JSON configuration."""
    blob = json.dumps(config, sort_keys=True, default=str).encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def run_one(env: Environment, episode: EpisodeSpec, agent: NavProbeAgent, folder: Path,
            run_config: dict[str, Any], hashed: dict[str, Any] | None = None,
            keep: KeepRecords = "compact") -> dict[str, Any]:  # fmt: skip
    """Play `episode` in `env` with `agent`, writing everything under `folder`.

    config.json holds `run_config` and the hash of `hashed`, the part of it that changes
    results (default: all of it). Once the episode is over, its records are kept as
    `keep` says (`memory.records_kept`: "compact" smaller copies of every record, "all"
    as written), before metrics.json is written.

    `ended_by` "error" (a model call failed, the world's server was lost, or the world
    cannot serve the agent's detector) or "crash" (an exception in the agent or the
    world: its reset, a step or its metrics) marks an episode that is an error, not a
    result; `error_kind` says which ("model", "model_connection", WORLD_CONNECTION,
    UNSUPPORTED_WORLD, checked on the first observation before any model call, or
    "crash"); an episode cut short by an exception has its traceback in `error.txt` and
    counts the decisions its trace holds. config.json gets, at the end, what the
    model requests carried in practice (`model_in_use`: structured mode, token
    parameter and limits learnt during the run), outside the hashed configuration.
    """
    folder.mkdir(parents=True, exist_ok=True)
    config = {**run_config, "config_hash": config_hash(run_config if hashed is None else hashed)}
    _write_json(folder / "config.json", config)
    started = False
    try:
        first = env.reset(episode)
        started = True
        refusal = world_refusal(agent, first)
        outcome = (EpisodeOutcome(ended_by="error", error=refusal, error_kind=UNSUPPORTED_WORLD)
                   if refusal else agent.run(env, task_of(episode), folder))  # fmt: skip
    except Exception as exc:  # an episode's crash is recorded, not raised
        outcome = _failed(folder, exc)
    in_use = getattr(agent.reasoner, "in_use", None)
    if in_use is not None:
        _write_json(folder / "config.json", {**config, "model_in_use": in_use()})
    scored = {}  # a world that never started this episode has no metrics of it
    try:
        scored = {**env.metrics(), "actions": env.actions_used} if started else {}
    except Exception as exc:
        outcome = outcome if is_error(vars(outcome)) else _failed(folder, exc)
    _keep(folder / RECORDS, keep, outcome.decisions)
    metrics = {
        "episode_id": episode.episode_id, "scene_id": episode.scene_id, "kind": episode.kind,
        **scored, "decisions": outcome.decisions, "stopped": outcome.stopped,
        "ended_by": outcome.ended_by, "error": outcome.error, "error_kind": outcome.error_kind,
    }  # fmt: skip
    _write_json(folder / "metrics.json", metrics)
    return metrics


def _keep(records: Path, keep: KeepRecords, decisions: int) -> None:
    """Keep the finished episode's records (of `decisions` decisions) as `keep` says; a
    record that cannot be rewritten stays as it was, named in records/kept.json (the
    episode is still scored)."""
    if not records.is_dir():
        return
    try:
        keep_records(records, keep, decisions)
    except (OSError, ValueError) as exc:
        (records / KEPT_FILE).write_text(json.dumps({"mode": keep, "error": str(exc)}))


def world_refusal(agent: NavProbeAgent, first: Observation) -> str | None:
    """Why the agent cannot play in the world that sent `first` (its detector needs what
    the world does not send), checked before any model call; None when it can."""
    refusal = getattr(agent.detector_factory, "refusal", None)
    return refusal(first.view) if refusal is not None else None


def _failed(folder: Path, exc: Exception) -> EpisodeOutcome:
    """The outcome of an episode that raised `exc`: its world's server lost, or a crash;
    its traceback goes to error.txt, its decisions are those its trace holds."""
    (folder / "error.txt").write_text(traceback.format_exc())
    if isinstance(exc, EnvironmentConnectionError):
        return EpisodeOutcome(ended_by="error", error=str(exc), error_kind=WORLD_CONNECTION,
                              decisions=decisions_played(folder))  # fmt: skip
    return EpisodeOutcome(ended_by="crash", error=f"{type(exc).__name__}: {exc}",
                          error_kind="crash", decisions=decisions_played(folder))  # fmt: skip


def decisions_played(folder: Path) -> int:
    """The decisions the episode's trace holds (its initial step is not one)."""
    if not (folder / TRACE_FILE).is_file():
        return 0
    return sum(step.get("decision", -1) >= 0 for step in read_trace(folder))


def is_error(metrics: dict[str, Any]) -> bool:
    """True when the episode did not run to a result (a model call failed, or a crash)."""
    return metrics.get("ended_by") in ("error", "crash")


def _write_json(path: Path, value: dict[str, Any]) -> None:
    path.write_text(json.dumps(value, indent=2, default=str))


def resolved_config(agent_cfg: AgentConfig, reasoner: dict[str, Any], episode_ref: str) -> dict:
    """The run configuration saved beside the results (no secrets)."""
    from navprobe.reasoning.prompts import prompt_digest

    return {"agent": agent_cfg.model_dump(), "reasoner": reasoner, "episode": episode_ref,
            "prompts": prompt_digest()}  # fmt: skip
