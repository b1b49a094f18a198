"""Habitat (habitat-sim 0.3.3 and habitat-lab 0.3.3 on the CPU) against the built-in
simulator, on the same built-in episodes exported as a Habitat data root.

Run with `python benchmarks/bench_habitat.py [--count N] [--seed S] [--out DIR]` after
`make habitat-venv` (the Habitat server runs from .venv/habitat). For each kind (VLN,
ObjectNav) on N episodes (default 20):

- geodesic start -> goal: the world's own distance to the goal at the start (NE or DTG of
  an immediate STOP), built-in against Habitat;
- an oracle that walks the reference path (VLN) or to the goal view point nearest its
  start (ObjectNav) with `move_to`, then stops: SR, SPL, path length, actions;
- the scripted agent (`navprobe eval --runs 1`, the default agent): SR, SPL, nDTW and
  endings;

then habitat-sim's RGB-D frame time at 960x540 against the built-in renderer's, in the
same run (ratio). Prints Markdown tables; writes DIR/bench_habitat.json.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_render import median_ms, sample_poses  # noqa: E402
from habitat_server import PYTHON, TOKEN, skip_reason, start_server  # noqa: E402
from navprobe.core.camera import CameraConfig, camera_to_world  # noqa: E402
from navprobe.envs.builtin import BuiltinEnv  # noqa: E402
from navprobe.envs.remote import RemoteEnv  # noqa: E402
from navprobe.episodes.formats import load_episodes  # noqa: E402
from navprobe.sim import habitat_export  # noqa: E402
from navprobe.sim.episodes import iter_episodes  # noqa: E402
from navprobe.sim.house import generate_house  # noqa: E402
from navprobe.sim.render import Renderer  # noqa: E402

CONFIG = {"vln": "r2r", "objectnav": "objectnav"}
FPS_FRAMES = 30


def oracle_targets(episode) -> list[tuple[float, float, float]]:
    """Where the oracle walks: the reference path after the start (VLN), or the goal view
    point nearest the start in a straight line (ObjectNav)."""
    if episode.kind == "vln":
        return list(episode.reference_path[1:]) or [episode.goal_position]
    start = np.asarray(episode.start_position)
    views = [v for g in episode.object_goals for v in g.view_points]
    return [min(views, key=lambda v: float(np.linalg.norm(np.asarray(v) - start)))]


def play_oracle(env, episode) -> dict:
    """The start's distance to the goal, then the oracle's metrics, in world `env`."""
    env.reset(episode)
    env.stop()
    start = env.metrics()
    env.reset(episode)
    for target in oracle_targets(episode):
        if env.done:
            break
        env.move_to(target, 200)
    actions = env.actions_used
    env.stop()
    end = env.metrics()
    key = "ne" if episode.kind == "vln" else "dtg"
    return {"start_distance": start[key], "success": end["success"], "spl": end["spl"],
            "path_length": end.get("path_length"), "actions": actions}  # fmt: skip


def scripted(kind: str, episodes_file: Path, env: str, out: Path) -> list[dict]:
    """`navprobe eval` of the scripted agent on `env`; its result rows."""
    navprobe = Path(sys.executable).with_name("navprobe")
    cmd = [str(navprobe), "eval", "--dataset", str(episodes_file), "--env", env, "--runs", "1",
           "--out", str(out)]  # fmt: skip
    subprocess.run(cmd, check=True, capture_output=True, text=True,
                   env={"NAVPROBE_ENV_TOKEN": TOKEN, "PATH": "/usr/bin:/bin"})  # fmt: skip
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def summary(rows: list[dict]) -> dict:
    done = [r for r in rows if r.get("status", "done") == "done"]
    mean = lambda key: 100 * statistics.fmean(r[key] for r in done) if done else float("nan")  # noqa: E731
    out = {"episodes": len(rows), "errors": len(rows) - len(done), "sr": mean("success"),
           "spl": mean("spl")}  # fmt: skip
    if done and "ndtw" in done[0]:
        out["ndtw"] = mean("ndtw")
    out["endings"] = dict(Counter(r.get("ended_by") for r in done))
    return out


def compare_kind(kind: str, root: Path, address: str, work: Path) -> dict:
    folder = habitat_export.episode_folder(root, kind, "val")
    episodes = load_episodes(folder / "val.json.gz")
    builtin = BuiltinEnv(camera=CameraConfig())
    oracle = {"builtin": [], "habitat": []}
    with RemoteEnv(address, token=TOKEN, timeout_s=300.0) as habitat:
        for k, ep in enumerate(episodes):
            oracle["builtin"].append(play_oracle(builtin, ep))
            oracle["habitat"].append(play_oracle(habitat, ep))
            print(f"  {kind} oracle {k + 1}/{len(episodes)}", file=sys.stderr, flush=True)
    agent = {}
    for world, env in (("builtin", "builtin"), ("habitat", address)):
        t0 = time.perf_counter()
        rows = scripted(kind, folder / "val.json.gz", env, work / f"{kind}_{world}")
        agent[world] = summary(rows)
        agent[world]["wall_s"] = time.perf_counter() - t0
        print(f"  {kind} scripted on {world}: {agent[world]}", file=sys.stderr, flush=True)
    return {"oracle": oracle, "scripted": agent}


def geodesic_table(kind: str, oracle: dict) -> list[str]:
    a = np.array([r["start_distance"] for r in oracle["builtin"]])
    b = np.array([r["start_distance"] for r in oracle["habitat"]])
    rel = np.abs(b - a) / np.maximum(a, 1e-6)
    lines = [f"| {kind} | {len(a)} | {np.median(a):.2f} | {np.median(b):.2f} | "
             f"{np.median(np.abs(b - a)):.2f} | {100 * np.median(rel):.1f} % | "
             f"{100 * rel.max():.1f} % |"]  # fmt: skip
    return lines


def oracle_row(kind: str, world: str, rows: list[dict]) -> str:
    sr = 100 * statistics.fmean(r["success"] for r in rows)
    spl = 100 * statistics.fmean(r["spl"] for r in rows)
    actions = statistics.median(r["actions"] for r in rows)
    lengths = [r["path_length"] for r in rows if r["path_length"] is not None]
    length = f"{statistics.median(lengths):.2f}" if lengths else "-"
    return f"| {kind} | {world} | {sr:.1f} | {spl:.1f} | {length} | {actions:.0f} |"


def agent_row(kind: str, world: str, s: dict) -> str:
    ndtw = f"{s['ndtw']:.1f}" if "ndtw" in s else "-"
    endings = ", ".join(f"{k} {v}" for k, v in sorted(s["endings"].items()))
    return (f"| {kind} | {world} | {s['episodes']} | {s['errors']} | {s['sr']:.1f} | "
            f"{s['spl']:.1f} | {ndtw} | {endings} | {s['wall_s']:.0f} |")  # fmt: skip


def fps(root: Path, work: Path) -> dict:
    """habitat-sim's and the built-in renderer's RGB-D frame at 960x540, same house, same
    poses."""
    house = generate_house(13)
    scene_dir = work / "fps_scene"
    from navprobe.sim.habitat_scene import write_scene

    write_scene(house, scene_dir, "house")
    poses = sample_poses(house.scene, 20)
    poses_file = work / "poses.json"
    poses_file.write_text(json.dumps([[*p.position, p.yaw] for p in poses]))
    done = subprocess.run([str(PYTHON), str(ROOT / "benchmarks" / "habitat_fps.py"),
                           str(scene_dir / "house.glb"), str(poses_file), str(FPS_FRAMES)],
                          check=True, capture_output=True, text=True)  # fmt: skip
    habitat = json.loads(done.stdout.strip().splitlines()[-1])
    cam = CameraConfig()
    mats = [camera_to_world(p, cam) for p in poses]
    with Renderer(house.scene, cam) as renderer:
        ours = median_ms(lambda i: renderer.render(mats[i % len(mats)]), FPS_FRAMES, 3)
    return {**habitat, "builtin_ms": ours}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=20)
    parser.add_argument("--seed", type=int, default=11)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    if skip_reason():
        sys.exit(f"cannot run: {skip_reason()}")
    work = args.out or Path(tempfile.mkdtemp(prefix="bench_habitat_"))
    work.mkdir(parents=True, exist_ok=True)
    root = work / "root"
    for kind in CONFIG:
        habitat_export.export(kind, iter_episodes(kind, args.count, args.seed), root, "val")
    results = {}
    for kind, config in CONFIG.items():
        proc, address = start_server(work / f"{config}.log", "--config", config, "--split",
                                     "val", "--data-root", str(root))  # fmt: skip
        try:
            results[kind] = compare_kind(kind, root, address, work)
        finally:
            proc.terminate()
            proc.wait(30)
    results["fps"] = fps(root, work)
    (work / "bench_habitat.json").write_text(json.dumps(results, indent=2))
    print_tables(results, args)


def print_tables(results: dict, args) -> None:
    print(f"episodes: {args.count} per kind, seed {args.seed}\n")
    print(
        "| kind | episodes | builtin geodesic (m, median) | habitat geodesic | median |diff| "
        "(m) | median rel. diff | max rel. diff |"
    )
    print("|---|---|---|---|---|---|---|")
    for kind in CONFIG:
        print("\n".join(geodesic_table(kind, results[kind]["oracle"])))
    print("\n| oracle | world | SR | SPL | path length (m, median) | actions (median) |")
    print("|---|---|---|---|---|---|")
    for kind in CONFIG:
        for world in ("builtin", "habitat"):
            print(oracle_row(kind, world, results[kind]["oracle"][world]))
    print("\n| scripted | world | episodes | errors | SR | SPL | nDTW | endings | wall s |")
    print("|---|---|---|---|---|---|---|---|---|")
    for kind in CONFIG:
        for world in ("builtin", "habitat"):
            print(agent_row(kind, world, results[kind]["scripted"][world]))
    f = results["fps"]
    print(f"\nRGB-D frame 960x540: habitat-sim (CPU) {f['rgbd_ms']:.1f} ms "
          f"({1e3 / f['rgbd_ms']:.1f} fps), with the semantic camera {f['rgbd_semantic_ms']:.1f} "
          f"ms; built-in renderer {f['builtin_ms']:.1f} ms ({1e3 / f['builtin_ms']:.1f} fps): "
          f"habitat-sim / built-in = {f['rgbd_ms'] / f['builtin_ms']:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
