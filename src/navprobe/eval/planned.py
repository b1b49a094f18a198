"""What each configuration of an evaluation was asked to play, and which of it has no row.

`navprobe eval` writes, for every configuration it runs, `plan.json` in the
configuration's episode folder (`episodes/<benchmark>/<hash>/`): its benchmark, ablation,
hash, runs and episode keys, replaced by each new `eval` on the folder. `report` reads
them back to say which configurations have fewer rows than planned (an evaluation
stopped early, or still running) before it prints any figure.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from navprobe.core.episode import EpisodeSpec
from navprobe.episodes.formats import episode_key
from navprobe.eval.jobs import RunSettings, config_folder
from navprobe.eval.result_log import row_key

PLAN_FILE = "plan.json"


def write_plans(out: Path, settings: Iterable[RunSettings], episodes: Sequence[EpisodeSpec],
                runs: int) -> None:  # fmt: skip
    """Each configuration's plan: `runs` runs of `episodes`."""
    keys = [episode_key(ep) for ep in episodes]
    for s in settings:
        path = Path(out) / config_folder(s.benchmark, s.config_hash) / PLAN_FILE
        path.parent.mkdir(parents=True, exist_ok=True)
        plan = {"benchmark": s.benchmark, "ablation": s.agent.ablation,
                "config_hash": s.config_hash, "runs": runs, "episodes": keys}  # fmt: skip
        path.write_text(json.dumps(plan, indent=1) + "\n", encoding="utf-8")


def shortfalls(folder: Path, rows: Iterable[dict[str, Any]]) -> list[str]:
    """One line per planned configuration of `folder` with fewer rows than its plan."""
    have = {row_key(r) for r in rows}
    lines = []
    for path in sorted(Path(folder).glob(f"episodes/*/*/{PLAN_FILE}")):
        plan = _read(path)
        if plan is None:
            lines.append(f"{path}: not a plan written by navprobe eval; its configuration "
                         "is not checked for missing rows")  # fmt: skip
            continue
        b, h = plan["benchmark"], plan["config_hash"]
        wanted = {(h, r, b, k) for r in range(plan["runs"]) for k in plan["episodes"]}
        found = len(wanted & have)
        if found < len(wanted):
            runs = f"{plan['runs']} run{'s' if plan['runs'] != 1 else ''}"
            lines.append(f"{b} · {plan['ablation']} · {h[:8]}: {found} of the {len(wanted)} "
                         f"planned episodes have a row ({len(plan['episodes'])} episodes x "
                         f"{runs}): its evaluation stopped early or is still running; rerun "
                         "the same `navprobe eval` command to finish it")  # fmt: skip
    return lines


def _read(path: Path) -> dict[str, Any] | None:
    """The plan in `path`, or None when it is not one."""
    try:
        plan = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    fields = {"benchmark": str, "ablation": str, "config_hash": str, "runs": int, "episodes": list}
    ok = isinstance(plan, dict) and all(isinstance(plan.get(k), t) for k, t in fields.items())
    return plan if ok else None
