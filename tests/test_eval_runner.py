"""The evaluation runner: one row per episode and run, resumable, failures recorded.

Episodes are real built-in episodes played by the scripted agent with a small camera
and a 3-decision budget, in spawned worker processes.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from eval_fixtures import die_on_episode_1, small_settings, vln_episodes
from navprobe.eval.costs import load_prices, trace_costs
from navprobe.eval.executors import LocalExecutor, check_ray_address, make_executor
from navprobe.eval.plan import EvalRequest, parse_ablations, parse_resolution, prepare
from navprobe.eval.result_log import TORN_SUFFIX, ResultLog, row_key
from navprobe.eval.results import read_results
from navprobe.eval.runner import CodeChanged, evaluate
from navprobe.provenance import code_digest, source_digest

pytestmark = pytest.mark.slow  # real evaluations in worker processes


def _rows(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]


def _evaluate(out: Path, settings, episodes, runs=2, workers=2, play=None, **kw):
    executor = LocalExecutor(workers) if play is None else LocalExecutor(workers, play)
    try:
        return evaluate(settings, episodes, runs, out, executor, **kw)
    finally:
        executor.close()


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """Two configurations x 2 runs x 3 episodes, evaluated once."""
    out = tmp_path_factory.mktemp("eval")
    settings = [small_settings(out), small_settings(out, "no_ekm")]
    outcome = _evaluate(out, settings, vln_episodes())
    return out, settings, outcome


def test_every_episode_run_and_configuration_is_one_row(finished):
    out, settings, outcome = finished
    rows = _rows(out)
    assert len(rows) == len(outcome.written) == 2 * 2 * 3
    assert len({row_key(r) for r in rows}) == 12
    assert {r["ablation"] for r in rows} == {"full", "no_ekm"}
    assert all(r["status"] == "done" and 0 <= r["spl"] <= 1 for r in rows)
    for s in settings:
        saved = json.loads((out / "configs" / f"{s.config_hash}.json").read_text())
        assert saved["agent"]["ablation"] == s.agent.ablation
    for r in rows:
        folder = out / r["folder"]
        assert json.loads((folder / "metrics.json").read_text())["success"] == r["success"]
        assert json.loads((folder / "config.json").read_text())["config_hash"] == r["config_hash"]


def test_runs_differ_in_seed_and_the_seed_is_stable(finished):
    out, _, _ = finished
    seeds: dict[str, dict[tuple[int, str], int]] = {}
    for r in _rows(out):
        seeds.setdefault(r["ablation"], {})[(r["run"], r["episode_key"])] = r["seed"]
    full = seeds["full"]
    assert len(set(full.values())) == len(full) == 6  # each run of each episode its own seed
    assert seeds["no_ekm"] == full  # the same seeds for every configuration


def test_a_second_call_runs_nothing_and_writes_nothing(finished):
    out, settings, _ = finished
    before = (out / "results.jsonl").read_bytes()
    again = _evaluate(out, settings, vln_episodes())
    assert again.written == [] and again.skipped == 12
    assert again.tally.done == 12
    assert (out / "results.jsonl").read_bytes() == before


def test_a_third_run_only_adds_the_missing_rows(finished, tmp_path):
    out, settings, _ = finished
    copy = tmp_path / "copy"
    copy.mkdir()
    (copy / "results.jsonl").write_bytes((out / "results.jsonl").read_bytes())
    settings = [dataclasses.replace(s, out=str(copy)) for s in settings[:1]]
    more = _evaluate(copy, settings, vln_episodes(), runs=3)
    assert [r["run"] for r in more.written] == [2, 2, 2]
    assert more.skipped == 6
    assert len(_rows(copy)) == 15


def test_a_failing_episode_is_a_row_with_its_error_and_the_batch_goes_on(tmp_path):
    good = vln_episodes(2)
    bad = dataclasses.replace(good[0], episode_id="x", scene_id="builtin/house_s5_f9")
    rows = _evaluate(tmp_path, [small_settings(tmp_path)], (bad, *good), runs=1).written
    status = {r["episode_id"]: r["status"] for r in rows}
    assert status == {"x": "error", "0": "done", "1": "done"}
    err = next(r for r in rows if r["status"] == "error")
    assert "not a built-in scene id" in err["error"] and "spl" not in err


def test_errors_are_kept_on_resume_unless_retried(tmp_path):
    ep = dataclasses.replace(vln_episodes(1)[0], scene_id="builtin/house_s5_f9")
    settings = [small_settings(tmp_path)]
    _evaluate(tmp_path, settings, (ep,), runs=1)
    assert _evaluate(tmp_path, settings, (ep,), runs=1).written == []
    folder = tmp_path / _rows(tmp_path)[0]["folder"]
    first = {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}
    retried = _evaluate(tmp_path, settings, (ep,), runs=1, retry_errors=True).written
    assert len(retried) == 1 and len(_rows(tmp_path)) == 2  # appended, nothing overwritten
    aside = folder.with_name(folder.name + ".superseded-1")  # the first run's folder, kept
    assert {p.name: p.read_bytes() for p in aside.iterdir() if p.is_file()} == first
    assert "error.txt" in first and (folder / "metrics.json").is_file()


def test_a_worker_that_dies_costs_a_retry_then_an_error_row(tmp_path):
    rows = _evaluate(tmp_path, [small_settings(tmp_path)], vln_episodes(3), runs=1,
                     play=die_on_episode_1).written  # fmt: skip
    status = {r["episode_id"]: r["status"] for r in rows}
    assert status == {"0": "done", "1": "error", "2": "done"}
    assert "died" in next(r["error"] for r in rows if r["episode_id"] == "1")


def test_a_torn_last_line_is_set_aside_and_whole_rows_are_kept(tmp_path):
    good = {"config_hash": "h", "run": 0, "episode_key": "s#1", "status": "done"}
    path = tmp_path / "results.jsonl"
    path.write_text(json.dumps(good) + "\n" + '{"config_hash": "h", "ru')
    log = ResultLog(tmp_path)
    assert log.rows() == [good] and log.torn_bytes == len('{"config_hash": "h", "ru')
    log.append({**good, "run": 1})
    log.close()
    assert [r["run"] for r in _rows(tmp_path)] == [0, 1]
    assert '"ru' in (tmp_path / ("results.jsonl" + TORN_SUFFIX)).read_text()


def test_a_whole_row_without_its_newline_is_kept(tmp_path):
    good = {"config_hash": "h", "run": 0, "episode_key": "s#1", "status": "done"}
    (tmp_path / "results.jsonl").write_text(json.dumps(good))
    log = ResultLog(tmp_path)
    log.append({**good, "run": 1})
    log.close()
    assert [r["run"] for r in _rows(tmp_path)] == [0, 1]


def test_costs_count_calls_per_role_and_price_only_what_was_sent(tmp_path):
    steps = [
        {"model_calls": [
            {"role": "executive", "model": "m", "prompt_tokens": 1000, "completion_tokens": 100},
            {"role": "executive", "model": "m", "prompt_tokens": 900, "completion_tokens": 50,
             "cache_hit": True},
            {"role": "skill", "model": "m", "prompt_tokens": 500, "completion_tokens": 20,
             "error_kind": "validation"},
        ]},
        {"model_calls": [{"role": "skill", "model": "m", "prompt_tokens": 400,
                          "completion_tokens": 30, "latency_s": 0.5}]},
    ]  # fmt: skip
    (tmp_path / "p.yaml").write_text("m: {prompt: 2.0, completion: 10.0}\n")
    costs = trace_costs(steps, load_prices(tmp_path / "p.yaml"))
    assert costs["by_role"]["executive"]["calls"] == 2
    assert costs["by_role"]["executive"]["cache_hits"] == 1
    assert costs["by_role"]["skill"]["errors"] == 1
    assert costs["prompt_tokens"] == 1900 and costs["completion_tokens"] == 150
    assert costs["price_usd"] == pytest.approx((1900 * 2.0 + 150 * 10.0) / 1e6)
    assert trace_costs(steps)["price_usd"] is None
    assert trace_costs(steps, {})["price_usd"] is None  # model not in the table: unknown


def test_cached_prompt_tokens_are_counted_and_priced_at_the_cached_rate(tmp_path):
    steps = [{"model_calls": [
        {"role": "executive", "model": "m", "prompt_tokens": 1000, "cached_tokens": 768,
         "completion_tokens": 100},
        {"role": "grounder", "model": "m", "prompt_tokens": 400, "completion_tokens": 10},
    ]}]  # fmt: skip
    (tmp_path / "p.yaml").write_text("m: {prompt: 2.0, cached_prompt: 0.2, completion: 10.0}\n")
    costs = trace_costs(steps, load_prices(tmp_path / "p.yaml"))
    assert costs["cached_tokens"] == 768 and costs["by_role"]["executive"]["cached_tokens"] == 768
    sent = (1000 - 768) * 2.0 + 768 * 0.2 + 400 * 2.0
    assert costs["price_usd"] == pytest.approx((sent + 110 * 10.0) / 1e6, abs=1e-6)  # rounded
    (tmp_path / "q.yaml").write_text("m: {prompt: 2.0, completion: 10.0}\n")  # no cached rate
    full = trace_costs(steps, load_prices(tmp_path / "q.yaml"))["price_usd"]
    assert full == pytest.approx((1400 * 2.0 + 110 * 10.0) / 1e6, abs=1e-6)


@pytest.mark.parametrize(
    "text, message",
    [("m: {prompt: -1, completion: 1}", "greater than or equal"), ("[1, 2", "not valid"),
     ("m: {prompt: 1}", "completion"), ("7", "expected")],
)  # fmt: skip
def test_bad_price_tables_are_one_line_errors(tmp_path, text, message):
    (tmp_path / "p.yaml").write_text(text)
    with pytest.raises(ValueError, match=message) as e:
        load_prices(tmp_path / "p.yaml")
    assert "\n" not in str(e.value) and "p.yaml" in str(e.value)


def test_option_parsing_refuses_bad_values():
    assert parse_ablations("full, no_ekm") == ["full", "no_ekm"]
    for bad in ("", "full,fly", "full,full"):
        with pytest.raises(ValueError, match="--ablation"):
            parse_ablations(bad)
    assert parse_resolution("640x360").width == 640
    for bad in ("640", "ax3", "8x8"):
        with pytest.raises(ValueError, match="--resolution"):
            parse_resolution(bad)
    with pytest.raises(ValueError, match="--executor"):
        make_executor("slurm", 1)
    with pytest.raises(ValueError, match="--ray-address needs"):
        make_executor("local", 1, "127.0.0.1:1")


def test_the_action_budget_is_a_hashed_setting_of_each_configuration(tmp_path):
    request = EvalRequest(dataset="builtin:vln:1:100", runs=1, out=tmp_path, max_actions=2000)
    plans = [prepare(request), prepare(dataclasses.replace(request, max_actions=500))]
    for plan in plans:
        plan.executor.close()
    longer, default = (p.settings[0] for p in plans)
    assert longer.agent.max_actions == 2000 and default.agent.max_actions == 500
    assert longer.config_hash != default.config_hash
    with pytest.raises(ValueError, match="--max-actions must be at least 1"):
        prepare(dataclasses.replace(request, max_actions=0))


def test_a_ray_address_that_does_not_answer_is_named():
    with pytest.raises(ValueError, match=r"'127\.0\.0\.1:9' does not answer"):
        check_ray_address("127.0.0.1:9", timeout_s=1.0)
    with pytest.raises(ValueError, match="HOST:PORT"):
        check_ray_address("nowhere")


def test_two_datasets_sharing_episode_keys_are_both_run(tmp_path):
    """Built-in VLN and ObjectNav sets share scene and episode ids; neither hides the other."""
    from navprobe.sim.episodes import iter_episodes

    vln = small_settings(tmp_path)
    objectnav = dataclasses.replace(vln, benchmark="builtin-objectnav")
    _evaluate(tmp_path, [vln], vln_episodes(1), runs=1)
    rows = _evaluate(tmp_path, [objectnav], tuple(iter_episodes("objectnav", 1, 100)),
                     runs=1).written  # fmt: skip
    assert len(rows) == 1 and rows[0]["kind"] == "objectnav"
    assert rows[0]["episode_key"] == _rows(tmp_path)[0]["episode_key"]  # the same key
    assert rows[0]["folder"] != _rows(tmp_path)[0]["folder"]


def _with_code(src: Path, dst: Path, code: str) -> None:
    """`src`'s results copied to `dst` as if the code `code` had written them."""
    dst.mkdir()
    rows = [{**r, "code": code} for r in _rows(src)]
    (dst / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))


