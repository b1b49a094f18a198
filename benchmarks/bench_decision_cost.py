"""The agent's own work per decision against one 4-view panorama render, same process.

    python benchmarks/bench_decision_cost.py [--vln 3] [--objectnav 3] [--seed 100]
        [--panoramas 5] [--out DIR]

Plays the first `--vln` and `--objectnav` built-in episodes of `seed` (those of `navprobe
eval --dataset builtin:<kind>:10:<seed>`) with the scripted reasoner, the full agent and
the sensor detector at the default 960x540 camera, and reads each decision's `agent_s`
(wall time minus environment and model time, agent/timing.py) from the traces. The
reference is `capture_panorama` on a `BuiltinEnv` (4 views rendered at 960x540, RGB,
depth and ids), `--panoramas` times before the episodes and as many after each of them
(the machine's load changes during a run; the samples follow it); ratio = median agent_s /
median panorama. Run an older NavProbe with `PYTHONPATH=<its src>` (the parts it lacks are
named on stderr and not timed).

Breakdown (median and mean ms per decision, exclusive: a part's time excludes the parts
it calls): the agent's functions below are wrapped with timers for the run. The
scripted reasoner's calls (with the agent's reply checks they run) are its "model"
time, outside agent_s; "rest" is agent_s minus the timed agent parts. The compaction of
an episode's records after its last decision (outside agent_s) is reported on its own,
per decision.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes

# part -> (module, attribute) of the functions and methods ("Class.method") timed
PARTS: dict[str, list[tuple[str, str]]] = {
    "FSS": [("navprobe.mapping.fss", "CandidateSearch.__init__"),
            ("navprobe.mapping.fss", "CandidateSearch.candidates"),
            ("navprobe.mapping.fss", "sample_candidates"),
            ("navprobe.mapping.fss", "sample_stop_candidates")],
    "map update": [("navprobe.mapping.occupancy", "OccupancyMap.integrate"),
                   ("navprobe.mapping.occupancy", "OccupancyMap.integrate_views")],
    "detector": [("navprobe.perception.detector", "SensorDetector.detect")],
    "memory update": [("navprobe.memory.graph", "EpisodicGraph.add_place"),
                      ("navprobe.memory.graph", "EpisodicGraph.add_transition"),
                      ("navprobe.memory.knowledge", "EntityKnowledge.seed_landmarks"),
                      ("navprobe.memory.knowledge", "EntityKnowledge.seed_place")],
    "stair region": [("navprobe.agent.stairs", "stair_region")],
    "drawing": [("navprobe.mapping.overlays", "draw_views"),
                ("navprobe.mapping.overlays", "draw_path"),
                ("navprobe.mapping.overlays", "draw_bev_twin"),
                ("navprobe.mapping.occupancy", "OccupancyMap.bev_image"),
                ("navprobe.memory.bev_overview", "bev_overview_twin"),
                ("navprobe.memory.evidence_images", "draw_path")],
    "record store": [("navprobe.memory.records", "RecordStore.add_view"),
                     ("navprobe.memory.records", "RecordStore.add_frame"),
                     ("navprobe.memory.records", "RecordStore.rgb"),
                     ("navprobe.memory.records", "RecordStore.depth"),
                     ("navprobe.memory.records", "RecordStore.view")],
    "context building": [("navprobe.memory.index", "build_index"),
                         ("navprobe.memory.index", "MemoryIndex.text"),
                         ("navprobe.memory.retrieval", "Workspace.probe"),
                         ("navprobe.memory.retrieval", "Workspace.bev"),
                         ("navprobe.agent.executive", "place_views"),
                         ("navprobe.agent.executive", "_context"),
                         ("navprobe.agent.executive", "context_size")],
    "trace": [("navprobe.agent.trace", "TraceWriter.write")],
    "scripted reasoner": [("navprobe.reasoning.local", "respond")],
}  # fmt: skip


# timed, but not part of agent_s: the reasoner's calls are its model time, and the trace
# line is written after the decision's times are taken
OUTSIDE_AGENT_S = ("scripted reasoner", "trace")


class Timers:
    """Exclusive wall time per part, summed per decision (a decision ends at its trace line)."""

    def __init__(self) -> None:
        self.now: dict[str, float] = {}
        self.decisions: list[dict[str, float]] = []
        self._stack: list[float] = []  # time spent in nested parts, per open frame

    def wrap(self, part: str, fn: Callable) -> Callable:
        def timed(*args, **kwargs):
            self._stack.append(0.0)
            t0 = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - t0
                inner = self._stack.pop()
                self.now[part] = self.now.get(part, 0.0) + elapsed - inner
                if self._stack:
                    self._stack[-1] += elapsed

        timed.__wrapped__ = fn
        return timed

    def decision_done(self) -> None:
        self.decisions.append(self.now)
        self.now = {}


def install(timers: Timers) -> None:
    """Replace every timed function wherever navprobe's modules bound it, and every timed
    method on its class; the trace writer's `write` also closes a decision's timers."""
    import importlib

    absent = []
    for part, targets in PARTS.items():
        for module_name, attr in targets:
            module = importlib.import_module(module_name)
            if "." in attr:
                cls_name, meth = attr.split(".")
                cls = getattr(module, cls_name)
                if not hasattr(cls, meth):  # an older NavProbe (PYTHONPATH=<its src>)
                    absent.append(f"{module_name}.{attr}")
                    continue
                setattr(cls, meth, timers.wrap(part, getattr(cls, meth)))
                continue
            original = getattr(module, attr)
            wrapped = timers.wrap(part, original)
            for mod in list(sys.modules.values()):
                if getattr(mod, "__name__", "").startswith("navprobe") and (
                    getattr(mod, attr, None) is original
                ):
                    setattr(mod, attr, wrapped)
    if absent:
        print(f"not timed (absent in this NavProbe): {', '.join(absent)}", file=sys.stderr)
    from navprobe.agent.trace import TraceWriter

    write = TraceWriter.write

    def write_and_close(self, record):
        write(self, record)
        if record.get("decision", -1) >= 0:
            timers.decision_done()
        else:
            timers.now = {}

    TraceWriter.write = write_and_close


def panorama_ms(count: int, seed: int) -> list[float]:
    """Wall time (ms) of `count` panorama captures at the first VLN episode's start."""
    env = BuiltinEnv(max_actions=100_000)
    try:
        env.reset(next(iter_episodes("vln", 1, seed)))
        capture_panorama(env)  # warm-up
        out = []
        for _ in range(count):
            t0 = time.perf_counter()
            capture_panorama(env)
            out.append((time.perf_counter() - t0) * 1000)
        return out
    finally:
        env.close()


