"""One evaluation job: an episode, a run index and a configuration, played to a result row.

`run_job` is what every executor calls, in a worker process or a Ray worker: it builds
the agent and the environment (the environment is kept for the worker's next job),
plays the episode into its folder, and returns the result row that the runner appends
to `results.jsonl`. It never raises: anything that goes wrong outside the agent (a scene
that cannot be loaded, a broken environment) becomes a row with `status: "error"`.
"""

from __future__ import annotations

import hashlib
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navprobe.agent.config import AgentConfig
from navprobe.agent.runner import WORLD_CONNECTION, is_error
from navprobe.core.camera import CameraConfig
from navprobe.core.episode import EpisodeSpec
from navprobe.core.trace_file import TRACE_FILE, read_trace
from navprobe.envs.remote import EnvironmentConnectionError
from navprobe.episodes.formats import episode_key, scene_name
from navprobe.eval.costs import ModelPrice, trace_costs
from navprobe.eval.env_slots import claim, split_env_spec
from navprobe.provenance import code_digest
from navprobe.reasoning.factory import ReasonerOptions

VLN_METRICS = ("ne", "osr", "success", "spl", "ndtw", "sdtw", "path_length")
OBJECTNAV_METRICS = ("success", "spl", "dtg")


@dataclass(frozen=True)
class RunSettings:
    """What every job of one `navprobe eval` configuration shares (picklable)."""

    config_hash: str  # of `resolved`
    resolved: dict[str, Any]  # the configuration saved as configs/<hash>.json
    dataset: str
    benchmark: str
    agent: AgentConfig
    reasoner: ReasonerOptions
    camera: CameraConfig
    seed: int
    out: str  # the evaluation folder, absolute
    prices: dict[str, ModelPrice] | None = None
    env: str = "builtin"  # or remote addresses, comma-separated: one server per worker
    env_timeout_s: float = 60.0  # per remote operation
    detector: str = "sensor"  # or "yolo-world"
    yolo_weights: str | None = None
    keep_records: str = "compact"  # what each episode keeps of its records (records_kept)


@dataclass(frozen=True)
class EpisodeJob:
    """One episode of one run."""

    settings: RunSettings
    episode: EpisodeSpec
    run: int

    @property
    def key(self) -> tuple[str, int, str, str]:
        """What identifies the job in `results.jsonl` (see `result_log.row_key`)."""
        s = self.settings
        return (s.config_hash, self.run, s.benchmark, episode_key(self.episode))

    @property
    def folder(self) -> str:
        """The episode folder, relative to the evaluation folder."""
        ep = self.episode
        name = f"{_safe(scene_name(ep.scene_id))}__{_safe(ep.episode_id)}"
        s = self.settings
        return f"{config_folder(s.benchmark, s.config_hash)}/run{self.run}/{name}"

    @property
    def seed(self) -> int:
        """Seed of this episode in this run: the same on every executor and every restart."""
        text = f"{self.settings.seed}/{self.run}/{episode_key(self.episode)}"
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little")


def config_folder(benchmark: str, config_hash: str) -> str:
    """The folder of one configuration's episodes, relative to the evaluation folder."""
    return f"episodes/{_safe(benchmark)}/{config_hash}"


