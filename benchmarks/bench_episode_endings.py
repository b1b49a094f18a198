"""How the episodes of evaluation folders ended, with the success on cross-floor
built-in ObjectNav episodes and the model calls per decision.

    python benchmarks/bench_episode_endings.py DIR [DIR ...]

Each DIR is a `navprobe eval` folder. Per benchmark and configuration: episodes, SR,
SPL (and OSR, nDTW for VLN), the episodes per `ended_by` (stop, grounding failure,
action budget, decision budget, error), decisions and model calls per decision. For
built-in ObjectNav datasets (`builtin:objectnav:COUNT:SEED`), the episodes are
regenerated to split them by floor: "cross-floor" when every goal view point lies more
than 1.5 m above or below the start, "some goal on another floor" when at least one
does. The floor split reads the episodes' goals, which only this offline analysis may
do: the agent never sees them.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from collections import Counter
from pathlib import Path

from navprobe.core.trace_file import read_trace

FLOOR_GAP_M = 1.5
ENDINGS = ("stop", "grounding failure", "action budget", "decision budget", "error", "crash")


def rows_of(folder: Path) -> list[dict]:
    """The results rows of an evaluation folder, last line per episode winning."""
    rows: dict[tuple, dict] = {}
    for line in (folder / "results.jsonl").read_text().splitlines():
        if line.strip():
            row = json.loads(line)
            rows[(row["config_hash"], row["run"], row["episode_key"])] = row
    return list(rows.values())


def floors_of(dataset: str) -> dict[str, tuple[bool, bool]]:
    """Per episode id of a built-in ObjectNav dataset: (every goal on another floor,
    some goal on another floor); {} for any other dataset."""
    parts = dataset.split(":")
    if len(parts) != 4 or parts[:2] != ["builtin", "objectnav"]:
        return {}
    from navprobe.sim.episodes import iter_episodes

    out = {}
    for ep in iter_episodes("objectnav", int(parts[2]), int(parts[3])):
        y0 = ep.start_position[1]
        away = [any(abs(p[1] - y0) > FLOOR_GAP_M for p in g.view_points) or not g.view_points
                for g in ep.object_goals]  # fmt: skip
        out[ep.episode_id] = (all(away), any(away))
    return out


def calls_per_decision(folder: Path, rows: list[dict]) -> tuple[float, float]:
    """Mean decisions per episode and model calls per decision over the rows' traces."""
    decisions, calls = 0, 0
    for row in rows:
        steps = [s for s in read_trace(folder / row["folder"]) if s.get("decision", -1) >= 0]
        decisions += len(steps)
        calls += sum(len(s.get("model_calls", [])) for s in steps)
    return decisions / max(len(rows), 1), calls / max(decisions, 1)


def pct(rows: list[dict], key: str) -> str:
    values = [float(r.get(key) or 0.0) if r["status"] != "error" else 0.0 for r in rows]
    return f"{100 * statistics.fmean(values):.1f}" if values else "–"


def summarise(folder: Path) -> list[str]:
    lines = []
    rows = rows_of(folder)
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        groups.setdefault((row["benchmark"], row["config_hash"]), []).append(row)
    for (bench, config), mine in sorted(groups.items()):
        ended = Counter(r.get("ended_by") or "error" for r in mine)
        per_episode, per_decision = calls_per_decision(folder, mine)
        metrics = ["success", "spl"] + (["osr", "ndtw"] if mine[0]["kind"] == "vln" else [])
        figures = ", ".join(f"{k} {pct(mine, k)}" for k in metrics)
        endings = ", ".join(f"{e} {ended.get(e, 0)}" for e in ENDINGS)
        usage = f"{per_episode:.1f} decisions/episode, {per_decision:.2f} calls/decision"
        lines.append(f"{folder} · {bench} · {mine[0]['ablation']} · {config[:8]}: "
                     f"{len(mine)} episodes; {figures}; ended: {endings}; {usage}")  # fmt: skip
        floors = floors_of(mine[0]["dataset"])
        for name, k in (("cross-floor (every goal on another floor)", 0),
                        ("some goal on another floor", 1)):  # fmt: skip
            picked = [r for r in mine if floors.get(r["episode_id"], (False, False))[k]]
            if picked:
                won = sum(float(r.get("success") or 0.0) for r in picked)
                lines.append(f"  {name}: {len(picked)} episodes, SR {pct(picked, 'success')} "
                             f"({won:.0f}/{len(picked)})")  # fmt: skip
    return lines


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    args = parser.parse_args(argv)
    for folder in args.folders:
        if not (folder / "results.jsonl").is_file():
            raise SystemExit(f"{folder}: no results.jsonl (not a navprobe eval folder)")
        print("\n".join(summarise(folder)))


if __name__ == "__main__":
    main(sys.argv[1:])