def play(kind: str, count: int, seed: int, out: Path,
         after: Callable[[], None] = lambda: None) -> list[dict]:  # fmt: skip
    """Step records (decisions >= 0) of the first `count` episodes of `kind`; `after` runs
    after each episode."""
    steps = []
    for i, episode in enumerate(iter_episodes(kind, count, seed)):
        reasoner = make_reasoner(ReasonerOptions(name="scripted", seed=i))
        agent = NavProbeAgent(reasoner, AgentConfig(), lambda c, i=i: SensorDetector(c, seed=i))
        env, folder = BuiltinEnv(), out / kind / episode.episode_id
        try:
            run_one(env, episode, agent, folder, {})
        finally:
            env.close()
        steps += [s for s in read_trace(folder) if s["decision"] >= 0 and "agent_s" in s]
        after()
    return steps


def time_keeping(seconds: list[float]) -> None:
    """Append the wall time of each episode's record compaction after its last decision
    (`runner._keep`: outside every decision, so not in agent_s) to `seconds`."""
    import navprobe.agent.runner as runner

    keep = runner._keep

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return keep(*args, **kwargs)
        finally:
            seconds.append(time.perf_counter() - t0)

    runner._keep = timed


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--vln", type=int, default=3)
    ap.add_argument("--objectnav", type=int, default=3)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--panoramas", type=int, default=5)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="navprobe-cost-"))
    timers, kept = Timers(), []
    install(timers)
    time_keeping(kept)
    pano = panorama_ms(args.panoramas, args.seed)
    more = lambda: pano.extend(panorama_ms(args.panoramas, args.seed))  # noqa: E731
    steps = [
        *play("vln", args.vln, args.seed, out, more),
        *play("objectnav", args.objectnav, args.seed, out, more),
    ]
    if len(timers.decisions) != len(steps):
        raise SystemExit(f"{len(timers.decisions)} timed decisions for {len(steps)} step records")
    report(steps, timers.decisions, pano)
    print(f"after the episodes, keeping compact records: {1000 * sum(kept) / len(steps):.1f} ms "
          f"per decision (mean; once per episode, outside agent_s)")  # fmt: skip


def report(steps: list[dict], parts: list[dict[str, float]], pano: list[float]) -> None:
    agent = [s["agent_s"] * 1000 for s in steps]
    env = [s["env_s"] * 1000 for s in steps]
    model = [s["model_s"] * 1000 for s in steps]
    p = statistics.median(pano)
    p10, p90 = np.percentile(pano, 10), np.percentile(pano, 90)
    print(f"decisions {len(steps)}; panorama (4 views, 960x540) median {p:.1f} ms "
          f"(p10 {p10:.1f}, p90 {p90:.1f}, n {len(pano)})")  # fmt: skip
    print(f"{'per decision':28s} {'median ms':>10s} {'mean ms':>9s} {'x panorama':>11s}")
    rows = [("agent_s (the agent's own)", agent), ("env_s (world)", env),
            ("model_s (scripted reasoner)", model)]  # fmt: skip
    for name, xs in rows:
        print(f"{name:28s} {statistics.median(xs):10.1f} {statistics.mean(xs):9.1f} "
              f"{statistics.median(xs) / p:11.2f}")  # fmt: skip
    print("\nbreakdown (exclusive)")
    timed_agent = []
    for part in PARTS:
        xs = [d.get(part, 0.0) * 1000 for d in parts]
        if part not in OUTSIDE_AGENT_S:
            timed_agent.append(xs)
        print(f"  {part:26s} {statistics.median(xs):10.1f} {statistics.mean(xs):9.1f}")
    rest = [a - sum(col) for a, col in zip(agent, zip(*timed_agent, strict=True), strict=True)]
    print(f"  {'rest of agent_s':26s} {statistics.median(rest):10.1f} {statistics.mean(rest):9.1f}")
    print(f"\nratio agent_s / panorama (medians): {statistics.median(agent) / p:.2f}")


if __name__ == "__main__":
    main()
