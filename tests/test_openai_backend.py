"""The OpenAI-compatible backend against a real local HTTP server: every fault ends in a
retry, a corrected reply or a CallResult.error with a reason, never an exception."""

from __future__ import annotations

import base64
import json
import random
import socket
from typing import Literal

import cv2
import numpy as np
import pytest
from pydantic import BaseModel, Field, ValidationError

from fake_openai_server import FakeOpenAIServer, Scripted, error, reply
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.messages import Message

KEY = "sk-test-0123456789abcdef"
GOOD = {"steps": [{"direction": "left", "metres": 1.5}], "ref": "n1"}
INVALID = {"steps": [{"direction": "up", "metres": -1}], "ref": "n1"}


class Step(BaseModel):
    direction: Literal["left", "right", "forward"]
    metres: float = Field(ge=0)


class Plan(BaseModel):
    steps: list[Step]
    ref: str


@pytest.fixture(autouse=True)
def _no_keys(monkeypatch):
    for name in ("NAVPROBE_API_KEY", "OPENAI_API_KEY", "MY_KEY", "OPENAI_BASE_URL"):
        monkeypatch.delenv(name, raising=False)


@pytest.fixture
def server():
    with FakeOpenAIServer() as srv:
        yield srv


def backend_for(
    base_url: str, sleeps: list[float] | None = None, role: dict | None = None, **options
) -> OpenAIBackend:
    settings = {"model": "fake-model", "max_tokens": 256, "timeout_s": 2.0, **(role or {})}
    options.setdefault("structured", "json_schema")
    config = BackendConfig(
        base_url=base_url, roles={"planner": RoleConfig(**settings)}, backoff_base_s=0.5, **options
    )
    sleep = sleeps.append if sleeps is not None else (lambda _s: None)
    return OpenAIBackend(config, sleep=sleep, rng=random.Random(0))


def ask(backend: OpenAIBackend, *parts, check=None):
    messages = [Message.system("You plan routes."), Message.user(*(parts or ("Plan.",)))]
    return backend.call("planner", messages, Plan, check=check)


def last_user_text(request) -> str:
    return request.body["messages"][-1]["content"]


def kinds(result) -> list[str | None]:
    return [r.error_kind for r in result.records]


def test_valid_reply_and_its_record(server):
    server.script(reply(GOOD, usage=(123, 45)))
    result = ask(backend_for(server.base_url))
    assert result.ok and result.error is None
    assert result.reply == Plan.model_validate(GOOD)
    (rec,) = result.records
    assert (rec.role, rec.model, rec.attempt, rec.structured) == (
        "planner",
        "fake-model",
        1,
        "json_schema",
    )
    assert (rec.prompt_tokens, rec.completion_tokens, rec.finish_reason) == (123, 45, "stop")
    assert rec.latency_s > 0 and not rec.cache_hit and rec.error_kind is None
    assert len(rec.request_key) == 64 and rec.max_tokens == 256
    json.dumps(rec.to_dict())
    body = server.requests[0].body
    assert body["model"] == "fake-model" and body["max_tokens"] == 256
    assert "temperature" not in body and "reasoning_effort" not in body
    fmt = body["response_format"]
    assert fmt["type"] == "json_schema" and fmt["json_schema"]["strict"] is True
    assert fmt["json_schema"]["name"] == "Plan"
    schema = fmt["json_schema"]["schema"]
    assert schema["additionalProperties"] is False and schema["required"] == ["steps", "ref"]
    assert schema["$defs"]["Step"]["additionalProperties"] is False
    assert server.requests[0].headers["x-stainless-retry-count"] == "0"


def test_optional_parameters_are_sent_only_when_set(server):
    server.script(reply(GOOD))
    role = {"temperature": 0.2, "reasoning_effort": "low"}
    backend = backend_for(server.base_url, role=role, token_param="max_completion_tokens")
    assert ask(backend).ok
    body = server.requests[0].body
    assert body["temperature"] == 0.2 and body["reasoning_effort"] == "low"
    assert body["max_completion_tokens"] == 256 and "max_tokens" not in body


