"""`navprobe run`: one episode with the NavProbe agent, written to an episode folder."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from navprobe import DEFAULT_SEED
from navprobe.cli import model_options as mo
from navprobe.cli import outputs, rerun
from navprobe.cli.errors import fail, user_errors
from navprobe.cli.interrupts import interrupted_decisions, stopped
from navprobe.envs.factory import ENV_HELP, check_env_spec
from navprobe.eval.costs import PriceTable, load_prices
from navprobe.perception.factory import check_detector

console = Console(emoji=False)
ABLATION_HELP = "full | no_task_state | no_ekm | no_retrieval_no_ekm | full_graph"
INDEX_GEOMETRY = typer.Option(
    False, help="metric geometry (positions, distances, headings) in the memory index"
)


def run(
    ctx: typer.Context,
    episode: str = typer.Option(None, help="episode file, optionally FILE#EPISODE_ID"),
    config: Path = typer.Option(None, "--config", help=rerun.CONFIG_HELP),
    env: str = typer.Option("builtin", help=ENV_HELP),
    reasoner: str = typer.Option("scripted", help="scripted | openai | random"),
    model_config: str = mo.MODEL_CONFIG,
    model: str = mo.MODEL,
    base_url: str = mo.BASE_URL,
    api_key_env: str = mo.API_KEY_ENV,
    reasoning_effort: str = mo.EFFORT,
    max_tokens: int = mo.MAX_TOKENS,
    model_timeout: float = mo.MODEL_TIMEOUT,
    image_detail: str = mo.IMAGE_DETAIL,
    token_param: str = mo.TOKEN_PARAM,
    structured: str = mo.STRUCTURED,
    ablation: str = typer.Option("full", help=ABLATION_HELP),
    index_geometry: bool = INDEX_GEOMETRY,
    max_decisions: int = typer.Option(40, help="decision budget of the episode"),
    cache: str = typer.Option("off", help="model cache: off | readwrite | replay"),
    cache_path: Path = typer.Option(None, help="SQLite cache file (default OUT/cache.sqlite)"),
    out: Path = typer.Option(Path("runs/run"), help="episode folder"),
    seed: int = typer.Option(DEFAULT_SEED, help="seed of the detector noise and random baseline"),
    quiet: bool = typer.Option(False, help="no per-decision progress"),
    report: bool = typer.Option(False, help="write the episode's HTML page (OUT/report/site)"),
    prices: Path = typer.Option(None, help="YAML {model: {prompt, completion}} in USD/1M tok"),
    env_timeout: float = typer.Option(60.0, help="seconds allowed per remote operation"),
    detector: str = typer.Option("sensor", help="landmark detector: sensor | yolo-world"),
    yolo_weights: Path = typer.Option(None, help="YOLO-World weights file (--detector yolo-world)"),
    keep_records: str = outputs.KEEP_RECORDS,
    force: bool = outputs.FORCE,
) -> None:
    """Run the agent on one episode; writes trace.jsonl, config.json, metrics.json and,
    with a model, its call log (records/calls.jsonl); prints the calls, tokens and cost.

    `--config OUT/config.json` runs again what an earlier run wrote there (episode, agent,
    reasoner, cache and detector). Exits with 1 when the episode ended by error (a model
    call failed, or a crash)."""
    with user_errors():
        if config is not None:
            rerun.refuse_flags(ctx, rerun.RUN_SET_BY_FILE, config)
            setup = rerun.run_setup(config)
        else:
            overrides = mo.overrides_of(model, base_url, api_key_env, reasoning_effort,
                                        max_tokens, model_timeout, image_detail, token_param,
                                        structured)  # fmt: skip
            agent = {"index_geometry": index_geometry, "max_decisions": max_decisions}
            setup = _setup_of_flags(episode, ablation, agent, cache, cache_path, out,
                                    seed, detector, yolo_weights, reasoner, model_config,
                                    overrides)  # fmt: skip
        _check(setup, env, env_timeout)
        outputs.check_keep_records(keep_records)
        table = load_prices(prices) if prices is not None else None
    metrics = _play(setup, env, env_timeout, out, quiet, report, force, table, keep_records)
    if config is not None:
        _say_hash(config, out)
    _verdict(metrics, out)


def _setup_of_flags(episode: str | None, ablation: str, agent: dict, cache: str,
                    cache_path: Path | None, out: Path, seed: int, detector: str,
                    yolo_weights: Path | None, reasoner: str, model_config: str | None,
                    overrides: mo.ModelOverrides) -> rerun.RunSetup:  # fmt: skip
    """The run the flags describe (`agent`: AgentConfig fields set by flags); ValueError
    (one line) for a bad flag."""
    from navprobe.agent.config import ABLATIONS, AgentConfig
    from navprobe.reasoning.factory import ReasonerOptions

    if episode is None:
        raise ValueError("--episode FILE[#ID] is needed (or --config OUT/config.json)")
    if ablation not in ABLATIONS:
        raise ValueError(f"--ablation must be one of {', '.join(ABLATIONS)}, got {ablation!r}")
    if cache not in ("off", "readwrite", "replay"):
        raise ValueError(f"--cache must be off, readwrite or replay, got {cache!r}")
    backend = mo.resolve_backend(reasoner, model_config, overrides)
    opts = ReasonerOptions(name=reasoner, backend=backend, cache_mode=cache,
                           cache_path=cache_path or out / "cache.sqlite", seed=seed)  # fmt: skip
    if agent["max_decisions"] < 1:
        raise ValueError(f"--max-decisions must be >= 1, got {agent['max_decisions']}")
    config = AgentConfig(ablation=ablation, detector_seed=seed, **agent)
    return rerun.RunSetup(episode, config, opts, detector, yolo_weights)


def _check(setup: rerun.RunSetup, env: str, env_timeout: float) -> None:
    """Everything that can be checked before the output folder is touched."""
    check_env_spec(env)
    check_detector(setup.detector, setup.yolo_weights)
    if env_timeout <= 0:
        raise ValueError(f"--env-timeout must be positive, got {env_timeout}")
    mo.preflight(setup.reasoner.backend, setup.reasoner.cache_mode)


def _play(setup: rerun.RunSetup, env: str, env_timeout: float, out: Path, quiet: bool,
          report: bool, force: bool, prices: PriceTable | None,
          keep_records: str) -> dict:  # fmt: skip
    """Load the episode, claim the folder, run, and write the page on request."""
    from navprobe.cli.agent_run import WorldOptions, check_world, open_world, run_episode
    from navprobe.episodes import load_episode

    world = WorldOptions(env, env_timeout, setup.detector, setup.yolo_weights)
    with user_errors():
        spec = load_episode(setup.episode)
        check_world(spec, world)
        force = force or _replaces_interrupted(out)
        outputs.check_output(out, outputs.RUN, force)
        world_env = open_world(world, setup.agent)  # an unreachable world touches no folder
    try:
        with user_errors(), outputs.claimed(out, outputs.RUN, force):
            metrics = run_episode(spec, setup.episode, setup.reasoner, setup.agent, out,
                                  world_env, not quiet, world, prices,
                                  keep_records)  # fmt: skip
            if report:
                from navprobe.cli.report import episode_page

                console.print(f"episode page: {episode_page(out)}", highlight=False)
    except KeyboardInterrupt as exc:  # after the episode: its results are written
        stopped(exc, f"the episode's results are kept in {out}; its page was not written")
    finally:
        world_env.close()
    return metrics


def _replaces_interrupted(out: Path) -> bool:
    """True (and a note) when `out` holds an interrupted run: it is no result, a rerun
    replaces it."""
    decisions = interrupted_decisions(out)
    if decisions is None:
        return False
    console.print(f"replacing the interrupted run in {out} ({decisions} decisions)",
                  markup=False, highlight=False, soft_wrap=True)  # fmt: skip
    return True


def _say_hash(config: Path, out: Path) -> None:
    """Whether the rerun's configuration hash is the one written in `config`."""
    written, now = rerun.read_config(config), rerun.read_config(out / "config.json")
    line = rerun.hash_line(config, written, now, now["config_hash"])
    console.print(line, markup=False, highlight=False, soft_wrap=True,
                  style="yellow" if "warning" in line else "")  # fmt: skip


def _verdict(metrics: dict, out: Path) -> None:
    """Exit 1 for an episode that ended by error (naming a crash's traceback file); say
    so when it ended early otherwise."""
    from navprobe.agent.runner import is_error

    if is_error(metrics):
        where = out / "error.txt"
        note = f"; traceback in {where}" if where.is_file() else ""
        raise fail(f"the episode ended by {metrics['ended_by']}, so it is no result: "
                   f"{metrics['error']}{note}", 1)  # fmt: skip
    if metrics.get("error"):
        console.print(f"episode ended by {metrics['ended_by']}: {metrics['error']}",
                      style="yellow", highlight=False, markup=False)  # fmt: skip
