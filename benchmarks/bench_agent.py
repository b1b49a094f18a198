"""SR/SPL of offline reasoners on built-in episodes, against the oracle and the random
baseline, with per-decision costs read from the traces.

    python benchmarks/bench_agent.py --count 50 --workers 2 --out runs/bench_agent \
        [--ablations full,no_task_state,...] [--kinds vln,objectnav]

For each kind, `count` episodes are generated (seed 100); each run writes its episode
folders under OUT/<kind>/<policy>/<episode id>/ and its metrics to OUT/results.jsonl
(appended; a restarted command skips what is already there). Reported per policy:
SR, SPL (and nDTW for VLN) as means, decisions and model calls per episode, memory
characters and images an executive round would read, retrieval rounds per decision,
and the agent's own time per decision: the decision's wall time minus the time spent
in the environment (rendering, motion) and in model calls (the scripted reasoner's
compute counts as its "model" time).
"""

from __future__ import annotations

import argparse
import functools
import json
import statistics
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from navprobe.agent.config import ABLATIONS, AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes
from navprobe.sim.house import HouseSpec, generate_house
from navprobe.sim.oracle import episode_metrics, run_oracle
from navprobe.sim.simulator import SimConfig, Simulator

SEED = 100


@functools.cache
def _episodes(kind: str, count: int):
    """The benchmark's episodes, generated once per process."""
    return list(iter_episodes(kind, count, SEED))


def _job(args) -> dict:
    kind, policy, index, count, out = args
    episode = _episodes(kind, count)[index]
    folder = Path(out) / kind / policy / episode.episode_id
    if policy == "oracle":
        spec = HouseSpec.parse(episode.scene_id)
        sim = Simulator(generate_house(spec.seed, spec.floors),
                        SimConfig(agent_radius=0.10 if kind == "vln" else 0.18))  # fmt: skip
        m = episode_metrics(sim, episode, run_oracle(sim, episode))
        return {"kind": kind, "policy": policy, "episode_id": episode.episode_id, **m}
    name, ablation = ("random", "full") if policy == "random" else ("scripted", policy)
    agent = NavProbeAgent(make_reasoner(ReasonerOptions(name=name, seed=index)),
                          AgentConfig(ablation=ablation),
                          lambda cats: SensorDetector(cats, seed=index))  # fmt: skip
    env = BuiltinEnv()
    try:
        m = run_one(env, episode, agent, folder, {"policy": policy})
    finally:
        env.close()
    return {"kind": kind, "policy": policy, **m, **_costs(folder)}


def _costs(folder: Path) -> dict:
    steps = [s for s in read_trace(folder) if s["decision"] >= 0]
    if not steps:
        return {}
    ctx = [c for s in steps for c in s.get("executive_context", [])]
    return {
        "model_calls_per_decision": sum(len(s["model_calls"]) for s in steps) / len(steps),
        "retrieval_rounds_per_decision": sum(len(s["retrieval_rounds"]) for s in steps)
        / len(steps),
        "chars_per_round": statistics.mean(c["chars"] for c in ctx) if ctx else 0.0,
        "images_per_round": statistics.mean(c["images"] for c in ctx) if ctx else 0.0,
        **{
            f"{k}_per_decision": statistics.median(s.get(k, 0.0) for s in steps)
            for k in ("agent_s", "model_s", "env_s")
        },
    }


def _table(rows: list[dict]) -> None:
    keys = ("success", "spl", "ndtw", "decisions", "model_calls_per_decision",
            "retrieval_rounds_per_decision", "chars_per_round", "images_per_round",
            "agent_s_per_decision", "model_s_per_decision", "env_s_per_decision")  # fmt: skip
    groups: dict[tuple[str, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["kind"], r["policy"]), []).append(r)
    print("kind       policy                n  " + "  ".join(f"{k[:12]:>12s}" for k in keys))
    for (kind, policy), rs in sorted(groups.items()):
        vals = []
        for k in keys:
            xs = [r[k] for r in rs if isinstance(r.get(k), int | float)]
            vals.append(f"{statistics.mean(xs):12.3f}" if xs else f"{'-':>12s}")
        print(f"{kind:10s} {policy:20s} {len(rs):3d}  " + "  ".join(vals))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--kinds", default="vln,objectnav")
    ap.add_argument("--ablations", default=",".join(ABLATIONS))
    ap.add_argument("--out", type=Path, default=Path("runs/bench_agent"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    results = args.out / "results.jsonl"
    done = [json.loads(x) for x in results.read_text().splitlines()] if results.exists() else []
    seen = {(r["kind"], r["policy"], r["episode_id"]) for r in done}
    policies = ["oracle", "random", *args.ablations.split(",")]
    jobs = []
    for kind in args.kinds.split(","):
        ids = [e.episode_id for e in _episodes(kind, args.count)]
        jobs += [(kind, p, i, args.count, str(args.out)) for p in policies
                 for i, eid in enumerate(ids) if (kind, p, eid) not in seen]  # fmt: skip
    print(f"{len(jobs)} episodes to run ({len(seen)} already done)")
    with ProcessPoolExecutor(args.workers) as pool, results.open("a") as f:
        for k, row in enumerate(pool.map(_job, jobs), 1):
            f.write(json.dumps(row) + "\n")
            f.flush()
            done.append(row)
            head = f"[{k}/{len(jobs)}] {row['kind']} {row['policy']} #{row['episode_id']}"
            print(f"{head}: success {row.get('success')}, spl {row.get('spl', 0):.2f}", flush=True)
    _table(done)


if __name__ == "__main__":
    main()
