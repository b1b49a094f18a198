"""The evaluation loop: every episode x run x configuration, resumable, one row per episode.

An evaluation folder holds `results.jsonl` (see `result_log`), `configs/<hash>.json`
(each configuration's resolved settings; the hash names it) and
`episodes/<hash>/run<r>/<scene>__<id>/` (each episode's trace, records and metrics).
A restarted evaluation skips every (configuration, run, episode) already in
`results.jsonl`, so running the same command again finishes what a kill left undone.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navprobe.agent.config import AgentConfig
from navprobe.agent.runner import UNSUPPORTED_WORLD, WORLD_CONNECTION, config_hash
from navprobe.core.camera import CameraConfig
from navprobe.core.episode import EpisodeSpec
from navprobe.eval.costs import ModelPrice
from navprobe.eval.executors import Executor
from navprobe.eval.jobs import EpisodeJob, RunSettings
from navprobe.eval.planned import write_plans
from navprobe.eval.result_log import ResultLog, row_key
from navprobe.eval.results import dedup
from navprobe.provenance import code_digest
from navprobe.reasoning.factory import ReasonerOptions


def make_settings(
    *, dataset: str, benchmark: str, agent: AgentConfig, reasoner: ReasonerOptions,
    camera: CameraConfig, seed: int, out: Path, prices: dict[str, ModelPrice] | None = None,
    env: str = "builtin", env_timeout_s: float = 60.0, detector: str = "sensor",
    yolo_weights: Path | None = None, keep_records: str = "compact",
) -> RunSettings:  # fmt: skip
    """One configuration's settings; its hash covers everything that changes results.

    For a remote world the hash records "remote" (not the addresses, so that a restart
    on other ports resumes) and no camera (the server's camera is fixed at its start).
    What the episode folders keep of their records (`keep_records`) is not hashed.
    """
    from navprobe.reasoning.prompts import prompt_digest

    kept = reasoner.results_settings()  # endpoint, key and cache do not change results
    remote, weights = env != "builtin", str(yolo_weights) if yolo_weights else None
    resolved = {"agent": agent.model_dump(mode="json"), "reasoner": kept,
                "env": "remote" if remote else "builtin",
                "camera": None if remote else dataclasses.asdict(camera), "seed": seed,
                "prompts": prompt_digest(),
                "detector": {"name": detector, "weights": weights}}  # fmt: skip
    return RunSettings(
        config_hash=config_hash(resolved), resolved=resolved, dataset=dataset,
        benchmark=benchmark, agent=agent, reasoner=reasoner, camera=camera, seed=seed,
        out=str(Path(out).resolve()), prices=prices, env=env, env_timeout_s=env_timeout_s,
        detector=detector, yolo_weights=weights, keep_records=keep_records,
    )  # fmt: skip


@dataclass
class Tally:
    """Running totals over result rows, for the progress line and the summary."""

    done: int = 0
    successes: int = 0
    errors: int = 0
    error_kinds: Counter[str] = field(default_factory=Counter)
    tokens: int = 0
    price_usd: float | None = 0.0
    priced: bool = True

    def add(self, row: dict[str, Any]) -> None:
        if row.get("status") != "done":
            self.errors += 1
            self.error_kinds[str(row.get("error_kind") or "crash")] += 1
            return
        self.done += 1
        self.successes += bool(row.get("success"))
        costs = row.get("costs") or {}
        self.tokens += costs.get("prompt_tokens", 0) + costs.get("completion_tokens", 0)
        price = costs.get("price_usd")
        if price is None:
            self.priced = False
        elif self.price_usd is not None:
            self.price_usd += price

    def text(self) -> str:
        parts = [f"SR {self.successes / self.done:.2f} ({self.successes}/{self.done})"
                 if self.done else "SR -", f"{self.errors} errors"]  # fmt: skip
        if self.tokens:
            parts.append(_tokens(self.tokens))
        if self.priced and self.price_usd is not None and self.tokens:
            parts.append(f"${self.price_usd:.2f}")
        return " · ".join(parts)

    def kinds_text(self) -> str:
        """`2 world_connection, 1 crash`: the error rows per kind, most first."""
        return ", ".join(f"{n} {kind}" for kind, n in self.error_kinds.most_common())


def _tokens(n: int) -> str:
    return f"{n / 1e6:.2f}M tok" if n >= 1e6 else f"{n / 1e3:.1f}k tok"


@dataclass
class EvalOutcome:
    """What an `evaluate` call did: rows written now, rows found done, and the totals."""

    written: list[dict[str, Any]] = field(default_factory=list)
    skipped: int = 0
    tally: Tally = field(default_factory=Tally)
    planned: int = 0  # jobs in the plan: rows found done + jobs run now + jobs left
    aborted: str | None = None  # why the evaluation stopped before the last job
    abort_kind: str | None = None  # the error_kind that stopped it


class CodeChanged(ValueError):
    """The folder holds rows, to be resumed, that another version of the code wrote."""


def refuse_other_code(out: Path, rows: Sequence[dict[str, Any]]) -> None:
    """Raise `CodeChanged` when any of `rows` was written by code other than this one."""
    here = code_digest()
    other = [r for r in rows if r.get("code") != here]
    if not other:
        return
    names = sorted({str(r.get("code") or "unrecorded") for r in other})
    raise CodeChanged(
        f"{out}: {len(other)} of the {len(rows)} rows to resume were written by other code "
        f"({', '.join(names)}; this code is {code_digest()}). Resuming would put episodes of "
        "two versions in one table: pass a new --out, or --allow-code-change to mix them."
    )


def plan_jobs(
    settings: Sequence[RunSettings], episodes: Sequence[EpisodeSpec], runs: int,
    done: set[tuple[str, int, str]],
) -> list[EpisodeJob]:  # fmt: skip
    """Jobs not yet done: run-major, so early results cover every configuration."""
    jobs = [EpisodeJob(s, ep, r) for r in range(runs) for s in settings for ep in episodes]
    return [j for j in jobs if j.key not in done]


def write_configs(out: Path, settings: Iterable[RunSettings]) -> None:
    """`configs/<hash>.json` for each configuration (written once, atomically)."""
    folder = out / "configs"
    folder.mkdir(parents=True, exist_ok=True)
    for s in settings:
        path = folder / f"{s.config_hash}.json"
        if not path.exists():
            _atomic_write(path, json.dumps({**s.resolved, "config_hash": s.config_hash}, indent=2))


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write(text)
    os.replace(tmp, path)


ProgressHook = Callable[[dict[str, Any], Tally], None]


def evaluate(
    settings: Sequence[RunSettings], episodes: Sequence[EpisodeSpec], runs: int, out: Path,
    executor: Executor, *, retry_errors: bool = False,
    on_start: Callable[[int, Tally], None] | None = None, on_row: ProgressHook | None = None,
    max_connection_failures: int = 5, allow_code_change: bool = False,
) -> EvalOutcome:  # fmt: skip
    """Run what is not yet in `out/results.jsonl` and append each row as it finishes.

    Rows to resume that other code wrote (`provenance.code_digest`) raise `CodeChanged`
    unless `allow_code_change`: one table must not mix two versions of the agent unknowingly.
    After `max_connection_failures` episodes in a row that could not reach the model, or
    the same environment server (0: never), the evaluation stops (`EvalOutcome.aborted`
    says why): no new episode starts, the rows of those in flight and of every finished
    one stay, and a rerun with `--retry-errors` continues once the model or server is back.
    Each configuration's plan (runs, episodes) is written for `report` (see `planned`).
    """
    if runs < 1:
        raise ValueError(f"--runs must be at least 1, got {runs}")
    log = ResultLog(out)
    try:
        write_configs(out, settings)
        write_plans(out, settings, episodes, runs)
        every = plan_jobs(settings, episodes, runs, done=set())
        wanted = {j.key for j in every}
        kept = [r for r in dedup(log.rows()) if row_key(r) in wanted]
        kept = [r for r in kept if r["status"] == "done" or not retry_errors]
        if not allow_code_change:
            refuse_other_code(out, kept)
        outcome = EvalOutcome(skipped=len(kept), planned=len(every))
        for row in kept:
            outcome.tally.add(row)
        done = {row_key(r) for r in kept}
        jobs = [j for j in every if j.key not in done]
        if on_start:
            on_start(len(jobs), outcome.tally)
        streaks: Counter[str] = Counter()
        for row in executor.results(jobs, halted=lambda: outcome.aborted is not None):
            log.append(row)
            outcome.written.append(row)
            outcome.tally.add(row)
            if on_row:
                on_row(row, outcome.tally)
            if outcome.aborted is None:
                outcome.aborted = _why_stop(row, streaks, max_connection_failures)
                outcome.abort_kind = row["error_kind"] if outcome.aborted else None
        return outcome
    finally:
        log.close()


def _why_stop(row: dict[str, Any], streaks: Counter[str], limit: int) -> str | None:
    """Why `row` stops the evaluation, or None. `streaks` counts the episodes in a row
    that could not reach the model ("model") and, per address, each environment server."""
    kind = row.get("error_kind")
    if kind == UNSUPPORTED_WORLD:  # every episode would be refused
        return str(row["error"])
    streaks["model"] = streaks["model"] + 1 if kind == "model_connection" else 0
    world = row.get("world", "the world")  # the server this row's worker played on
    streaks[world] = streaks[world] + 1 if kind == WORLD_CONNECTION else 0
    counted = streaks["model"] if kind == "model_connection" else streaks[world]
    if not limit or kind not in ("model_connection", WORLD_CONNECTION) or counted < limit:
        return None
    what = "the model" if kind == "model_connection" else f"the environment server {world}"
    last = str(row["error"]).removeprefix(f"environment server {world}: ")
    return f"{counted} episodes in a row could not reach {what} (last: {last})"


def ending_line(outcome: EvalOutcome) -> str | None:
    """The one line `eval` ends with, exiting 1, when an episode of the evaluation ended
    by error or it stopped early: how many, which kinds, and how to go on; else None."""
    t = outcome.tally
    if not t.errors and not outcome.aborted:
        return None
    left = outcome.planned - t.done - t.errors
    counts = f"{t.errors} of {outcome.planned} ({t.kinds_text()})"
    counts += f", {left} not run" if left > 0 else ""
    every = outcome.written and all(r["status"] == "error" for r in outcome.written)
    counts = f"{'every episode of this run' if every else 'episodes'} ended by error: {counts}"
    if outcome.abort_kind in ("model_connection", WORLD_CONNECTION):
        who = "model" if outcome.abort_kind == "model_connection" else "server"
        return (f"stopped: {outcome.aborted}; {counts}; when the {who} answers again, rerun "
                "the same command with --retry-errors")  # fmt: skip
    stopped = f"stopped: {outcome.aborted}; " if outcome.aborted else ""
    return f"{stopped}{counts}; fix that, then rerun the same command with --retry-errors"
