"""Ablation minus `full`, episode by episode, with a paired bootstrap 95% interval.

Configurations of one evaluation run the same episodes with the same seeds, so an
episode's two results differ only by the configuration. Per episode, each side's value
is its mean over the runs it has (in the tables' units: percent); the pair's difference
is other - base. The interval is the 2.5th and 97.5th percentile of the mean difference
over `resamples` bootstrap resamples of the episodes (fixed seed: the same rows give
the same interval). Error episodes count as failures in the success-based metrics and
are left out of nDTW, as in the result tables.
"""

from __future__ import annotations

import statistics
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navprobe.eval.results import Group, ablation_rank
from navprobe.eval.tables import Metric, metrics_for, run_value, table_slug
from navprobe.viz.table_model import Cell, Num, Table

RESAMPLES = 2000
NOTE = (
    "Δ = configuration - full, in percentage points, mean over the episodes both ran "
    "(each side averaged over its runs first); 95% CI: paired bootstrap over episodes "
    f"({RESAMPLES} resamples). An interval that holds 0 shows no difference at this size."
)


@dataclass(frozen=True)
class PairedDifference:
    """The mean paired difference, its bootstrap 95% interval and the number of pairs."""

    mean: float
    low: float
    high: float
    pairs: int


def episode_values(group: Group, metric: Metric) -> dict[str, float]:
    """Per episode key, `metric` (×100 if a percentage) averaged over the group's runs."""
    per_episode: dict[str, list[float]] = {}
    for row in group.rows:
        value = run_value([row], metric)
        if value is not None:
            per_episode.setdefault(row["episode_key"], []).append(value)
    return {key: statistics.fmean(v) for key, v in per_episode.items()}


def paired_difference(
    base: dict[str, float], other: dict[str, float], resamples: int = RESAMPLES, seed: int = 0
) -> PairedDifference | None:
    """other - base over the episodes both hold; None when they share none."""
    keys = sorted(base.keys() & other.keys())
    if not keys:
        return None
    diff = np.array([other[k] - base[k] for k in keys])
    picks = np.random.default_rng(seed).integers(0, len(diff), (resamples, len(diff)))
    low, high = np.percentile(diff[picks].mean(axis=1), [2.5, 97.5])
    return PairedDifference(float(diff.mean()), float(low), float(high), len(keys))


def difference_table(benchmark: str, groups: Sequence[Group]) -> Table | None:
    """Every configuration against each `full` of the same reasoner; None when no
    benchmark group has a `full` and another configuration of its reasoner."""
    metrics = [m for m in metrics_for(groups[0].kind) if m.percent]
    pairs = [(b, g) for b in groups if b.ablation == "full" for g in groups
             if g is not b and g.reasoner == b.reasoner]  # fmt: skip
    if not pairs:
        return None
    several = len({b.config_hash for b, _ in pairs}) > 1
    header = ["configuration", "against", "pairs"]
    for m in metrics:
        header += [f"Δ{m.name}", f"Δ{m.name} 95% CI"]
    rows = [_row(b, g, metrics, several) for b, g in sorted(pairs, key=_order)]
    title = f"{benchmark}: difference from full, paired over episodes"
    return Table(f"differences_{table_slug(benchmark)}", title, header, rows, NOTE)


def differences_summary(groups: Sequence[Group]) -> list[dict]:
    """The difference table of one benchmark's groups as data: per pair of
    configurations, each metric's mean difference, interval (percentage points) and
    pair count."""
    out = []
    for base in (g for g in groups if g.ablation == "full"):
        for other in (g for g in groups if g is not base and g.reasoner == base.reasoner):
            out.append({"base": base.config_hash, "configuration": other.config_hash,
                        "ablation": other.ablation,
                        "metrics": _differences(base, other)})  # fmt: skip
    return out


def _differences(base: Group, other: Group) -> dict[str, dict | None]:
    found = {}
    for m in (m for m in metrics_for(base.kind) if m.percent):
        d = paired_difference(episode_values(base, m), episode_values(other, m))
        found[m.name] = None if d is None else vars(d)
    return found


def _row(base: Group, other: Group, metrics: list[Metric], several: bool) -> list[Cell]:
    against = f"full · {base.config_hash[:8]}" if several else "full"
    cells: list[Cell] = [other.label, against, None]
    for m in metrics:
        d = paired_difference(episode_values(base, m), episode_values(other, m))
        cells[2] = d.pairs if d is not None else cells[2]
        cells += [None, None] if d is None else [Num(d.mean), f"[{d.low:+.1f}, {d.high:+.1f}]"]
    return cells


def _order(pair: tuple[Group, Group]) -> tuple:
    base, other = pair
    return (base.config_hash, ablation_rank(other.ablation), other.config_hash)
