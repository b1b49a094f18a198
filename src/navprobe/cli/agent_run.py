"""Shared by `navprobe run` and `navprobe demo`: load, run, report one episode."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NoReturn

import typer
from rich.console import Console
from rich.markup import escape

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import is_error, resolved_config, run_one
from navprobe.cli.errors import RunFailed, err_console
from navprobe.cli.interrupts import EXIT_CODE, mark_interrupted, signal_of
from navprobe.cli.metric_tables import metrics_table
from navprobe.core.episode import EpisodeSpec
from navprobe.core.trace_file import TRACE_FILE, read_trace
from navprobe.envs.base import Environment
from navprobe.envs.factory import is_remote, make_environment
from navprobe.eval.costs import OFFLINE_MODELS, PriceTable, trace_costs
from navprobe.memory.records_kept import KeepRecords, read_kept
from navprobe.reasoning.call_log import CALL_LOG
from navprobe.reasoning.factory import RECORDS, ReasonerOptions, make_reasoner

console = Console(emoji=False)
METRIC_KEYS = {"vln": ("ne", "osr", "success", "spl", "ndtw", "sdtw", "path_length"),
               "objectnav": ("success", "spl", "dtg")}  # fmt: skip


@dataclass(frozen=True)
class WorldOptions:
    """Where an episode runs (`--env`, seconds allowed per remote operation) and which
    landmark detector sees it (`sensor` or `yolo-world` with its weights file)."""

    env: str = "builtin"
    env_timeout_s: float = 60.0
    detector: str = "sensor"
    yolo_weights: Path | None = None


def check_world(episode: EpisodeSpec, world: WorldOptions) -> None:
    """ValueError unless `world` can run `episode` (Habitat scenes need a remote world)."""
    if not is_remote(world.env) and not episode.scene_id.startswith("builtin/"):
        raise ValueError(
            f"scene {episode.scene_id!r} is not a built-in house; Habitat scenes are "
            "run through an environment server (--env remote://HOST:PORT)"
        )


def open_world(world: WorldOptions, cfg: AgentConfig) -> Environment:
    """The `--env` world, connected now (before any output folder is touched): an
    unreachable server or a wrong token raises here. Close it with `.close()`."""
    return make_environment(world.env, max_actions=cfg.max_actions, timeout_s=world.env_timeout_s)


def run_episode(episode: EpisodeSpec, ref: str, opts: ReasonerOptions, cfg: AgentConfig,
                out: Path, env: Environment, verbose: bool = True,
                world: WorldOptions | None = None,
                prices: PriceTable | None = None,
                keep: KeepRecords = "compact") -> dict:  # fmt: skip
    """Run the agent on an episode in `env` (opened by `open_world(world)`); print a
    summary (with the models' calls, tokens and their cost by `prices`); the metrics
    dict. The detector's noise is seeded by `cfg.detector_seed`; the episode's records
    are kept as `keep` says (`memory.records_kept`)."""
    world = world or WorldOptions()
    from navprobe.perception.factory import detector_factory

    reasoner = make_reasoner(opts, out)
    detectors = detector_factory(world.detector, cfg.detector_threshold, cfg.detector_seed,
                                 world.yolo_weights)  # fmt: skip
    agent = NavProbeAgent(reasoner, cfg, detector_factory=detectors,
                          progress=_progress if verbose else None)  # fmt: skip
    console.print(f"[bold]{episode.kind}[/] {episode.scene_id} #{episode.episode_id}: "
                  f"{escape(episode.task_goal())}", highlight=False)  # fmt: skip
    if verbose:
        _progress_header()
    config = {**resolved_config(cfg, opts.model_dump(mode="json"), ref),
              "detector": _detector_config(world)}  # fmt: skip
    hashed = {**config, "reasoner": opts.results_settings()}  # not the endpoint or the cache
    try:
        metrics = _scored(env, episode, agent, out, config, hashed, keep)
    except KeyboardInterrupt as exc:
        _interrupted(episode, out, signal_of(exc))
    route = _save_route(env, episode, out)
    _summary(metrics, episode.kind, out, route, prices)
    return metrics


def _scored(env, episode: EpisodeSpec, agent: NavProbeAgent, out: Path, config: dict,
            hashed: dict, keep: KeepRecords) -> dict:  # fmt: skip
    """`run_one`'s metrics; RunFailed naming OUT/error.txt when the episode could not be
    recorded at all."""
    try:
        return run_one(env, episode, agent, out, config, hashed, keep)
    except Exception as e:
        where = out / "error.txt"
        note = f"; traceback in {where}" if where.is_file() else ""
        raise RunFailed(f"the episode could not be run: {e}{note}") from e


def _interrupted(episode: EpisodeSpec, out: Path, by: str) -> NoReturn:
    """Mark the episode in `out` interrupted (by signal `by`), say what was kept, exit
    `EXIT_CODE`."""
    metrics = mark_interrupted(out, episode, by)
    kept = ", ".join(n for n in (TRACE_FILE, RECORDS, "config.json") if (out / n).exists())
    err_console.print(f"{metrics['error']}; kept {kept} in {out} (metrics.json says "
                      "interrupted); the same command replaces it", markup=False,
                      soft_wrap=True)  # fmt: skip
    raise typer.Exit(EXIT_CODE)


PROGRESS_COLUMNS = "{:>10}  {:<5} {:<13}{:<24}{:>7}{:>6}{:>8}"  # 76 characters wide
PROGRESS_HEADER = ("decision", "place", "action", "outcome", "rounds", "calls", "actions")


def _progress_header() -> None:
    """The heading of the decision lines (rounds: retrieval rounds; calls: model calls)."""
    console.print(PROGRESS_COLUMNS.format(*PROGRESS_HEADER), style="dim", markup=False)


def _progress(step: dict) -> None:
    """One decision in one line of at most 80 columns; an error in full on the next."""
    act = step.get("action", {})
    outcome = act.get("outcome", {})
    fields = (step["decision"], step.get("node") or "-", act.get("type", "-"),
              _outcome_text(outcome), len(step.get("retrieval_rounds", [])),
              len(step.get("model_calls", [])), step.get("actions_used", "-"))  # fmt: skip
    console.print(PROGRESS_COLUMNS.format(*fields), markup=False, highlight=False)
    if outcome.get("error"):
        console.print(f"{'':12}{outcome['error']}", style="yellow", markup=False, highlight=False)


def _outcome_text(outcome: dict) -> str:
    """The outcome in at most 23 characters (an error is printed on a line of its own)."""
    if "label" in outcome:
        reached = "reached" if outcome.get("reached") else "not reached"
        return f"waypoint {outcome['label']} {reached}"
    if "terminal" in outcome:
        return f"terminal: {outcome['terminal']}"
    if "terminal_check" in outcome:  # a Stop that stays: judged at the next decision
        return "stay, check next"
    if "planning_viewpoint" in outcome:
        return f"plan from {outcome['planning_viewpoint']}"
    return "error" if outcome.get("error") else ""


def _save_route(env, episode: EpisodeSpec, out: Path) -> Path | None:
    if not hasattr(env, "sim"):  # the house plan stays with the remote world
        console.print("route picture skipped: the environment is remote")
        return None
    from navprobe.cli.oracle import route_picture

    route_picture(env.sim, episode, env.trajectory, out / "route.png")
    return out / "route.png"


def _detector_config(world: WorldOptions) -> dict:
    weights = str(world.yolo_weights) if world.yolo_weights else None
    return {"name": world.detector, "weights": weights}


def _summary(metrics: dict, kind: str, out: Path, route: Path | None,
             prices: PriceTable | None = None) -> None:  # fmt: skip
    """The metrics table; a world without an evaluator (a robot) shows "-" for them, and
    an episode that ended by error shows none (its figures are no result). Then what the
    model calls were, and the files."""
    calls = out / RECORDS / CALL_LOG
    files = {"trace": out / TRACE_FILE, "metrics": out / "metrics.json",
             "calls": calls if calls.is_file() else None}  # fmt: skip
    if is_error(metrics):
        ended = f"the episode ended by {metrics['ended_by']}"
        console.print(f"no metrics: {ended} after {metrics.get('decisions')} decisions",
                      highlight=False, markup=False)  # fmt: skip
        _model_use(out, prices)
        _files(files)
        return
    heading = (f"ended by {metrics.get('ended_by')} after {metrics.get('decisions')} decisions, "
               f"{metrics.get('actions')} actions")  # fmt: skip
    console.print(metrics_table(heading, metrics, METRIC_KEYS[kind]))
    _model_use(out, prices)
    _records_kept(out, metrics.get("decisions") or 0)
    _files({**files, "route": route, "images": out / RECORDS})


def _model_use(out: Path, prices: PriceTable | None) -> None:
    """The model of each role, the calls and tokens (counted as `eval` counts them) and
    their cost, or why it is unknown."""
    steps = read_trace(out) if (out / TRACE_FILE).is_file() else []
    costs, by_model = trace_costs(steps, prices), _roles_by_model(steps)
    hits, failed = (sum(r[k] for r in costs["by_role"].values()) for k in ("cache_hits", "errors"))
    lines = {
        "model": _models(by_model),
        "calls": f"{costs['calls']} ({hits} cache hits, {failed} failed attempts), tokens "
                 f"{costs['prompt_tokens']:,} prompt + {costs['completion_tokens']:,} completion",
        "cost": _cost(costs, by_model, prices),
    }  # fmt: skip
    for name, text in lines.items():
        console.print(f"{name:8} {text}", markup=False, highlight=False, soft_wrap=True)


def _roles_by_model(steps: list[dict]) -> dict[str, list[str]]:
    """The roles each model (or offline reasoner) answered, in the order first called."""
    out: dict[str, list[str]] = {}
    for role, model in {c["role"]: c["model"] for s in steps for c in s["model_calls"]}.items():
        out.setdefault(model, []).append(role)
    return out


def _models(by_model: dict[str, list[str]]) -> str:
    if len(by_model) == 1:
        return f"{next(iter(by_model))} (every role)"
    return "; ".join(f"{m}: {', '.join(roles)}" for m, roles in by_model.items()) or "none"


def _cost(costs: dict, by_model: dict[str, list[str]], prices: PriceTable | None) -> str:
    """The episode's price in USD, or why it is unknown."""
    paid = [m for m in by_model if m not in OFFLINE_MODELS]
    if not paid:
        return "none (no model was called)"
    if costs["price_usd"] is not None:
        return f"{costs['price_usd']:.4f} USD"
    if prices is None:
        return "price unknown (no price table: pass --prices FILE)"
    missing = [m for m in paid if m not in prices]
    if missing:
        return f"price unknown ({', '.join(missing)} not in the price table)"
    return "price unknown (the server reported no token usage)"


def _records_kept(out: Path, decisions: int) -> None:
    """What the episode's records were reduced to (records/kept.json), per decision."""
    kept = read_kept(out / RECORDS)
    if kept is None:
        return
    if kept.get("error"):
        text = f"kept as written: {kept['error']}"
    elif kept["mode"] == "all":
        text = f"kept as written, {kept['bytes_after'] / 1e6:.1f} MB"
    else:
        per = f", {kept['bytes_after'] / 1e3 / decisions:.0f} kB per decision" if decisions else ""
        text = (f"compacted {kept['bytes_before'] / 1e6:.1f} -> {kept['bytes_after'] / 1e6:.1f} MB"
                f"{per} (--keep-records all keeps them as written)")  # fmt: skip
    console.print(f"{'records':8} {text}", markup=False, highlight=False, soft_wrap=True)


def _files(files: dict[str, Path | None]) -> None:
    """One line per file written (name, then path), so that no path wraps mid-way."""
    for name, path in files.items():
        if path is not None:
            console.print(f"  {name:8} {path}", markup=False, highlight=False, soft_wrap=True)
