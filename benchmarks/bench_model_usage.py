"""What one episode asks of the model: calls, prompt and completion tokens (reasoning
included) and images, per decision and per role, with the paper's model file; and how
much of each prompt a provider's prefix cache could serve.

    python benchmarks/bench_model_usage.py [--kind vln|objectnav] [--seed 7] [--stop-at 6]

The agent plays one built-in episode at the paper's 960x540 camera against the strict
emulation of OpenAI's chat completions for gpt-5.5 (tests/chat_emulation.py) with
`--model-config paper`; the emulated model explores until decision `--stop-at`, then
stops. Calls, images and the request sizes are what the agent really sends. Token
counts are the emulation's estimates, not a tokenizer's: text at 4 characters a token,
images by OpenAI's documented tile formula for gpt-4o (85 + 170 per 512-px tile), and
reasoning tokens from the emulation's synthetic table per effort (medium 800, xhigh
4000). A real model's reasoning tokens differ; read those rows as what the accounting
records, not as a measurement of gpt-5.5.

Prefix reuse: per request, the tokens at its start identical to the start of an earlier
request of the episode (any role), what an ideal prefix cache would reuse, as a share of
its prompt tokens (same token estimate); and the share the emulation reports as
`cached_tokens` under OpenAI's rule (a prefix of at least 1024 tokens, in steps of 128).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from chat_emulation import ChatEmulation, prompt_segments, shared_tokens
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.model_settings import ModelOverrides, backend_config
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.sim.episodes import iter_episodes

FIELDS = ("calls", "prompt_tokens", "completion_tokens", "reasoning_tokens", "images")


def play(kind: str, seed: int, stop_at: int, folder: Path) -> tuple[list[dict], list, list]:
    """The trace of one episode, the emulation's record of every completion and the
    request bodies, in order."""
    os.environ.setdefault("NAVPROBE_API_KEY", "test-key")
    episode = next(iter_episodes(kind, 1, seed))
    with ChatEmulation("openai-reasoning", stop_at=stop_at) as api:
        config = backend_config("paper", ModelOverrides(base_url=api.base_url))
        backend = OpenAIBackend(config)
        agent = NavProbeAgent(OpenAIReasoner(backend), AgentConfig(),
                              lambda c: SensorDetector(c))  # fmt: skip
        try:
            metrics = run_one(BuiltinEnv(), episode, agent, folder, {})
        finally:
            backend.close()
    if api.refusals or metrics["ended_by"] == "error":
        raise SystemExit(f"the run failed: {metrics['error']}; refusals {api.refusals}")
    bodies = [r.body for r in api.requests if r.method == "POST"]
    return read_trace(folder), api.served, bodies


REUSE = ("prompt", "ideal", "cached")


def reuse(trace: list[dict], served: list, bodies: list[dict]) -> tuple[dict, dict]:
    """Per decision and per role: prompt tokens (estimated over segments), those an ideal
    prefix cache reuses, and those the emulation reported cached."""
    calls = [(step["decision"], c["role"]) for step in trace for c in step["model_calls"]]
    seen: list[list[tuple]] = []
    per_decision: dict[int, dict] = defaultdict(lambda: dict.fromkeys(REUSE, 0))
    per_role: dict[str, dict] = defaultdict(lambda: dict.fromkeys(REUSE, 0))
    for (decision, role), done, body in zip(calls, served, bodies, strict=True):
        segments = prompt_segments(body)
        total = shared_tokens(segments, segments)
        ideal = max((shared_tokens(segments, s) for s in seen), default=0)
        seen.append(segments)
        cached = done.usage["prompt_tokens_details"]["cached_tokens"]
        for acc in (per_decision[decision], per_role[role]):
            acc["prompt"] += total
            acc["ideal"] += ideal
            acc["cached"] += cached
    return dict(per_decision), dict(per_role)


def _share_row(name: str, acc: dict) -> str:
    whole = max(acc["prompt"], 1)
    return (f"| {name} | {acc['prompt']:,} | {100 * acc['ideal'] / whole:.0f} % | "
            f"{100 * acc['cached'] / whole:.0f} % |")  # fmt: skip


def tally(trace: list[dict], served: list) -> tuple[dict, dict]:
    """Totals per decision (step 0 = the initial agenda and categories) and per role."""
    calls = [(step["decision"], c) for step in trace for c in step["model_calls"]]
    if len(calls) != len(served):
        raise SystemExit(f"{len(calls)} calls in the trace, {len(served)} completions served")
    per_decision: dict[int, dict] = defaultdict(lambda: dict.fromkeys(FIELDS, 0))
    per_role: dict[str, dict] = defaultdict(lambda: dict.fromkeys(FIELDS, 0))
    for (decision, call), done in zip(calls, served, strict=True):
        for acc in (per_decision[decision], per_role[call["role"]]):
            acc["calls"] += 1
            acc["images"] += done.images
            for key in FIELDS[1:4]:
                acc[key] += call.get(key) or 0
    return dict(per_decision), dict(per_role)


def _row(name: str, acc: dict) -> str:
    return f"| {name} | " + " | ".join(f"{acc[k]:,}" for k in FIELDS) + " |"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kind", default="vln", choices=("vln", "objectnav"))
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--stop-at", type=int, default=6)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trace, served, bodies = play(args.kind, args.seed, args.stop_at, Path(tmp))
    per_decision, per_role = tally(trace, served)
    header = "| | " + " | ".join(FIELDS) + " |\n|---|" + "---:|" * len(FIELDS)
    print(f"{args.kind} episode (seed {args.seed}), {len(per_decision) - 1} decisions\n")
    print(header)
    for decision, acc in sorted(per_decision.items()):
        print(_row("initial" if decision < 0 else f"decision {decision}", acc))
    decisions = [acc for d, acc in per_decision.items() if d >= 0]
    mean = {k: round(statistics.fmean(a[k] for a in decisions)) for k in FIELDS}
    print(_row("mean per decision", mean))
    print(f"\n{header}")
    for role, acc in sorted(per_role.items()):
        print(_row(role, acc))
    total = {k: sum(a[k] for a in per_role.values()) for k in FIELDS}
    print(_row("episode", total))
    _print_reuse(*reuse(trace, served, bodies))


def _print_reuse(per_decision: dict, per_role: dict) -> None:
    print("\nprefix reuse (share of prompt tokens repeating an earlier request's start)\n")
    head = "| | prompt tokens (segments) | ideal prefix cache | emulated cached |"
    print(head + "\n|---|---:|---:|---:|")
    for decision, acc in sorted(per_decision.items()):
        print(_share_row("initial" if decision < 0 else f"decision {decision}", acc))
    print("\n" + head + "\n|---|---:|---:|---:|")
    for role, acc in sorted(per_role.items()):
        print(_share_row(role, acc))
    total = {k: sum(a[k] for a in per_role.values()) for k in REUSE}
    print(_share_row("episode", total))


if __name__ == "__main__":
    main()
