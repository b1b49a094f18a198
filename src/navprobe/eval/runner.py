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
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navprobe.agent.config import AgentConfig
from navprobe.agent.runner import UNSUPPORTED_WORLD, config_hash
from navprobe.core.camera import CameraConfig
from navprobe.core.episode import EpisodeSpec
from navprobe.eval.costs import ModelPrice
from navprobe.eval.executors import Executor
from navprobe.eval.jobs import EpisodeJob, RunSettings
from navprobe.eval.result_log import ResultLog, row_key
from navprobe.eval.results import dedup
from navprobe.provenance import code_digest
from navprobe.reasoning.factory import ReasonerOptions


def make_settings(
    *, dataset: str, benchmark: str, agent: AgentConfig, reasoner: ReasonerOptions,
    camera: CameraConfig, seed: int, out: Path, prices: dict[str, ModelPrice] | None = None,
    env: str = "builtin", env_timeout_s: float = 60.0, detector: str = "sensor",
    yolo_weights: Path | None = None,
) -> RunSettings:  # fmt: skip
    """One configuration's settings; its hash covers everything that changes results.

    For a remote world the hash records "remote" (not the addresses, so that a restart
    on other ports resumes) and no camera (the server's camera is fixed at its start).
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
        detector=detector, yolo_weights=weights,
    )  # fmt: skip


@dataclass
class Tally:
    """Running totals over result rows, for the progress line and the summary."""

    done: int = 0
    successes: int = 0
    errors: int = 0
    tokens: int = 0
    price_usd: float | None = 0.0
    priced: bool = True

    def add(self, row: dict[str, Any]) -> None:
        if row.get("status") != "done":
            self.errors += 1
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


def _tokens(n: int) -> str:
    return f"{n / 1e6:.2f}M tok" if n >= 1e6 else f"{n / 1e3:.1f}k tok"


@dataclass
class EvalOutcome:
    """What an `evaluate` call did: rows written now, rows found done, and the totals."""

    written: list[dict[str, Any]] = field(default_factory=list)
    skipped: int = 0
    tally: Tally = field(default_factory=Tally)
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
    After `max_connection_failures` episodes in a row whose model could not be reached
    (0: never), the evaluation stops (`EvalOutcome.aborted` says why): the rows already
    written stay, and a rerun with `--retry-errors` continues once the model is back.
    """
    if runs < 1:
        raise ValueError(f"--runs must be at least 1, got {runs}")
    log = ResultLog(out)
    try:
        write_configs(out, settings)
        every = plan_jobs(settings, episodes, runs, done=set())
        wanted = {j.key for j in every}
        kept = [r for r in dedup(log.rows()) if row_key(r) in wanted]
        kept = [r for r in kept if r["status"] == "done" or not retry_errors]
        if not allow_code_change:
            refuse_other_code(out, kept)
        outcome = EvalOutcome(skipped=len(kept))
        for row in kept:
            outcome.tally.add(row)
        done = {row_key(r) for r in kept}
        jobs = [j for j in every if j.key not in done]
        if on_start:
            on_start(len(jobs), outcome.tally)
        unreachable = 0
        for row in executor.results(jobs):
            log.append(row)
            outcome.written.append(row)
            outcome.tally.add(row)
            if on_row:
                on_row(row, outcome.tally)
            if row.get("error_kind") == UNSUPPORTED_WORLD:  # every episode would be refused
                outcome.aborted, outcome.abort_kind = str(row["error"]), UNSUPPORTED_WORLD
                break
            unreachable = unreachable + 1 if row.get("error_kind") == "model_connection" else 0
            if max_connection_failures and unreachable >= max_connection_failures:
                outcome.aborted = (f"{unreachable} episodes in a row could not reach the model "
                                   f"(last: {row['error']})")  # fmt: skip
                outcome.abort_kind = "model_connection"
                break
        return outcome
    finally:
        log.close()
