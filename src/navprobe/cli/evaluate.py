"""`navprobe eval`: a dataset x runs x ablations, resumable, in parallel, with progress."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from navprobe import DEFAULT_SEED
from navprobe.cli import model_options as mo
from navprobe.cli import outputs, rerun
from navprobe.cli.errors import fail, user_errors
from navprobe.cli.run import ABLATION_HELP, INDEX_GEOMETRY

console = Console(stderr=True, soft_wrap=True, emoji=False)
CONFIG = typer.Option(None, "--config", help="evaluate the configuration written in an "
                      "evaluation's configs/<hash>.json (see README: Rerunning)")  # fmt: skip
FORCE = typer.Option(False, "--force", help="start the folder anew: replace what navprobe "
                     "wrote there (files it did not write stay)")  # fmt: skip


def evaluate(
    ctx: typer.Context,
    dataset: str = typer.Option(..., help="episode file or folder, or builtin:KIND[:COUNT[:SEED]]"),
    episodes: Path = typer.Option(None, help="episode list: JSON array of {id, scene_id}"),
    list_numbering: str = typer.Option(
        "file",
        help="ids of --episodes: file (index in the episode file) | global (the "
        "published HM3D-v2 list: one counter over the content files sorted by scene)",
    ),
    languages: str = typer.Option(None, help="RxR languages, comma-separated (e.g. en-US,en-IN)"),
    limit: int = typer.Option(None, help="only the first N selected episodes"),
    runs: int = typer.Option(3, help="independent runs per episode"),
    workers: int = typer.Option(1, help="episodes in flight at once"),
    executor: str = typer.Option("local", help="local | ray"),
    ray_address: str = typer.Option(None, help="Ray HOST:PORT or auto (default: local)"),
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
    max_connection_failures: int = typer.Option(
        5,
        help="stop after this many episodes in a row that cannot reach the model, or one "
        "environment server (0: never)",
    ),
    ablation: str = typer.Option("full", help=f"comma-separated: {ABLATION_HELP}"),
    cache: str = typer.Option("off", help="model cache: off | readwrite | replay"),
    cache_path: Path = typer.Option(None, help="SQLite cache file (default OUT/cache.sqlite)"),
    prices: Path = typer.Option(None, help="YAML {model: {prompt, completion}} in USD/1M tok"),
    max_decisions: int = typer.Option(40, help="decision budget per episode"),
    max_actions: int = typer.Option(500, help="action budget per episode"),
    index_geometry: bool = typer.Option(False, "--index-geometry", help=INDEX_GEOMETRY.help),
    resolution: str = typer.Option("960x540", help="camera WIDTHxHEIGHT"),
    seed: int = typer.Option(DEFAULT_SEED, help="base seed (detector noise, random baseline)"),
    env: str = typer.Option("builtin", help="builtin, or remote://HOST:PORT,... (one per worker)"),
    env_timeout: float = typer.Option(60.0, help="seconds allowed per remote operation"),
    detector: str = typer.Option("sensor", help="landmark detector: sensor | yolo-world"),
    yolo_weights: Path = typer.Option(None, help="YOLO-World weights file (--detector yolo-world)"),
    retry_errors: bool = typer.Option(
        False, "--retry-errors", help="run again the episodes recorded as errors"
    ),
    skip_corrupt: bool = typer.Option(
        False,
        "--skip-corrupt",
        help="move corrupt lines of results.jsonl to results.corrupt.jsonl and run "
        "their episodes again",
    ),
    allow_code_change: bool = typer.Option(
        False,
        "--allow-code-change",
        help="resume a folder whose rows another version of navprobe wrote (mixes them)",
    ),
    out: Path = typer.Option(Path("runs/eval"), help="evaluation folder (results are appended)"),
    keep_records: str = outputs.KEEP_RECORDS,
    force: bool = FORCE,
    config: Path = CONFIG,
) -> None:
    """Evaluate the agent on a dataset; rerun the same command to resume.

    With `--config DIR/configs/<hash>.json` the configuration (agent, reasoner and its
    roles, camera, seed, detector) is the file's; the dataset, runs, workers, world
    address, model endpoint and cache come from the flags."""
    with user_errors():  # first, so that a second evaluation on the folder stops at once
        outputs.check_output(out, outputs.EVAL, force)
    from navprobe.eval.plan import EvalRequest, prepare
    from navprobe.eval.result_log import screen

    with user_errors():
        outputs.check_keep_records(keep_records)
    if max_connection_failures < 0:
        raise fail(f"--max-connection-failures must be >= 0, got {max_connection_failures}")
    with user_errors():
        overrides = mo.overrides_of(model, base_url, api_key_env, reasoning_effort, max_tokens,
                                    model_timeout, image_detail, token_param,
                                    structured)  # fmt: skip
        if config is None:
            chosen = dict(reasoner=reasoner, backend=mo.resolve_backend(reasoner, model_config,
                          overrides), ablation=ablation, max_decisions=max_decisions,
                          max_actions=max_actions,
                          index_geometry=index_geometry,
                          resolution=resolution, seed=seed, detector=detector,
                          yolo_weights=yolo_weights)  # fmt: skip
        else:
            rerun.refuse_flags(ctx, rerun.EVAL_SET_BY_FILE, config)
            chosen = _configuration_of(config, overrides, env)
    request = EvalRequest(
        dataset=dataset, episodes=episodes, list_numbering=list_numbering, languages=languages,
        limit=limit, runs=runs, workers=workers, executor=executor, ray_address=ray_address,
        cache=cache, cache_path=cache_path or out / "cache.sqlite", prices=prices, out=out,
        env=env, env_timeout_s=env_timeout, keep_records=keep_records, **chosen,
    )  # fmt: skip
    with user_errors():
        plan = prepare(request)
    if config is not None:
        _say_hash(config, plan.settings[0])
    try:
        with user_errors():
            mo.preflight(request.backend, cache)
            _check_worlds(env, env_timeout)
        with user_errors(), outputs.claimed(out, outputs.EVAL, force):
            for warning in screen(out, skip_corrupt):
                console.print(f"warning: {warning}", style="yellow", markup=False, highlight=False)
            _run(plan, runs, out, retry_errors, max_connection_failures, allow_code_change)
    finally:
        plan.executor.close()


def _check_worlds(spec: str, timeout_s: float) -> None:
    """Connect to every environment server of `--env` once before anything runs: an
    unreachable server or a wrong token is one line here, not an error row per episode."""
    from navprobe.envs.factory import is_remote, make_environment
    from navprobe.eval.env_slots import split_env_spec

    for address in split_env_spec(spec):
        if is_remote(address):
            make_environment(address, timeout_s=timeout_s).close()


def _configuration_of(config: Path, overrides, env: str) -> dict:
    """The EvalRequest fields `config` sets; the endpoint flags fill in what it leaves out."""
    endpoint = {"base_url": overrides.base_url, "api_key_env": overrides.api_key_env,
                "token_param": overrides.token_param, "timeout_s": overrides.timeout_s}  # fmt: skip
    setup = rerun.eval_setup(config, endpoint)
    if (setup.camera is None) != (env != "builtin"):
        world = "a remote world: pass --env remote://HOST:PORT" if setup.camera is None else \
            "the built-in world: leave --env out"  # fmt: skip
        raise ValueError(f"--config {config} was written for {world}")
    return dict(reasoner=setup.reasoner, backend=setup.backend, agent=setup.agent,
                camera=setup.camera, seed=setup.seed, detector=setup.detector,
                yolo_weights=setup.yolo_weights)  # fmt: skip


def _say_hash(config: Path, settings) -> None:
    """Whether the configuration hash came out as written in `config`."""
    written = rerun.read_config(config)
    line = rerun.hash_line(config, written, settings.resolved, settings.config_hash)
    console.print(line, markup=False, highlight=False)


def _run(plan, runs: int, out: Path, retry_errors: bool, max_connection_failures: int,
         allow_code_change: bool) -> None:  # fmt: skip
    from navprobe.eval.runner import ending_line
    from navprobe.eval.runner import evaluate as run_evaluation

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
               TextColumn("{task.fields[tally]}"))  # fmt: skip
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task("episodes", total=None, tally="")

        def on_start(n: int, tally) -> None:
            bar.update(task, total=n, tally=tally.text())
            if tally.done or tally.errors:
                bar.console.print(f"resuming: {tally.done + tally.errors} episodes already in "
                                  f"{out / 'results.jsonl'}", highlight=False)  # fmt: skip

        def on_row(row: dict, tally) -> None:
            bar.update(task, advance=1, tally=tally.text())
            if row["status"] != "done":
                bar.console.print(f"{row['episode_key']} run {row['run']}: {row['error']}",
                                  style="yellow", markup=False, highlight=False)  # fmt: skip
            elif not console.is_terminal:  # a log file: one plain line per episode
                t = bar.tasks[0]
                eta = f"{t.time_remaining:.0f} s" if t.time_remaining is not None else "-"
                bar.console.print(f"[{int(t.completed)}/{int(t.total or 0)}] "
                                  f"{row['episode_key']} run {row['run']} {row['ablation']}: "
                                  f"success {row.get('success')}, ETA {eta}; {tally.text()}",
                                  markup=False, highlight=False)  # fmt: skip

        try:
            outcome = run_evaluation(plan.settings, plan.episodes, runs, out, plan.executor,
                                     retry_errors=retry_errors, on_start=on_start,
                                     on_row=on_row,
                                     max_connection_failures=max_connection_failures,
                                     allow_code_change=allow_code_change)  # fmt: skip
        except KeyboardInterrupt:
            raise fail("interrupted; finished episodes are saved, rerun the command to resume",
                       130) from None  # fmt: skip
    done = f"{len(outcome.written)} episodes run, {outcome.skipped} already done"
    console.print(f"{done}: {outcome.tally.text()}; tables: navprobe report {out}",
                  highlight=False)  # fmt: skip
    ending = ending_line(outcome)
    if ending:  # any episode ended by error, or the evaluation stopped early
        raise fail(ending, 1)
