"""A user's first real run, through a strict emulation of each provider's chat
completions (tests/chat_emulation.py), driven through the real agent on a built-in
episode: OpenAI's reasoning and chat models, vLLM, Ollama, and servers without
json_schema (a 400 and, separately, a 500). Each run completes, in json_schema mode where
the server supports it and in JSON mode where it does not; a context-length 400 is a
final error naming the limit; every role's schema passes the strict rules every
provider takes."""

from __future__ import annotations

import pytest

from chat_emulation import ChatEmulation
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning import roles
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.model_settings import ModelOverrides, backend_config
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.reasoning.preflight import check_endpoint
from navprobe.reasoning.structured import strict_schema
from navprobe.sim.episodes import iter_episodes
from strict_schema_rules import CONSTRAINTS, strict_violations

CAM = CameraConfig(width=320, height=180)
KEY = "test-key"


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv("NAVPROBE_API_KEY", KEY)


@pytest.fixture(scope="module")
def episode():
    return next(iter_episodes("vln", 1, 21))


def _play(api: ChatEmulation, tmp_path, episode, model_file=None, **flags):
    config = backend_config(model_file, ModelOverrides(base_url=api.base_url, **flags))
    check_endpoint(config)
    backend = OpenAIBackend(config, sleep=lambda s: None)
    agent = NavProbeAgent(OpenAIReasoner(backend), AgentConfig(max_decisions=3),
                          lambda c: SensorDetector(c))  # fmt: skip
    try:
        metrics = run_one(BuiltinEnv(camera=CAM), episode, agent, tmp_path, {})
    finally:
        backend.close()
    return metrics, backend


@pytest.mark.parametrize(("profile", "model", "mode", "param"), [
    ("openai-reasoning", "gpt-5.5", "json_schema", "max_completion_tokens"),
    ("openai-reasoning", "gpt-5-mini", "json_schema", "max_completion_tokens"),
    ("openai-chat", "gpt-4.1-mini", "json_schema", "max_completion_tokens"),
    ("vllm", "Qwen/Qwen2.5-VL-7B-Instruct", "json_schema", "max_tokens"),
    ("ollama", None, "json_schema", "max_tokens"),
    ("no-json-schema-400", None, "json_object", "max_tokens"),
    ("no-json-schema-500", None, "json_object", "max_tokens"),
])  # fmt: skip
def test_a_first_run_completes_on_every_provider(tmp_path, episode, profile, model, mode, param):
    with ChatEmulation(profile, model=model, stop_at=2) as api:
        metrics, backend = _play(api, tmp_path, episode, model=api.model)
    assert not api.failures and metrics["ended_by"] != "error", metrics["error"]
    assert metrics["decisions"] >= 2 and backend.structured == mode
    assert {s.structured for s in api.served} == {mode}
    assert {s.token_param for s in api.served} == {param}
    assert not any(s.limit_ignored for s in api.served)
    format_refusals = [r for r in api.refusals if "json_schema" in r.message]
    assert len(format_refusals) == (1 if mode == "json_object" else 0) == len(api.refusals)


def test_the_papers_model_file_on_gpt_5_5(tmp_path, episode):
    with ChatEmulation("openai-reasoning") as api:
        metrics, _ = _play(api, tmp_path, episode, "paper")
    assert metrics["ended_by"] != "error" and not api.refusals, api.refusals
    efforts = {(s.role, s.reasoning_effort) for s in api.served}
    assert ("ExecutiveReply", "xhigh") in efforts and ("SkillReply", "xhigh") in efforts
    assert ("PlaceMemoryReply", "medium") in efforts
    calls = [c for step in read_trace(tmp_path) for c in step["model_calls"]]
    assert all(c["reasoning_tokens"] for c in calls)
    assert all(c["completion_tokens"] > c["reasoning_tokens"] for c in calls)
    served = [s.usage["prompt_tokens_details"]["cached_tokens"] for s in api.served]
    assert [c["cached_tokens"] for c in calls] == served and any(served)  # as reported