def test_rows_record_the_code_and_a_resume_across_a_code_change_is_refused(finished, tmp_path):
    out, settings, _ = finished
    assert {r["code"] for r in _rows(out)} == {code_digest()}
    copy = tmp_path / "copy"
    _with_code(out, copy, "0123456789abcdef")
    moved = [dataclasses.replace(s, out=str(copy)) for s in settings]
    before = (copy / "results.jsonl").read_bytes()
    with pytest.raises(CodeChanged, match=r"12 of the 12 rows .*0123456789abcdef.*new --out"):
        _evaluate(copy, moved, vln_episodes())
    assert (copy / "results.jsonl").read_bytes() == before  # nothing run, nothing written
    mixed = _evaluate(copy, moved, vln_episodes(), allow_code_change=True)
    assert mixed.written == [] and mixed.skipped == 12
    warnings = read_results(copy).warnings
    assert warnings == []  # one version per configuration, if not this one
    rows = _rows(copy)
    rows[0]["code"] = "fedcba9876543210"
    (copy / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    (warning,) = read_results(copy).warnings
    assert "written by 2 versions of the code" in warning and rows[0]["ablation"] in warning


def test_the_source_digest_follows_source_and_prompt_bytes_only(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text("x = 1\n")
    (tmp_path / "pkg" / "p.md").write_text("prompt\n")
    first = source_digest(tmp_path / "pkg")
    (tmp_path / "pkg" / "a.cpython-311.pyc").write_bytes(b"\0")
    assert source_digest(tmp_path / "pkg") == first  # compiled files do not count
    (tmp_path / "pkg" / "p.md").write_text("prompt!\n")
    assert source_digest(tmp_path / "pkg") != first
