"""Model cost per configuration and role, from the `costs` of the result rows.

Per role (and "all"): calls, prompt tokens, the cached share of them (served from the
provider's prefix cache) and completion tokens as the mean per episode and the total
per run (mean ± sample std over runs). Price (USD) is shown on the "all" row
when every episode of the configuration has a `price_usd`; otherwise "–". Rows without
`costs` (an episode that could not start) count as episodes with no calls.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence

from navprobe.eval.results import Group, Row
from navprobe.eval.tables import over_runs
from navprobe.viz.table_model import Cell, Num, Table

COUNTS = ("calls", "prompt_tokens", "cached_tokens", "completion_tokens")
ALL = "all"


def role_totals(row: Row) -> dict[str, dict[str, float]]:
    """Calls and tokens per role of one episode, with the "all" totals."""
    costs = row.get("costs") or {}
    out = {
        role: {k: float(v.get(k) or 0) for k in COUNTS}
        for role, v in costs.get("by_role", {}).items()
    }
    out[ALL] = {k: float(costs.get(k) or 0) for k in COUNTS}
    return out


def group_cost_rows(group: Group) -> list[list[Cell]]:
    """The table rows of one configuration: one per role, then "all"."""
    runs = list(group.runs().values())
    by_run = [[role_totals(row) for row in rows] for rows in runs]
    episodes = [e for run in by_run for e in run]
    roles = [*sorted({r for e in episodes for r in e} - {ALL}), ALL]
    out: list[list[Cell]] = []
    for role in roles:
        per_episode = [
            Num(statistics.fmean(_count(e, role, k) for e in episodes), 1) for k in COUNTS
        ]
        per_run = [
            over_runs([sum(_count(e, role, k) for e in run) for run in by_run], 0) for k in COUNTS
        ]
        price = _prices(group.rows, runs) if role == ALL else (None, None)
        out.append([group.name, role, *per_episode, *per_run, *price])
    return out


def cost_table(groups: Sequence[Group]) -> Table:
    """Costs of every configuration."""
    header = ["configuration", "role", "calls/episode", "prompt tok/episode",
              "cached tok/episode", "completion tok/episode", "calls/run", "prompt tok/run",
              "cached tok/run", "completion tok/run", "USD/episode", "USD/run"]  # fmt: skip
    rows = [r for g in groups for r in group_cost_rows(g)]
    note = "Per episode: mean over episodes; per run: total, mean ± sample std over runs."
    return Table("costs", "Model calls and tokens", header, rows, note)


def _count(totals: dict[str, dict[str, float]], role: str, key: str) -> float:
    return totals.get(role, {}).get(key, 0.0)


def _prices(rows: Sequence[Row], runs: Sequence[Sequence[Row]]) -> tuple[Cell, Cell]:
    prices = [(r.get("costs") or {}).get("price_usd") for r in rows]
    if not prices or any(p is None for p in prices):
        return None, None
    per_run = over_runs([sum(r["costs"]["price_usd"] for r in run) for run in runs], 4)
    return Num(statistics.fmean(prices), 4), per_run
