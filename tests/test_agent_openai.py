"""The agent on the OpenAI-compatible path, against a real local HTTP server.

The server plays a model: it answers each role validly from what the request says
(the role is read from the structured-output schema name), and injects scripted
faults: HTTP 500, 429 with Retry-After, a timeout, malformed JSON, a schema-invalid
agenda operation, a truncated reply and an unknown retrieval ref. None may crash the
run; each ends in a retry or a corrected reply. A cached run replays identically.
"""

from __future__ import annotations

import json

import pytest

from fake_model import ModelServer, model_answer, user_text
from fake_openai_server import Scripted, error, reply
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.cache import ResponseCache
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.reasoning.roles import ROLES
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)


def _bad_op(answer: dict) -> Scripted:
    return reply({**answer, "task_ops": [{"op": "fly", "subgoal_id": "sg1"}]})


def _unknown_ref(answer: dict) -> Scripted:
    if answer.get("retrieval"):
        answer = {
            **answer,
            "retrieval": {"query": "q", "items": [{"ref": "n9", "fields": ["rgb"]}]},
        }
    return reply(answer)


def _reasoner(server: ModelServer, cache: ResponseCache | None = None) -> OpenAIReasoner:
    role = RoleConfig(model="fake-model", max_tokens=800, timeout_s=0.6)
    config = BackendConfig(roles=dict.fromkeys(ROLES, role), base_url=server.base_url,
                           structured="json_schema", backoff_base_s=0.0)  # fmt: skip
    backend = OpenAIBackend(config, cache=cache, sleep=lambda s: None)
    return OpenAIReasoner(backend)


def _run(reasoner, folder, episode):
    agent = NavProbeAgent(reasoner, AgentConfig(max_decisions=3), lambda c: SensorDetector(c))
    return run_one(BuiltinEnv(camera=CAM), episode, agent, folder, {})


@pytest.fixture(scope="module")
def episode():
    return next(iter_episodes("vln", 1, seed=8))


def test_faults_end_in_retries_or_corrections_never_a_crash(tmp_path, episode, monkeypatch):
    monkeypatch.setenv("NAVPROBE_API_KEY", "sk-test-secret")
    faults = {
        1: error(500),  # initial agenda: server error, then success
        3: error(429, Retry_After="0"),  # landmark categories: rate limited
        5: reply("this is not json"),  # place memory: malformed JSON
        7: _bad_op,  # executive: schema-invalid agenda operation
        10: reply('{"action": ', finish_reason="length"),  # skill policy: truncated
        12: Scripted(200, {}, delay_s=1.5),  # grounder: timeout (role timeout 0.6 s)
    }
    with ModelServer(faults) as server:
        metrics = _run(_reasoner(server), tmp_path, episode)
    assert metrics["error"] is None, metrics
    steps = read_trace(tmp_path)
    kinds = {c["error_kind"] for s in steps for c in s["model_calls"] if c["error_kind"]}
    assert {"http", "json", "validation", "truncated", "timeout"} <= kinds
    assert metrics["stopped"] and metrics["ended_by"] == "stop"
    rounds = [r for s in steps for r in s["retrieval_rounds"]]
    assert rounds and rounds[0]["items"] == [["n0", ["rgb"]]] and rounds[0]["conclusion"]
    secret = "sk-test-secret"
    for path in tmp_path.rglob("*"):
        if path.is_file() and path.suffix in (".json", ".jsonl", ".txt"):
            assert secret not in path.read_text()


def test_an_unknown_retrieval_ref_is_fed_back_and_corrected(tmp_path, episode):
    with ModelServer() as probe:  # learn which request is the first retrieving executive call
        _run(_reasoner(probe), tmp_path / "probe", episode)
        first = next(i for i, r in enumerate(probe.requests, 1)
                     if model_answer(r.body).get("retrieval"))  # fmt: skip
    with ModelServer({first: _unknown_ref}) as server:
        metrics = _run(_reasoner(server), tmp_path / "run", episode)
        feedback = user_text(server.requests[first].body)
    assert metrics["error"] is None and metrics["stopped"]
    assert "n9" in feedback and "unknown" in feedback


def test_three_failed_attempts_record_the_episode_as_failed(tmp_path, episode):
    with ModelServer({1: error(500), 2: error(502), 3: error(503)}) as server:
        metrics = _run(_reasoner(server), tmp_path, episode)
    assert metrics["ended_by"] == "error" and "initial_agenda" in metrics["error"]
    assert "HTTP 503" in metrics["error"] and metrics["error_kind"] == "model"
    assert not metrics["stopped"] and metrics["decisions"] == 0


def test_a_cached_run_replays_identically_offline(tmp_path, episode):
    cache_file = tmp_path / "cache.sqlite"
    with ModelServer() as server:
        first = _run(_reasoner(server, ResponseCache(cache_file, "readwrite")), tmp_path / "a",
                     episode)  # fmt: skip
    replayed = _run(_reasoner(server, ResponseCache(cache_file, "replay")), tmp_path / "b", episode)
    assert replayed == first
    strip = {"agent_s", "total_s", "env_s", "model_s", "latency_s", "cache_hit"}  # timings

    def clean(steps):
        return json.loads(json.dumps(steps), object_hook=lambda d: {
            k: v for k, v in d.items() if k not in strip})  # fmt: skip

    a, b = read_trace(tmp_path / "a"), read_trace(tmp_path / "b")
    assert clean(a) == clean(b)
    assert all(c["cache_hit"] for s in b for c in s["model_calls"])