def test_server_error_then_success_retries_after_backoff(server):
    server.script(error(500), reply(GOOD))
    sleeps: list[float] = []
    result = ask(backend_for(server.base_url, sleeps))
    assert result.ok and kinds(result) == ["http", None] and len(server.requests) == 2
    assert "500" in result.records[0].error
    assert sleeps == [result.records[0].retry_delay_s] and 0.25 <= sleeps[0] <= 0.5


@pytest.mark.parametrize(("header", "cap", "expected"), [("7", 60.0, 7.0), ("120", 10.0, 10.0)])
def test_retry_after_is_honoured_and_capped(server, header, cap, expected):
    server.script(error(429, "slow down", Retry_After=header), reply(GOOD))
    sleeps: list[float] = []
    result = ask(backend_for(server.base_url, sleeps, retry_after_max_s=cap))
    assert result.ok and kinds(result) == ["http", None]
    assert sleeps == [expected]


@pytest.mark.parametrize("status", [408, 409, 503])
def test_other_transient_statuses_are_retried(server, status):
    server.script(error(status), reply(GOOD))
    assert ask(backend_for(server.base_url)).ok and len(server.requests) == 2


def test_backoff_grows_and_the_budget_ends_in_an_error(server):
    server.script(error(500), error(502), error(503), reply(GOOD))
    sleeps: list[float] = []
    result = ask(backend_for(server.base_url, sleeps))
    assert not result.ok and result.reply is None and len(server.requests) == 3
    assert "3 attempts" in result.error and "503" in result.error
    assert len(sleeps) == 2 and sleeps[1] > sleeps[0]


def test_backoff_is_capped(server):
    server.script(*[error(500)] * 5)
    sleeps: list[float] = []
    assert not ask(backend_for(server.base_url, sleeps, attempts=5, backoff_max_s=1.0)).ok
    assert len(sleeps) == 4 and sleeps[0] < 0.5 and max(sleeps) <= 1.0


def test_timeout_is_retried(server):
    server.script(reply(GOOD, delay_s=2.0), reply(GOOD))
    result = ask(backend_for(server.base_url, role={"timeout_s": 0.2}))
    assert result.ok and kinds(result) == ["timeout", None]
    assert "0.2" in result.records[0].error


def test_unreachable_server_is_an_error_not_an_exception():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    sleeps: list[float] = []
    result = ask(backend_for(f"http://127.0.0.1:{port}/v1", sleeps))
    assert not result.ok and kinds(result) == ["connection"] * 3 and len(sleeps) == 2


