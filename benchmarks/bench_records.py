"""kB per decision on disk: an episode folder's records as written and as kept compact.

    python benchmarks/bench_records.py [--kind vln|objectnav] [--count 5] [--seed 100]
    python benchmarks/bench_records.py FOLDER...   # episode or evaluation folders, as they are

With no folder, plays the first `--count` built-in episodes of `--seed` (those of `navprobe
eval --dataset builtin:<kind>:<count>:<seed>`) with the scripted reasoner at 960x540,
keeping every record as written (`--keep-records all`), measures them, then compacts a
copy as `run_one` does by default (`memory.records_kept`), timing it, and measures again.
Per decision (an episode's bytes over its decisions), by part: views (`o<k>.jpg`), depth
(`o<k>.depth.png`), move frames (`f<k>.jpg`), the record index, the call log (lines and
images, only with a model), the trace and the rest of the folder; median, mean and max
over the episodes.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.trace_file import TRACE_FILE, read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory.records import RECORDS
from navprobe.memory.records_kept import keep_records
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.factory import ReasonerOptions, make_reasoner
from navprobe.sim.episodes import iter_episodes

PARTS = ("views", "depth", "frames", "index", "call log", "trace", "other")


def part_of(path: Path, folder: Path) -> str:
    """Which part of an episode folder a file is."""
    rel = path.relative_to(folder).parts
    if rel[0] != RECORDS:
        return "trace" if rel[0] == TRACE_FILE else "other"
    name = rel[-1]
    if len(rel) > 2 or name.startswith("calls"):
        return "call log"
    if name.endswith(".depth.png"):
        return "depth"
    if name.endswith(".jpg"):
        return "views" if name.startswith("o") else "frames"
    return "index"


def per_decision(folder: Path) -> dict[str, float] | None:
    """kB per decision by part of one episode folder; None when it played no decision."""
    decisions = decisions_of(folder)
    if not decisions:
        return None
    sizes = dict.fromkeys(PARTS, 0.0)
    for path in folder.rglob("*"):
        if path.is_file() and "report" not in path.relative_to(folder).parts:
            sizes[part_of(path, folder)] += path.stat().st_size / 1000 / decisions
    return sizes


def decisions_of(folder: Path) -> int:
    return sum(s.get("decision", -1) >= 0 for s in read_trace(folder))


def episode_folders(roots: Iterable[Path]) -> list[Path]:
    return sorted({p.parent for root in roots for p in Path(root).rglob(TRACE_FILE)})


def play(kind: str, count: int, seed: int, out: Path) -> list[Path]:
    """The folders of the first `count` built-in episodes, every record kept as written."""
    folders = []
    for i, episode in enumerate(iter_episodes(kind, count, seed)):
        agent = NavProbeAgent(make_reasoner(ReasonerOptions(name="scripted", seed=i)),
                              AgentConfig(), lambda c, i=i: SensorDetector(c, seed=i))  # fmt: skip
        env, folder = BuiltinEnv(), out / f"{kind}_{i}"
        try:
            run_one(env, episode, agent, folder, {}, keep="all")
        finally:
            env.close()
        folders.append(folder)
    return folders


def report(title: str, folders: list[Path]) -> None:
    rows = [r for r in map(per_decision, folders) if r is not None]
    print(f"\n{title}: {len(rows)} episodes, kB per decision")
    print(f"  {'part':10s} {'median':>8s} {'mean':>8s} {'max':>8s}")
    for part in (*PARTS, "total"):
        xs = [sum(r.values()) if part == "total" else r[part] for r in rows]
        print(f"  {part:10s} {statistics.median(xs):8.1f} {statistics.mean(xs):8.1f} "
              f"{max(xs):8.1f}")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="*", type=Path)
    ap.add_argument("--kind", default="vln", choices=("vln", "objectnav"))
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--seed", type=int, default=100)
    args = ap.parse_args()
    if args.folders:
        report("as they are", episode_folders(args.folders))
        return
    with tempfile.TemporaryDirectory(prefix="navprobe-records-") as tmp:
        written = play(args.kind, args.count, args.seed, Path(tmp) / "all")
        report(f"{args.kind}, as written (--keep-records all)", written)
        kept, seconds = [], []
        for folder in written:
            copy = Path(tmp) / "compact" / folder.name
            shutil.copytree(folder, copy)
            t0 = time.perf_counter()
            keep_records(copy / RECORDS, "compact", decisions_of(copy))  # as run_one does
            seconds.append((time.perf_counter() - t0) / decisions_of(copy))
            kept.append(copy)
        report(f"{args.kind}, kept compact (the default)", kept)
        print(f"\ncompaction: median {statistics.median(seconds) * 1000:.1f} ms per decision")


if __name__ == "__main__":
    main()
