"""`navprobe report`: tables, retrieval analysis, labellers and costs from a hand-written
evaluation folder whose numbers are computed by hand below."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fake_openai_server import FakeOpenAIServer, error, reply
from navprobe.cli.main import app
from navprobe.eval.label_store import LABELS_FILE, LabelStore, QueryLabel
from navprobe.eval.labeller import RuleLabeller, rule_matches
from navprobe.eval.report import build_report
from navprobe.eval.report_writers import latex_escape, to_csv, to_latex, to_markdown
from navprobe.eval.results import group_results, read_results
from navprobe.eval.retrieval_analysis import dimension_shares, retrieval_stats
from navprobe.viz.table_model import Table, cell_text

TURN = "verify sg2 'turn around'"  # action
BED = "is landmark_3 really a bed?"  # landmark
SOFA = "did I pass the sofa before turning left?"  # action, spatial, landmark
KITCHEN = "Is the kitchen to the right of the stairs?"  # spatial, landmark
# (episode, run) -> decision queries: one list of round queries per decision
TRACES = {
    ("1", 0): [[], [TURN, BED], []],
    ("2", 0): [[], [SOFA]],
    ("1", 1): [[], [TURN]],
    ("2", 1): [[]],
    ("3", 1): [[], [], [KITCHEN]],
}
VLN = ("ne", "osr", "success", "spl", "ndtw", "sdtw")
# config aaa (full), (episode, run) -> NE, OSR, SR, SPL, nDTW, SDTW; episode 3 of run 0 is an error
METRICS = {
    ("1", 0): (1.0, 1, 1, 0.8, 0.9, 0.9),
    ("2", 0): (4.0, 1, 0, 0.0, 0.5, 0.0),
    ("1", 1): (2.0, 1, 1, 0.6, 0.7, 0.7),
    ("2", 1): (0.5, 1, 1, 0.9, 0.8, 0.8),
    ("3", 1): (6.0, 0, 0, 0.0, 0.3, 0.0),
}
# by hand: SR runs 1/3, 2/3 -> 50.0 ± 23.6; SPL 26.67, 50.0 -> 38.3 ± 16.5; OSR 66.7 ± 0.0;
# NE (error left out) 2.5, 2.833 -> 2.67 ± 0.24; nDTW 70, 60 -> 65.0 ± 7.1;
# SDTW 30, 50 -> 40.0 ± 14.1
FULL_ROW = ["50.0 ± 23.6", "38.3 ± 16.5", "66.7 ± 0.0", "2.67 ± 0.24", "65.0 ± 7.1", "40.0 ± 14.1"]
CALLS = {("1", 0): 2, ("2", 0): 4, ("3", 0): 0, ("1", 1): 2, ("2", 1): 2, ("3", 1): 2}
PRICE = {("1", 0): 0.01, ("2", 0): 0.03, ("3", 0): 0.0, ("1", 1): 0.01, ("2", 1): 0.01,
         ("3", 1): 0.01}  # fmt: skip


def _costs(calls: int, price: float | None) -> dict:
    role = {"calls": calls, "prompt_tokens": 50 * calls, "completion_tokens": 5 * calls,
            "cache_hits": 0, "errors": 0, "latency_s": 0.1}  # fmt: skip
    return {"by_role": {"executive": role}, "calls": calls, "prompt_tokens": 50 * calls,
            "completion_tokens": 5 * calls, "price_usd": price}  # fmt: skip


def _row(config: str, ablation: str, episode: str, run: int, metrics=None, **extra) -> dict:
    row = {"config_hash": config * 4, "run": run, "ablation": ablation, "reasoner": "scripted",
           "model": None, "dataset": "d.json.gz", "benchmark": "R2R-CE", "kind": "vln",
           "episode_key": f"s#{episode}", "episode_id": episode, "scene_id": "s",
           "status": "done" if metrics else "error", "error": None if metrics else "boom",
           "folder": f"{config}/{run}/{episode}", "costs": _costs(0, None)}  # fmt: skip
    if metrics:
        row |= dict(zip(VLN, (float(v) for v in metrics), strict=True))
    return row | extra


def _trace(folder: Path, decisions: list[list[str]]) -> None:
    folder.mkdir(parents=True)
    steps = [{"decision": -1, "retrieval_rounds": [], "model_calls": []}]
    for k, queries in enumerate(decisions):
        rounds = [{"query": q, "items": [["n1", ["landmarks"]]], "conclusion": {}, "images": 1}
                  for q in queries]  # fmt: skip
        steps.append({"decision": k, "retrieval_rounds": rounds, "ekm_ops": [], "model_calls": []})
    (folder / "trace.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))


def _lines(rows: list[dict]) -> str:
    return "".join(json.dumps(r) + "\n" for r in rows)


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """2 runs x 3 episodes of `full` (one error, one retried error), 1 x 1 of two ablations."""
    rows = [
        _row("b", "no_ekm", "1", 0, (3.0, 1, 1, 0.5, 0.6, 0.6)),
        _row("c", "no_task_state", "1", 0, (5.0, 0, 0, 0.0, 0.2, 0.0)),
        _row("a", "full", "1", 0, costs=_costs(9, 9.0)),  # an error retried below: last wins
    ]
    for (episode, run), calls in CALLS.items():
        costs = _costs(calls, PRICE[(episode, run)])
        rows.append(_row("a", "full", episode, run, METRICS.get((episode, run)), costs=costs))
    (tmp_path / "results.jsonl").write_text(_lines(rows))
    for key, decisions in TRACES.items():
        _trace(tmp_path / "a" / str(key[1]) / key[0], decisions)
    _trace(tmp_path / "b" / "0" / "1", [[], []])  # config c has no trace on disk
    return tmp_path


def _table(tables: list[Table], slug: str) -> Table:
    return next(t for t in tables if t.slug == slug)


def _texts(table: Table, first: str) -> list[str]:
    return [cell_text(c) for c in next(r for r in table.rows if r[0].startswith(first))]


# -- results -------------------------------------------------------------------------------
def test_results_last_wins_and_groups(folder):
    results = read_results(folder)
    assert len(results.rows) == 8 and results.warnings == []
    groups = group_results(results.rows)
    assert [g.ablation for g in groups] == ["full", "no_task_state", "no_ekm"]
    retried = next(r for r in groups[0].rows if r["run"] == 0 and r["episode_id"] == "1")
    assert retried["status"] == "done" and retried["success"] == 1.0


def test_torn_last_line_is_skipped_with_a_warning(folder):
    with (folder / "results.jsonl").open("a") as f:
        f.write('{"config_hash": "aaaa", "ru')
    results = read_results(folder)
    assert len(results.rows) == 8
    assert len(results.warnings) == 1 and "results.jsonl:10: skipped a torn" in results.warnings[0]


@pytest.mark.parametrize(
    ("line", "words"),
    [("not json", "not valid JSON"), ("[1, 2]", "expected a JSON object"),
     ('{"config_hash": "x"}', "field 'run' must be a int")],
)  # fmt: skip
def test_corrupt_line_names_file_and_line(folder, line, words):
    text = (folder / "results.jsonl").read_text().splitlines(keepends=True)
    (folder / "results.jsonl").write_text(text[0] + line + "\n" + "".join(text[1:]))
    with pytest.raises(ValueError, match=rf"results\.jsonl:2: {words}"):
        read_results(folder)


# -- result and ablation tables ------------------------------------------------------------
def test_results_table_matches_hand_computed_values(folder):
    report = build_report(folder, RuleLabeller())
    table = _table(report.tables, "results_r2r_ce")
    assert table.header == ["configuration", "NE", "OSR", "SR", "errors", "SPL", "nDTW", "SDTW",
                            "runs", "episodes/run"]  # fmt: skip
    row = _texts(table, "full")
    by_name = dict(zip(table.header, row, strict=True))
    assert [by_name[n] for n in ("SR", "SPL", "OSR", "NE", "nDTW", "SDTW")] == FULL_ROW
    assert (by_name["runs"], by_name["episodes/run"], by_name["errors"]) == ("2", "3", "1")
    assert _texts(table, "no_ekm")[1:4] == ["3.00 ± –", "100.0 ± –", "100.0 ± –"]
    assert _texts(table, "paper")[1:6] == ["3.45", "78.0", "71.7", "–", "55.8"]


def test_ablation_table_follows_spec_order_with_paper_columns(folder):
    table = _table(build_report(folder, RuleLabeller()).tables, "ablation_r2r_ce")
    assert [r[0] for r in table.rows] == ["full", "no_task_state", "no_ekm"]
    assert table.header[-4:] == ["paper NE", "paper OSR", "paper SR", "paper SPL"]
    assert _texts(table, "no_task_state")[-4:] == ["3.94", "72.0", "63.3", "51.4"]
    assert _texts(table, "no_ekm")[-2:] == ["65.0", "51.1"]


def test_single_ablation_has_no_ablation_table(folder):
    rows = [r for r in read_results(folder).rows if r["ablation"] == "full"]
    (folder / "results.jsonl").write_text(_lines(rows))
    slugs = [t.slug for t in build_report(folder, RuleLabeller()).tables]
    assert slugs == ["results_r2r_ce", "retrieval", "costs"]


# -- retrieval analysis --------------------------------------------------------------------
def test_retrieval_counts_on_hand_written_traces(folder):
    report = build_report(folder, RuleLabeller())
    table = _table(report.tables, "retrieval")
    row = dict(zip(table.header, _texts(table, "R2R-CE · full"), strict=True))
    # 11 decisions, 4 retrieve (36.36 %); 6 after the first ones, 4 retrieve (66.67 %); 5 rounds
    counts = (row["episodes"], row["decisions"], row["rounds"], row["queries"])
    assert counts == ("5", "11", "1.25", "5")
    assert (row["retrieve %"], row["retrieve % (excl. first)"]) == ("36.36", "66.67")
    # TURN, BED, SOFA, TURN, KITCHEN: action 3/5, spatial 2/5, landmark 3/5, >= 2 dims 2/5
    shares = [row[k] for k in ("action %", "spatial %", "landmark %", "≥2 dims %")]
    assert shares == ["60.00", "40.00", "60.00", "40.00"]
    assert _texts(table, "paper")[3:6] == ["46.71", "53.79", "1.82"]
    assert any("c/0/1" in w and "trace left out" in w for w in report.warnings)
    assert "rules" in table.note


def test_dimension_shares_leave_unlabelled_queries_out():
    rounds = [{"query": "a"}, {"query": "b"}]
    steps = [{"decision": 0, "retrieval_rounds": []}, {"decision": 1, "retrieval_rounds": rounds}]
    stats = retrieval_stats([steps])
    labels = {"a": QueryLabel(frozenset({"action", "spatial"})), "b": QueryLabel(None, "bad")}
    shares = dimension_shares(stats.queries, labels)
    assert (stats.share, stats.share_later, stats.mean_rounds) == (50.0, 100.0, 2.0)
    assert (shares.labelled, shares.unlabelled, shares.multi) == (1, 1, 100.0)
    assert shares.shares == {"action": 100.0, "spatial": 100.0, "landmark": 0.0}


@pytest.mark.parametrize(
    ("query", "dims"),
    [
        (TURN, {"action"}),
        (BED, {"landmark"}),
        (SOFA, {"action", "spatial", "landmark"}),
        (KITCHEN, {"spatial", "landmark"}),
        ("verify sg3 'go into the bedroom'", {"action", "landmark"}),
        ("which way did the move from n3 lead?", {"action", "spatial"}),
        ("is n4 upstairs?", {"spatial"}),
        ("summarise n2", set()),
    ],
)
def test_rule_labeller(query, dims):
    assert set(rule_matches(query)) == dims
    assert RuleLabeller().label([query])[query].dimensions == dims


# -- model labeller -----------------------------------------------------------------------
def _labels(base_url: str, folder: Path):
    args = ["report", str(folder), "--labeller", "model", "--model", "fake-model",
            "--base-url", base_url, "--force"]  # fmt: skip
    return CliRunner().invoke(app, args)


def test_model_labeller_bad_reply_and_label_cache(folder):
    action = {"action_execution": True, "spatial_relation": False, "landmark_identification": False}
    both = {"action_execution": False, "spatial_relation": True, "landmark_identification": True}
    with FakeOpenAIServer() as server:
        server.script(reply(action), *[reply("not json")] * 3, reply(both), reply(both))
        res = _labels(server.base_url, folder)
        assert res.exit_code == 0, res.output
        asked = [next(q for q in (TURN, BED, SOFA, KITCHEN) if f"Query: {q}" in json.dumps(r.body))
                 for r in server.requests]  # fmt: skip
        assert len(asked) == 6 and len(set(asked)) == 4  # 1 + 3 attempts of the bad one + 2
        sent = len(server.requests)
        again = _labels(server.base_url, folder)
        assert again.exit_code == 0 and len(server.requests) == sent  # the second report is free
    lines = [json.loads(x) for x in (folder / LABELS_FILE).read_text().splitlines()]
    got = {x["query"]: (x["dimensions"], x["error"]) for x in lines}
    assert len(lines) == 4 and got[asked[0]] == (["action"], None)
    assert got[asked[1]][0] is None and "no valid reply in 3 attempts" in got[asked[1]][1]
    assert got[asked[4]] == (["landmark", "spatial"], None)
    assert "model fake-model" in res.stdout
    tables = (folder / "report" / "retrieval.csv").read_text()
    assert "fake-model" in (folder / "report" / "tables.md").read_text() and tables


def test_model_unreachable_leaves_queries_unlabelled_and_unrecorded(folder):
    with FakeOpenAIServer() as server:
        server.script(error(401, "bad key"))
        res = _labels(server.base_url, folder)
        assert res.exit_code == 0, res.output
        assert len(server.requests) == 1  # the other queries are not asked
    assert not (folder / LABELS_FILE).exists()  # the next report tries again
    row = (folder / "report" / "retrieval.csv").read_text().splitlines()[1].split(",")
    assert row[-1] == "5" and row[7] == ""  # 5 unlabelled, no action share


def test_label_store_survives_a_torn_line(tmp_path):
    path = tmp_path / LABELS_FILE
    store = LabelStore(path)
    store.put("model", "m", "q1", QueryLabel(frozenset({"action"})))
    with path.open("a") as f:
        f.write('{"labeller": "model", "mo')
    store = LabelStore(path)
    assert store.get("model", "m", "q1") == QueryLabel(frozenset({"action"}))
    store.put("model", "m", "q2", QueryLabel(None, "bad reply"))
    assert LabelStore(path).get("model", "m", "q2") == QueryLabel(None, "bad reply")
    assert LabelStore(path).get("rules", None, "q1") is None


# -- costs ---------------------------------------------------------------------------------
def test_cost_table_per_episode_and_per_run(folder):
    table = _table(build_report(folder, RuleLabeller()).tables, "costs")
    rows = [dict(zip(table.header, [cell_text(c) for c in r], strict=True)) for r in table.rows]
    full = [r for r in rows if "full" in r["configuration"]]
    assert [r["role"] for r in full] == ["executive", "all"]
    # calls 2, 4, 0 | 2, 2, 2 -> 2.0 per episode, 6 ± 0 per run; prompt tokens 50 per call
    assert (full[0]["calls/episode"], full[0]["calls/run"]) == ("2.0", "6 ± 0")
    assert (full[0]["prompt tok/episode"], full[0]["prompt tok/run"]) == ("100.0", "300 ± 0")
    # price 0.01 + 0.03 + 0 | 3 x 0.01: 0.07 / 6 per episode; 0.04, 0.03 per run
    assert (full[1]["USD/episode"], full[1]["USD/run"]) == ("0.0117", "0.0350 ± 0.0071")
    assert full[0]["USD/run"] == "–"


# -- writers and the command ---------------------------------------------------------------
def test_writers_hold_the_numbers(folder):
    tables = build_report(folder, RuleLabeller()).tables
    results = _table(tables, "results_r2r_ce")
    parsed = list(csv.DictReader(io.StringIO(to_csv(results))))
    full = next(r for r in parsed if r["configuration"].startswith("full"))
    got = (full["SR"], full["SR std"], full["NE"], full["errors"])
    assert got == ("50", "23.5702", "2.6667", "1")
    assert next(r for r in parsed if r["configuration"].startswith("paper"))["SR std"] == ""
    markdown = to_markdown(tables)
    assert "| " + " | ".join(_texts(results, "full")) + " |" in markdown
    latex = to_latex(tables)
    assert latex.count(r"\begin{tabular}") == len(tables) and r"\toprule" in latex
    assert r"50.0 $\pm$ 23.6" in latex and r"no\_ekm" in latex
    assert latex_escape("a_b & 5% ± –") == r"a\_b \& 5\% $\pm$ --"


def test_report_command_writes_every_file(folder, tmp_path):
    out = tmp_path / "elsewhere"
    res = CliRunner().invoke(app, ["report", str(folder), "--out", str(out)])
    assert res.exit_code == 0, res.output
    names = {p.name for p in out.iterdir() if not p.name.startswith(".")}  # not the bookkeeping
    assert names == {"tables.md", "tables.tex", "results_r2r_ce.csv", "ablation_r2r_ce.csv",
                     "differences_r2r_ce.csv",
                     "retrieval.csv", "costs.csv", "metrics.json"}  # fmt: skip
    assert "queries labelled by rules" in res.stdout and "trace left out" in res.stderr
    assert "Queries labelled by rules" in (out / "tables.md").read_text()


@pytest.mark.parametrize("case", ["missing", "no_results", "corrupt", "bad_labeller"])
def test_report_command_bad_input_is_one_line(tmp_path, case):
    args = ["report", str(tmp_path / "nowhere")]
    if case != "missing":
        args = ["report", str(tmp_path)]
    if case == "corrupt":
        (tmp_path / "results.jsonl").write_text("{}\n{}\n")
    if case == "bad_labeller":
        args += ["--labeller", "oracle"]
    res = CliRunner().invoke(app, args)
    err = res.stderr.strip()
    assert res.exit_code == 2 and err.startswith("error:") and "\n" not in err, err
    word = {"missing": "nowhere", "no_results": "results.jsonl", "corrupt": "results.jsonl:1",
            "bad_labeller": "--labeller"}[case]  # fmt: skip
    assert word in err


# -- the terminal --------------------------------------------------------------------------
def _printed(folder: Path, width: int) -> str:
    from rich.console import Console

    from navprobe.eval.console_tables import print_tables

    console = Console(width=width, file=io.StringIO(), emoji=False)
    print_tables(build_report(folder, RuleLabeller()).tables, console, "tables.md")
    return console.file.getvalue()


def test_terminal_parts_keep_the_role_errors_beside_sr_and_titles_whole(folder):
    from navprobe.eval.console_tables import keyed, short_keys, split

    tables = build_report(folder, RuleLabeller()).tables
    keys = short_keys(tables)
    costs = split(keyed(_table(tables, "costs"), keys), 80)
    assert len(costs) > 1 and all(p.header[:2] == ["config", "role"] for p in costs)
    first = split(keyed(_table(tables, "results_r2r_ce"), keys), 80)[0]
    assert first.header.index("errors") == first.header.index("SR") + 1
    text = _printed(folder, 80)
    for part in costs:  # each title on a line of its own, whole
        assert f"\n{part.title}\n" in text
    assert max(len(line) for line in text.splitlines()) <= 80


def test_report_says_first_which_configuration_has_fewer_rows_than_planned(folder):
    plan = {"benchmark": "R2R-CE", "ablation": "full", "config_hash": "a" * 4, "runs": 3,
            "episodes": ["s#1", "s#2", "s#3"]}  # fmt: skip
    where = folder / "episodes" / "R2R-CE" / "aaaa"
    where.mkdir(parents=True)
    (where / "plan.json").write_text(json.dumps(plan))
    warnings = build_report(folder, RuleLabeller()).warnings
    assert warnings[0] == ("R2R-CE · full · aaaa: 6 of the 9 planned episodes have a row "
                           "(3 episodes x 3 runs): its evaluation stopped early or is still "
                           "running; rerun the same `navprobe eval` command to finish "
                           "it")  # fmt: skip
    res = CliRunner().invoke(app, ["report", str(folder)])
    assert res.exit_code == 0 and res.stderr.startswith(f"warning: {warnings[0]}")
    assert f"> warning: {warnings[0]}" in (folder / "report" / "tables.md").read_text()