def test_client_errors_are_final(server):
    server.script(error(404, "no such model"), reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert not result.ok and len(server.requests) == 1
    assert "404" in result.error and "no such model" in result.error


@pytest.mark.parametrize(
    "bad",
    [
        Scripted(200, "<html>gateway</html>", content_type="text/plain"),
        Scripted(200, "<html>gateway</html>"),
        Scripted(200, {"choices": []}),
        reply(None),
    ],
    ids=["text-body", "non-json-body", "no-choices", "no-content"],
)
def test_broken_responses_are_retried(server, bad):
    server.script(bad, reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert result.ok and kinds(result)[0] in ("http", "empty") and len(server.requests) == 2


def test_malformed_json_gets_feedback(server):
    server.script(reply('{"steps": [,]'), reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert result.ok and kinds(result) == ["json", None]
    messages = server.requests[1].body["messages"]
    assert messages[-2] == {"role": "assistant", "content": '{"steps": [,]'}
    assert "Invalid JSON" in last_user_text(server.requests[1])
    assert messages[:-2] == server.requests[0].body["messages"]


def test_validation_errors_are_fed_back_precisely(server):
    server.script(reply(INVALID), reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert result.ok and result.reply.steps[0].direction == "left"
    feedback = last_user_text(server.requests[1])
    assert (
        "steps.0.direction: Input should be 'left', 'right' or 'forward' (got \"up\")" in feedback
    )
    assert "steps.0.metres: Input should be greater than or equal to 0 (got -1)" in feedback
    assert result.records[0].error in feedback


def test_budget_is_shared_by_transport_and_validation_errors(server):
    server.script(error(500), reply(INVALID), reply(INVALID), reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert not result.ok and len(server.requests) == 3
    assert kinds(result) == ["http", "validation", "validation"]
    assert "3 attempts" in result.error and "validation" in result.error


def test_truncated_reply_is_retried_with_more_tokens(server):
    server.script(reply('{"steps": [', finish_reason="length"), reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert result.ok and kinds(result) == ["truncated", None]
    first, second = result.records
    assert first.finish_reason == "length" and "max_tokens=512" in first.error
    assert second.max_tokens == 512 and server.requests[1].body["max_tokens"] == 512
    assert server.requests[1].body["messages"] == server.requests[0].body["messages"]


def test_more_tokens_are_capped_and_a_reply_cut_at_the_cap_names_the_flag(server):
    server.script(*[reply("{", finish_reason="length")] * 3)
    result = ask(backend_for(server.base_url, max_tokens_cap=300))
    assert not result.ok and kinds(result) == ["truncated"] * 2  # no third, doomed attempt
    assert [r.body["max_tokens"] for r in server.requests] == [256, 300]
    assert "cut off at max_tokens=300" in result.error and "--max-tokens" in result.error


def test_semantic_check_is_fed_back_within_the_budget(server):
    def known_ref(plan: Plan) -> str | None:
        return None if plan.ref == "n1" else f"unknown retrieval ref {plan.ref}"

    server.script(reply({**GOOD, "ref": "n9"}), reply(GOOD))
    result = ask(backend_for(server.base_url), check=known_ref)
    assert result.ok and kinds(result) == ["check", None]
    assert "unknown retrieval ref n9" in last_user_text(server.requests[1])
    server.script(*[reply({**GOOD, "ref": "n9"})] * 3)
    result = ask(backend_for(server.base_url), check=known_ref)
    assert not result.ok and "unknown retrieval ref n9" in result.error


def test_auto_mode_falls_back_to_json_object_for_good():
    with FakeOpenAIServer(reject_json_schema=True) as srv:
        srv.script(reply(GOOD), reply(GOOD))
        backend = backend_for(srv.base_url, structured="auto")
        result = ask(backend)
        assert result.ok and kinds(result) == ["structured_rejected", None]
        assert [r.structured for r in result.records] == ["json_schema", "json_object"]
        assert backend.structured == "json_object"
        assert ask(backend).ok and len(srv.requests) == 3
    formats = [r.body["response_format"]["type"] for r in srv.requests]
    assert formats == ["json_schema", "json_object", "json_object"]
    system = srv.requests[1].body["messages"][0]
    assert system["role"] == "system" and system["content"].startswith("You plan routes.")
    assert (
        "JSON schema" in system["content"] and '"additionalProperties":false' in system["content"]
    )


def test_explicit_json_schema_mode_does_not_fall_back():
    with FakeOpenAIServer(reject_json_schema=True) as srv:
        result = ask(backend_for(srv.base_url, structured="json_schema"))
        assert not result.ok and "400" in result.error and len(srv.requests) == 1


def test_json_object_mode_adds_a_system_message_when_there_is_none(server):
    server.script(reply(GOOD))
    backend = backend_for(server.base_url, structured="json_object")
    assert backend.call("planner", [Message.user("Plan.")], Plan).ok
    first = server.requests[0].body["messages"][0]
    assert first["role"] == "system" and "JSON schema" in first["content"]


def test_images_are_jpeg_data_urls_fitted_to_640x360(server):
    rng = np.random.default_rng(0)
    big, square, small = (rng.integers(0, 256, (h, w, 3), np.uint8) for h, w in
                          [(720, 1280), (1000, 1000), (50, 100)])  # fmt: skip
    server.script(reply(GOOD))
    assert ask(backend_for(server.base_url), "Where now?", big, square, small).ok
    content = server.requests[0].body["messages"][1]["content"]
    assert content[0] == {"type": "text", "text": "Where now?"}
    sizes = []
    for part in content[1:]:
        url = part["image_url"]["url"]
        assert part["type"] == "image_url" and url.startswith("data:image/jpeg;base64,")
        data = base64.b64decode(url.split(",", 1)[1])
        assert data[:2] == b"\xff\xd8"
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        sizes.append((image.shape[1], image.shape[0]))
    assert sizes == [(640, 360), (360, 360), (100, 50)]


def test_api_key_comes_from_the_configured_variable(server, monkeypatch):
    server.script(*[reply(GOOD)] * 4)
    assert ask(backend_for(server.base_url)).ok  # no key at all: a dummy for local servers
    monkeypatch.setenv("OPENAI_API_KEY", "sk-fallback")
    assert ask(backend_for(server.base_url)).ok
    monkeypatch.setenv("NAVPROBE_API_KEY", KEY)
    assert ask(backend_for(server.base_url)).ok
    monkeypatch.setenv("MY_KEY", "sk-mine")
    assert ask(backend_for(server.base_url, api_key_env="MY_KEY")).ok
    sent = [r.headers["authorization"] for r in server.requests]
    assert sent == ["Bearer none", "Bearer sk-fallback", f"Bearer {KEY}", "Bearer sk-mine"]


def test_the_key_is_in_no_config_record_or_repr(server, monkeypatch):
    monkeypatch.setenv("NAVPROBE_API_KEY", KEY)
    server.script(error(401, f"Incorrect API key provided: {KEY}"))
    backend = backend_for(server.base_url)
    result = ask(backend)
    assert not result.ok and "401" in result.error and "***" in result.error
    texts = [repr(backend.config), backend.config.model_dump_json(), repr(backend)]
    texts += [result.error, repr(result), json.dumps([r.to_dict() for r in result.records])]
    assert all(KEY not in text for text in texts)
    assert server.requests[0].headers["authorization"] == f"Bearer {KEY}"


def test_programming_errors_raise():
    with pytest.raises(ValidationError):
        BackendConfig(roles={}, api_key="sk-nope")  # a key can never enter a config
    with pytest.raises(ValidationError):
        BackendConfig(roles={}, structured="xml")
    with pytest.raises(ValidationError):
        RoleConfig(model="m", reasoning_effort="huge")
    backend = backend_for("http://127.0.0.1:9/v1")
    with pytest.raises(ValueError, match="not configured"):
        backend.call("nobody", [Message.user("hi")], Plan)
    with pytest.raises(ValueError, match="at least one message"):
        backend.call("planner", [], Plan)
    with pytest.raises(ValueError, match="shape"):
        Message.user(np.zeros((4, 4), np.uint8))


def openai_error(status: int, message: str, *, param=None, code=None) -> Scripted:
    """An error body as OpenAI shapes it, with its param and code."""
    err = {"message": message, "type": "invalid_request_error", "param": param, "code": code}
    return Scripted(status, {"error": err})


UNSUPPORTED_MAX_TOKENS = openai_error(
    400, "Unsupported parameter: 'max_tokens' is not supported with this model. "
    "Use 'max_completion_tokens' instead.", param="max_tokens", code="unsupported_parameter",
)  # fmt: skip


@pytest.mark.parametrize(("model", "sent"), [("gpt-5.5", "max_completion_tokens"),
                                             ("o4-mini", "max_completion_tokens"),
                                             ("gpt-4o", "max_completion_tokens"),
                                             ("Qwen/Qwen2.5-VL-7B-Instruct", "max_tokens"),
                                             ("llama3.2-vision", "max_tokens")])  # fmt: skip
def test_the_token_parameter_follows_the_model_family(server, model, sent):
    server.script(reply(GOOD))
    result = ask(backend_for(server.base_url, role={"model": model}))
    body = server.requests[0].body
    assert result.ok and body[sent] == 256 and len(TOKEN_NAMES & set(body)) == 1
    assert result.records[0].token_param == sent


TOKEN_NAMES = {"max_tokens", "max_completion_tokens"}


def test_a_refused_token_parameter_is_switched_once_without_spending_the_budget(server):
    server.script(UNSUPPORTED_MAX_TOKENS, reply(GOOD), reply(GOOD))
    backend = backend_for(server.base_url, attempts=1)  # a local model name: max_tokens first
    result = ask(backend)
    assert result.ok and kinds(result) == ["token_param_rejected", None]
    assert "max_completion_tokens" in server.requests[1].body
    assert ask(backend).ok and "max_completion_tokens" in server.requests[2].body
    assert backend.in_use()["roles"]["planner"]["token_param"] == "max_completion_tokens"


def test_an_explicit_token_parameter_is_not_switched(server):
    server.script(UNSUPPORTED_MAX_TOKENS)
    result = ask(backend_for(server.base_url, token_param="max_tokens"))
    assert not result.ok and "max_tokens" in result.error and len(server.requests) == 1


def test_a_context_length_error_is_final_and_names_the_limit(server):
    message = ("This model's maximum context length is 32768 tokens. However, you requested "
               "40000 tokens (32000 in the messages, 8000 in the completion).")  # fmt: skip
    server.script(Scripted(400, {"object": "error", "message": message, "type": "BadRequestError",
                                 "param": None, "code": 400}))  # fmt: skip
    result = ask(backend_for(server.base_url, structured="auto"))
    assert not result.ok and len(server.requests) == 1
    assert "maximum context length is 32768 tokens" in result.error
    assert kinds(result) == ["http"]


def test_another_400_in_auto_mode_does_not_switch_to_json_mode(server):
    server.script(openai_error(400, "Invalid value for 'temperature'", param="temperature"))
    backend = backend_for(server.base_url, structured="auto")
    result = ask(backend)
    assert not result.ok and backend.structured == "json_schema" and "temperature" in result.error


@pytest.mark.parametrize("status", [400, 500])
@pytest.mark.parametrize("fault", [
    {"message": "response_format type json_schema is unavailable"},
    {"message": "bad request", "param": "response_format.json_schema"},
    {"message": "Invalid schema for response_format 'Plan'", "code": "invalid_json_schema"},
])  # fmt: skip
def test_a_response_format_error_switches_auto_mode_to_json_object(server, status, fault):
    server.script(openai_error(status, **fault), reply(GOOD))
    backend = backend_for(server.base_url, structured="auto", attempts=1)
    result = ask(backend)
    assert result.ok and kinds(result) == ["structured_rejected", None]
    assert server.requests[1].body["response_format"] == {"type": "json_object"}


def test_a_plain_500_is_retried_not_taken_for_a_format_error(server):
    server.script(error(500, "upstream overloaded"), reply(GOOD))
    backend = backend_for(server.base_url, structured="auto")
    assert ask(backend).ok and backend.structured == "json_schema"


def test_a_refusal_is_recorded_as_one(server):
    refused = reply(None)
    refused.body["choices"][0]["message"]["refusal"] = "I can't help with that."
    server.script(refused, reply(GOOD))
    result = ask(backend_for(server.base_url))
    assert result.ok and kinds(result) == ["refusal", None]
    assert result.records[0].error == "I can't help with that."


def test_a_raised_token_limit_is_kept_for_the_role(server):
    server.script(reply('{"steps": [', finish_reason="length"), reply(GOOD), reply(GOOD))
    backend = backend_for(server.base_url)
    assert ask(backend).ok and ask(backend).ok
    sent = [r.body["max_tokens"] for r in server.requests]
    assert sent == [256, 512, 512] and backend.max_tokens("planner") == 512


def test_reasoning_tokens_are_recorded(server):
    answer = reply(GOOD, usage=(100, 900))
    answer.body["usage"]["completion_tokens_details"] = {"reasoning_tokens": 850}
    server.script(answer)
    record = ask(backend_for(server.base_url)).records[0]
    assert (record.completion_tokens, record.reasoning_tokens) == (900, 850)


def test_image_detail_is_sent_on_every_image(server):
    server.script(reply(GOOD))
    image = np.zeros((90, 160, 3), np.uint8)
    ask(backend_for(server.base_url, role={"image_detail": "low"}), "Look.", image, image)
    parts = server.requests[0].body["messages"][-1]["content"]
    details = [p["image_url"]["detail"] for p in parts if p["type"] == "image_url"]
    assert details == ["low", "low"]
