"""Ablation minus full, paired over episodes, with a bootstrap 95% interval
(eval/paired.py): hand-computed differences, the interval's behaviour, the table in the
report and its figures in metrics.json."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navprobe.eval.console_tables import keyed, short_keys
from navprobe.eval.labeller import RuleLabeller
from navprobe.eval.paired import difference_table, episode_values, paired_difference
from navprobe.eval.report import build_report, write_report
from navprobe.eval.results import Group, group_results
from navprobe.eval.tables import OBJECTNAV_METRICS, ablation_table, results_table
from navprobe.viz.table_model import Num, Table, cell_text

SR = OBJECTNAV_METRICS[0]


def _row(config: str, ablation: str, episode: int, run: int, success: float | None) -> dict:
    row = {"config_hash": config * 8, "run": run, "ablation": ablation, "reasoner": "scripted",
           "model": None, "benchmark": "builtin-objectnav", "kind": "objectnav",
           "episode_key": f"s#{episode}", "episode_id": str(episode), "scene_id": "s",
           "status": "error" if success is None else "done", "error": None,
           "folder": f"{config}/{run}/{episode}", "costs": {}}  # fmt: skip
    if success is not None:
        row |= {"success": success, "spl": success / 2, "dtg": 1.0}
    return row


def _groups(rows: list[dict]) -> dict[str, Group]:
    return {g.ablation: g for g in group_results(rows)}


def test_the_difference_is_the_mean_of_per_episode_differences_averaged_over_runs():
    rows = [
        _row("a", "full", e, r, s)
        for e, r, s in [
            (0, 0, 1.0),
            (0, 1, 0.0),
            (1, 0, 1.0),
            (1, 1, 1.0),
            (2, 0, 0.0),
            (2, 1, 0.0),
        ]
    ]
    rows += [_row("b", "no_ekm", e, 0, s) for e, s in [(0, 0.0), (1, 1.0), (3, 1.0)]]
    g = _groups(rows)
    assert episode_values(g["full"], SR) == {"s#0": 50.0, "s#1": 100.0, "s#2": 0.0}
    d = paired_difference(episode_values(g["full"], SR), episode_values(g["no_ekm"], SR))
    assert d.pairs == 2  # episodes 0 and 1: the only ones both ran
    assert d.mean == pytest.approx(((0 - 50) + (100 - 100)) / 2)
    assert d.low <= d.mean <= d.high


def test_an_error_episode_is_a_failure_in_the_difference():
    rows = [_row("a", "full", 0, 0, 1.0), _row("b", "no_ekm", 0, 0, None)]
    g = _groups(rows)
    d = paired_difference(episode_values(g["full"], SR), episode_values(g["no_ekm"], SR))
    assert (d.pairs, d.mean) == (1, -100.0)


def test_the_interval_narrows_with_more_pairs_and_holds_zero_without_a_difference():
    rng = np.random.default_rng(3)
    few = {f"e{k}": float(v) for k, v in enumerate(rng.integers(0, 2, 20) * 100)}
    many = {f"e{k}": float(v) for k, v in enumerate(rng.integers(0, 2, 400) * 100)}
    flip = {k: 100.0 - v if int(k[1:]) % 2 else v for k, v in many.items()}
    same = paired_difference(few, few)
    assert (same.low, same.mean, same.high) == (0.0, 0.0, 0.0)
    wide = paired_difference(few, {k: 100.0 - v for k, v in few.items()})
    narrow = paired_difference(many, flip)
    assert wide.high - wide.low > narrow.high - narrow.low > 0
    assert narrow.low < 0 < narrow.high or abs(narrow.mean) > 5
    worse = paired_difference(many, {k: 0.0 for k in many})
    assert worse.high < 0  # every success lost: an interval clear of zero
    assert paired_difference(few, few, seed=1) == paired_difference(few, few, seed=1)


def test_no_shared_episodes_no_difference():
    assert paired_difference({"a": 1.0}, {"b": 1.0}) is None


def test_the_report_holds_the_difference_table_and_its_figures(tmp_path):
    rows = [_row("a", "full", e, 0, 1.0) for e in range(4)]
    rows += [_row("b", "no_retrieval_no_ekm", e, 0, float(e % 2)) for e in range(4)]
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    report = build_report(tmp_path, RuleLabeller())
    (table,) = [t for t in report.tables if t.slug == "differences_builtin_objectnav"]
    assert table.header == ["configuration", "against", "pairs", "ΔSR", "ΔSR 95% CI", "ΔSPL",
                            "ΔSPL 95% CI"]  # fmt: skip
    (row,) = table.rows
    assert [cell_text(c) for c in row[1:4]] == ["full", "4", "-50.0"]
    write_report(report, tmp_path / "out")
    data = json.loads((tmp_path / "out" / "metrics.json").read_text())
    (diff,) = data["benchmarks"]["builtin-objectnav"]["differences"]
    assert diff["ablation"] == "no_retrieval_no_ekm"
    assert diff["metrics"]["SR"]["mean"] == pytest.approx(-50.0)
    assert diff["metrics"]["SPL"]["mean"] == pytest.approx(-25.0)


def test_a_single_configuration_has_no_difference_table():
    g = _groups([_row("a", "full", 0, 0, 1.0)])
    assert difference_table("builtin-objectnav", list(g.values())) is None


def test_a_configuration_has_one_short_key_in_the_results_and_the_differences_tables():
    name = "no_task_state · scripted · 44b2699f"
    results = Table("results_builtin_vln", "builtin-vln: results", ["configuration", "SR"],
                    [[name, Num(1.0)]])  # fmt: skip
    differences = Table("differences_builtin_vln", "builtin-vln: difference from full",
                        ["configuration", "ΔSR"], [[name, Num(-1.0)]])  # fmt: skip
    keys = short_keys([results, differences])
    assert keys == {f"builtin-vln · {name}": "A"}
    assert keyed(differences, keys).rows[0][0] == "A"


def test_the_ablation_table_keys_each_configuration_as_the_results_table_does():
    rows = [
        _row(c, a, e, 0, 1.0)
        for c, a in (("a", "full"), ("b", "no_task_state"), ("c", "no_retrieval_no_ekm"))
        for e in (0, 1)
    ]
    groups = list(_groups(rows).values())
    results = results_table("builtin-objectnav", groups)
    ablations = ablation_table("builtin-objectnav", groups)
    keys = short_keys([results, ablations])
    assert len(keys) == 3  # one key per configuration, none for an ablation name alone
    assert [r[0] for r in keyed(ablations, keys).rows] == [r[0] for r in keyed(results, keys).rows]
    assert [r[0] for r in ablations.rows] == ["full", "no_task_state", "no_retrieval_no_ekm"]