def test_a_reply_cut_by_reasoning_is_retried_with_a_limit_kept_for_the_role(tmp_path, episode):
    with ChatEmulation("openai-reasoning", reasoning_tokens=900) as api:
        metrics, backend = _play(api, tmp_path, episode, model="gpt-5.5", max_tokens=800)
    assert metrics["ended_by"] != "error", metrics["error"]
    cut = [s for s in api.served if s.finish_reason == "length"]
    assert cut and {s.token_value for s in cut} == {800}
    for schema in {s.role for s in cut}:  # each role is cut once, then asks for 1600
        sent = [s.token_value for s in api.served if s.role == schema]
        assert sent[0] == 800 and set(sent[1:]) == {1600}, (schema, sent)
    assert backend.max_tokens("place_memory") == 1600


def test_a_context_length_400_is_a_final_error_naming_the_limit(tmp_path, episode):
    with ChatEmulation("vllm", max_model_len=3000) as api:
        metrics, _ = _play(api, tmp_path, episode, model=api.model, max_tokens=2048)
    assert metrics["ended_by"] == "error" and metrics["error_kind"] == "model"
    assert "maximum context length is 3000" in metrics["error"]
    assert len(api.refusals) == 1  # final: not retried


REPLIES = [roles.InitialAgendaReply, roles.LandmarkCategoriesReply, roles.PlaceMemoryReply,
           roles.ExecutiveReply, roles.EkmReply, roles.SkillReply, roles.GrounderReply]  # fmt: skip


@pytest.mark.parametrize("reply", REPLIES, ids=lambda r: r.__name__)
def test_every_roles_schema_passes_the_strict_rules(reply):
    assert strict_violations(strict_schema(reply)) == []


FINE_TUNED_REFUSE = CONSTRAINTS | {"minLength", "maxLength"}


def _keywords(node) -> set[str]:
    """Every schema keyword used in `node`, at any depth (property and definition names
    are not keywords)."""
    if isinstance(node, list):
        return set().union(*(_keywords(v) for v in node))
    if not isinstance(node, dict):
        return set()
    found = set(node)
    for key, value in node.items():
        named = key in ("properties", "$defs") and isinstance(value, dict)
        for child in value.values() if named else [value]:
            found |= _keywords(child)
    return found


@pytest.mark.parametrize("reply", REPLIES, ids=lambda r: r.__name__)
def test_no_schema_carries_a_keyword_fine_tuned_models_refuse(reply):
    """OpenAI's structured-outputs guide: fine-tuned models do not support minLength,
    maxLength, pattern, format, minimum, maximum, minItems, maxItems (nor the other
    type-specific bounds); the pydantic model still validates every reply."""
    keywords = _keywords(strict_schema(reply))
    assert not keywords & FINE_TUNED_REFUSE
    assert "type" in keywords and "required" in keywords  # the walk sees the schema


def test_a_model_alone_sends_the_papers_limits_per_role_and_fits_in_one_attempt(tmp_path, episode):
    # The emulated gpt-5 reasons 800 tokens at medium effort and 2000 at high: the
    # executive and skill policy (the paper's xhigh, high on gpt-5) would not fit in
    # 1024; with the paper's limits every role fits at once.
    with ChatEmulation("openai-reasoning", model="gpt-5") as api:
        metrics, _ = _play(api, tmp_path, episode, model="gpt-5")
    assert metrics["ended_by"] != "error", metrics["error"]
    sent = {(s.role, s.token_value) for s in api.served}
    assert ("ExecutiveReply", 8192) in sent and ("GrounderReply", 4096) in sent
    assert not [s for s in api.served if s.finish_reason == "length"]
    assert ("ExecutiveReply", "high") in {(s.role, s.reasoning_effort) for s in api.served}


def test_a_role_still_cut_off_at_the_cap_names_the_flag(tmp_path, episode):
    with ChatEmulation("openai-reasoning", model="gpt-5", reasoning_tokens=5000) as api:
        metrics, _ = _play(api, tmp_path, episode, model="gpt-5", max_tokens=1000)
    assert metrics["ended_by"] == "error" and "--max-tokens" in metrics["error"]