def _safe(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


_ENVS: dict[tuple[str, CameraConfig], Any] = {}  # this worker's environments, kept


def _environment(s: RunSettings, max_actions: int):
    """This worker's environment for `s` (a remote one on the server this worker claimed)."""
    from navprobe.envs.factory import make_environment

    key = (s.env, s.camera)
    if key not in _ENVS:
        spec = s.env if s.env == "builtin" else claim(split_env_spec(s.env), Path(s.out))
        _ENVS[key] = make_environment(spec, s.camera, max_actions, s.env_timeout_s)
    env = _ENVS[key]
    env.max_actions = max_actions
    return env


def run_job(job: EpisodeJob) -> dict[str, Any]:
    """Play `job` and return its result row (never raises); a remote world's row names
    the server that played it (`world`)."""
    start = time.perf_counter()
    folder = Path(job.settings.out) / job.folder
    try:
        metrics, costs = _play(job, folder)
    except Exception as exc:  # the batch goes on; the error is the row
        tb = traceback.format_exc(limit=8)
        where = folder / "error.txt"  # the agent's own traceback, when it crashed first
        note = f"; traceback in {where}" if where.is_file() else ""
        if isinstance(exc, EnvironmentConnectionError):  # it names the server and the op
            kind, error = WORLD_CONNECTION, str(exc)
        else:
            kind, error = "crash", f"{type(exc).__name__}: {exc}{note}"
        row = error_row(job, error, time.perf_counter() - start, tb, kind)
        return {**row, **_world(job.settings)}
    wall_s = time.perf_counter() - start
    if is_error(metrics):  # a failed model call, a lost world or a crash: never a result
        kind = metrics.get("error_kind") or "crash"
        row = error_row(job, metrics.get("error") or metrics["ended_by"], wall_s, kind=kind)
        row |= {"ended_by": metrics["ended_by"], "decisions": metrics["decisions"]}
        return {**row, "costs": costs, **_world(job.settings)}
    return {**_identity(job), "status": "done", **metrics, "costs": costs,
            **_world(job.settings), **_finish(wall_s)}  # fmt: skip


def error_row(job: EpisodeJob, error: str, wall_s: float = 0.0, tb: str = "",
              kind: str = "crash") -> dict[str, Any]:  # fmt: skip
    """The result row of a job that could not be evaluated; `error_kind` is "model",
    "model_connection" (the model could not be reached), WORLD_CONNECTION (nor the
    world's server), UNSUPPORTED_WORLD or "crash"."""
    return {**_identity(job), "status": "error", "error": error, "error_kind": kind,
            "traceback": tb, **_finish(wall_s)}  # fmt: skip


def _world(s: RunSettings) -> dict[str, str]:
    """`{"world": address}`: the environment server this worker plays on ({} built in)."""
    if s.env == "builtin":
        return {}
    try:
        return {"world": claim(split_env_spec(s.env), Path(s.out))}
    except RuntimeError:  # every server taken: the row's error says so
        return {}


def _finish(wall_s: float) -> dict[str, Any]:
    return {"wall_s": round(wall_s, 3), "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z")}


def _identity(job: EpisodeJob) -> dict[str, Any]:
    s, ep = job.settings, job.episode
    return {
        "config_hash": s.config_hash, "run": job.run, "ablation": s.agent.ablation,
        "reasoner": s.reasoner.name,
        "model": s.reasoner.model if s.reasoner.name == "openai" else None,
        "dataset": s.dataset, "benchmark": s.benchmark, "kind": ep.kind,
        "episode_key": episode_key(ep), "episode_id": ep.episode_id, "scene_id": ep.scene_id,
        "seed": job.seed, "folder": job.folder, "code": code_digest(),
    }  # fmt: skip


SUPERSEDED = ".superseded-"  # an episode folder a new run of its episode replaced


def set_aside(folder: Path) -> Path:
    """Move an episode folder that a new run of its episode replaces (a run killed with
    it in flight, an error run again by `--retry-errors`, an episode whose row
    `--skip-corrupt` set aside) to the first free `<name>.superseded-<k>` beside it,
    k = 1, 2, ...; nothing of it is lost. The new path."""
    k = 1
    while (aside := folder.with_name(f"{folder.name}{SUPERSEDED}{k}")).exists():
        k += 1
    folder.rename(aside)
    return aside


def _play(job: EpisodeJob, folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    from navprobe.agent.loop import NavProbeAgent
    from navprobe.agent.runner import run_one
    from navprobe.perception.factory import detector_factory
    from navprobe.reasoning.factory import make_reasoner

    s = job.settings
    if folder.exists():  # an earlier run of this episode: killed in flight, retried, or corrupt
        set_aside(folder)
    cfg = s.agent.model_copy(update={"detector_seed": job.seed})
    opts = s.reasoner.model_copy(update={"seed": job.seed})
    weights = Path(s.yolo_weights) if s.yolo_weights else None
    detectors = detector_factory(s.detector, cfg.detector_threshold, job.seed, weights)
    reasoner = make_reasoner(opts, folder)
    agent = NavProbeAgent(reasoner, cfg, detector_factory=detectors)
    env = _environment(s, cfg.max_actions)
    try:
        metrics = run_one(env, job.episode, agent, folder, s.resolved, keep=s.keep_records)
    finally:  # a worker plays many episodes: release each one's HTTP client and cache
        if hasattr(reasoner, "close"):
            reasoner.close()
    for key in ("episode_id", "scene_id", "kind"):  # already in the row's identity
        metrics.pop(key, None)
    started = (folder / TRACE_FILE).is_file()  # no trace: the world failed before decision 0
    return metrics, trace_costs(read_trace(folder) if started else [], s.prices)
