"""Benchmark the agent's own work per decision: map update, FSS, overlays, memory, index.

Runs 40 decisions of a random-waypoint walk (back to a random visited place when no
candidate is left) on a built-in VLN episode at 960x540
with 4 views per panorama. Timed (median per decision): map integration of the 4
views, FSS sampling, candidate overlays on the views and the BEV, memory update
(record store writes, graph, knowledge) and rendering of the compact index. Not
timed: the simulator's rendering and motion. Also prints how the compact index grows
with the number of decisions against the full-graph context of the `full_graph`
ablation (characters, images).

    python benchmarks/bench_decision.py [--decisions 40] [--seed 3] [--out DIR]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from navprobe.drawing.frames import save_png, tile
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.fss import sample_candidates
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.overlays import draw_bev, draw_views
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import build_index
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.memory.retrieval import Retriever
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.sim.episodes import iter_episodes

CATEGORIES = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa", "table", "desk")


class Timer:
    def __init__(self) -> None:
        self.samples: dict[str, list[float]] = {}

    def time(self, name: str, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        self.samples.setdefault(name, []).append((time.perf_counter() - t0) * 1000)
        return out


def run(decisions: int, seed: int, out: Path) -> None:
    episode = next(iter_episodes("vln", 1, seed))
    env = BuiltinEnv(max_actions=10_000)
    env.reset(episode)
    rng = np.random.default_rng(seed)
    occupancy, store = OccupancyMap(), RecordStore(out / "records")
    graph, knowledge = EpisodicGraph(store), EntityKnowledge()
    detector, timer = SensorDetector(CATEGORIES, seed=seed), Timer()
    sizes, prev, outcome = [], None, None
    for d in range(decisions):
        pano = capture_panorama(env)
        t0 = time.perf_counter()
        for v in pano.views:
            timer.time("map update (4 views)", occupancy.integrate, v, pano.pose)
        dets = timer.time("detector", _detect_all, detector, pano.views)
        node = timer.time("memory update", graph.add_place, pano.views, pano.pose, dets)
        knowledge.seed_landmarks(graph, node)
        if prev is not None:
            timer.time("memory update", graph.add_transition, prev, node, outcome)
        visited = {n: p.pose.position for n, p in graph.nodes.items() if n != node}
        cands = timer.time("FSS", sample_candidates, occupancy, pano.views, pano.pose, visited)
        views = timer.time("overlays", draw_views, pano.views, cands, visited)
        bev = timer.time("overlays", draw_bev, occupancy, cands, visited)
        index = timer.time("index rendering", build_index, graph, knowledge, node)
        text = timer.time("index rendering", index.text)
        timer.samples.setdefault("total", []).append((time.perf_counter() - t0) * 1000)
        full = Retriever(graph, index, occupancy).full_graph().size()
        sizes.append((d + 1, len(text), full.chars, full.images))
        if d in (0, decisions - 1):
            save_png(tile(views, cols=2), out / f"labelled_panorama_{d}.png")
            save_png(bev, out / f"bev_{d}.png")
        if cands:  # a random waypoint; with none left here, back to a random visited place
            target = cands[int(rng.integers(len(cands)))].position
        else:
            target = list(visited.values())[int(rng.integers(len(visited)))]
        outcome, prev = env.move_to(target, 100), node
    store.close()
    _report(timer, sizes, out)


def _detect_all(detector: SensorDetector, views) -> list:
    return [d for k, v in enumerate(views) for d in detector.detect(v, k)]


def _report(timer: Timer, sizes, out: Path) -> None:
    print(f"{'step':24s} {'median ms':>10s} {'p90 ms':>8s}")
    for name, xs in timer.samples.items():
        per = _per_decision(name, xs, len(timer.samples["total"]))
        print(f"{name:24s} {statistics.median(per):10.1f} {np.percentile(per, 90):8.1f}")
    print(f"\n{'decisions':>9s} {'index chars':>12s} {'full chars':>11s} {'full images':>12s} "
          f"{'text ratio':>10s}")  # fmt: skip
    for d, chars, full_chars, full_images in sizes:
        if d in (1, 5, 10, 20, 30, 40) or d == sizes[-1][0]:
            print(f"{d:9d} {chars:12d} {full_chars:11d} {full_images:12d} "
                  f"{full_chars / chars:10.1f}")  # fmt: skip
    print(f"\npictures and records in {out}")


def _per_decision(name: str, xs: list[float], n: int) -> list[float]:
    """Samples summed per decision (steps timed several times per decision)."""
    k = max(1, len(xs) // n)
    if name == "memory update":  # add_place every decision, add_transition from the 2nd
        return [xs[0], *(xs[i] + xs[i + 1] for i in range(1, len(xs) - 1, 2))]
    return [sum(xs[i : i + k]) for i in range(0, len(xs), k)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--decisions", type=int, default=40)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="navprobe-bench-"))
    run(args.decisions, args.seed, out)


if __name__ == "__main__":
    main()
