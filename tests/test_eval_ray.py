"""The Ray executor on a local cluster (num_cpus=2): same rows as the local executor."""

from __future__ import annotations

import dataclasses

import pytest

from eval_fixtures import small_settings, vln_episodes
from navprobe.core.trace_file import read_trace
from navprobe.eval.executors import LocalExecutor, RayExecutor
from navprobe.eval.runner import evaluate

pytestmark = pytest.mark.slow  # a local Ray cluster starts for each test

pytest.importorskip("ray")

# Wall-clock fields: everything else in a row or a trace step must match.
TIMING = {"wall_s", "finished_at", "agent_s", "model_s", "env_s", "latency_s", "total_s"}


def _strip(value):
    if isinstance(value, dict):
        return {k: _strip(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [_strip(v) for v in value]
    return value


def _run(executor, out):
    settings = [small_settings(out)]
    try:
        rows = evaluate(settings, vln_episodes(2), 2, out, executor).written
    finally:
        executor.close()
    return {(r["run"], r["episode_key"]): r for r in rows}


def test_ray_and_local_executors_give_identical_results(tmp_path):
    ray_rows = _run(RayExecutor(workers=2), tmp_path / "ray")
    local_rows = _run(LocalExecutor(workers=2), tmp_path / "local")
    assert ray_rows.keys() == local_rows.keys() and len(ray_rows) == 4
    for key, row in ray_rows.items():
        assert row["status"] == "done"
        assert _strip(row) == _strip(local_rows[key])
        ray_steps = read_trace(tmp_path / "ray" / row["folder"])
        local_steps = read_trace(tmp_path / "local" / row["folder"])
        assert _strip(ray_steps) == _strip(local_steps)


def test_ray_records_a_failing_episode_and_goes_on(tmp_path):
    good = vln_episodes(1)
    bad = dataclasses.replace(good[0], episode_id="x", scene_id="builtin/house_s5_f9")
    executor = RayExecutor(workers=2)
    try:
        rows = evaluate([small_settings(tmp_path)], (bad, *good), 1, tmp_path, executor).written
    finally:
        executor.close()
    assert {r["episode_id"]: r["status"] for r in rows} == {"x": "error", "0": "done"}
