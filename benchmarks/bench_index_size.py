"""How much memory text the executive reads as an episode grows: the compact index
against the full-graph context, from evaluation folders' traces.

    python benchmarks/bench_index_size.py DIR [DIR ...] [--at 10,20,40]

For each benchmark and configuration of each `navprobe eval` folder, the median over
episodes of the characters of the executive's first round at decisions 10, 20 and 40
(`executive_context[0].chars` in the trace: the index text, or in `full_graph` the
preloaded records' text, plus the task state; the workspace is empty in a first round),
with the number of episodes that reached that decision, and the ratio to `full_graph`
of the same benchmark and reasoner when the folder holds it. Images are counted beside:
`full_graph` preloads every entity's images.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from navprobe.core.trace_file import read_trace


def first_rounds(folder: Path, row: dict) -> dict[int, dict]:
    """Per decision, the executive's first-round context size (chars, images)."""
    out = {}
    for step in read_trace(folder / row["folder"]):
        sizes = step.get("executive_context") or []
        if step.get("decision", -1) >= 0 and sizes:
            out[step["decision"]] = sizes[0]
    return out


def groups_of(folder: Path) -> dict[tuple[str, str, str], list[dict]]:
    """Rows per (benchmark, reasoner, config hash), errors left out."""
    groups: dict[tuple[str, str, str], list[dict]] = {}
    for line in (folder / "results.jsonl").read_text().splitlines():
        row = json.loads(line) if line.strip() else None
        if row and row["status"] == "done":
            key = (row["benchmark"], row["reasoner"], row["config_hash"])
            groups.setdefault(key, []).append(row)
    return groups


def medians(folder: Path, rows: list[dict], at: list[int]) -> dict[int, tuple[float, float, int]]:
    """Per decision in `at`: median chars, median images, episodes that reached it."""
    sizes = [first_rounds(folder, r) for r in rows]
    out = {}
    for k in at:
        found = [s[k] for s in sizes if k in s]
        if found:
            out[k] = (statistics.median(f["chars"] for f in found),
                      statistics.median(f["images"] for f in found), len(found))  # fmt: skip
    return out


def report(folder: Path, at: list[int]) -> list[str]:
    groups = groups_of(folder)
    figures = {key: medians(folder, rows, at) for key, rows in groups.items()}
    ablation = {key: rows[0]["ablation"] for key, rows in groups.items()}
    lines = []
    for key, per in sorted(figures.items()):
        bench, reasoner, config = key
        full = [f for k, f in figures.items()
                if k[:2] == key[:2] and ablation[k] == "full_graph"]  # fmt: skip
        cells = []
        for k in at:
            if k not in per:
                cells.append(f"d{k}: –")
                continue
            chars, images, n = per[k]
            ratio = (f", {chars / full[0][k][0]:.2f}x full_graph"
                     if full and k in full[0] and full[0][k][0] else "")  # fmt: skip
            cells.append(f"d{k}: {chars:,.0f} chars, {images:.0f} images ({n} eps){ratio}")
        lines.append(f"{bench} · {ablation[key]} · {reasoner} · {config[:8]}: " + "; ".join(cells))
    return lines


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", type=Path)
    parser.add_argument("--at", default="10,20,40", help="decisions, comma-separated")
    args = parser.parse_args(argv)
    at = [int(k) for k in args.at.split(",")]
    for folder in args.folders:
        if not (folder / "results.jsonl").is_file():
            raise SystemExit(f"{folder}: no results.jsonl (not a navprobe eval folder)")
        print("\n".join(report(folder, at)))


if __name__ == "__main__":
    main(sys.argv[1:])
