"""Self-tests of the chat emulation and the strict-schema rules (not of NavProbe's client).

Each profile is driven with the `openai` SDK's own client over HTTP: it must refuse what
its provider refuses, with that provider's status and body, and serve a valid request.
"""

from __future__ import annotations

import base64
import json
import struct
import zlib

import openai
import pytest

from chat_emulation import PROFILES, ChatEmulation, ModelRefusal, Refusal
from fake_model import ModelServer, model_answer, schema_name
from fake_openai_server import error
from strict_schema_rules import strict_violations

GRID = "Decision 0. Candidate waypoints (labels 1, 2)"
GROUNDER_SCHEMA = {
    "type": "object",
    "title": "GrounderReply",
    "properties": {
        "label": {"anyOf": [{"type": "integer"}, {"type": "null"}], "title": "Label"},
        "reason": {"type": "string", "title": "Reason"},
    },
    "required": ["label", "reason"],
    "additionalProperties": False,
}


def schema_format(schema: dict = GROUNDER_SCHEMA, name: str = "GrounderReply") -> dict:
    return {"type": "json_schema", "json_schema": {"name": name, "schema": schema, "strict": True}}


def client(api: ChatEmulation, key: str = "test-key") -> openai.OpenAI:
    return openai.OpenAI(base_url=api.base_url, api_key=key, max_retries=0)


def ask(api: ChatEmulation, key: str = "test-key", **params):
    params.setdefault("model", api.model)
    params.setdefault("messages", [{"role": "user", "content": f"{GRID}. Reply in JSON."}])
    params.setdefault("response_format", schema_format())
    return client(api, key).chat.completions.create(**params)


def refused(api: ChatEmulation, status: int, **params) -> openai.APIStatusError:
    with pytest.raises(openai.APIStatusError) as caught:
        ask(api, **params)
    assert caught.value.status_code == status
    assert api.refusals[-1].status == status
    return caught.value


def png(width: int, height: int) -> str:
    """A real (tiny, valid) PNG of that size as a data URL."""
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    rows = b"".join(b"\x00" + b"\x00" * 3 * width for _ in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    data = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(rows))
    return "data:image/png;base64," + base64.b64encode(data + chunk(b"IEND", b"")).decode()


def image_message(url: str, detail: str | None = "low") -> list[dict]:
    image = {"url": url} | ({"detail": detail} if detail else {})
    parts = [
        {"type": "text", "text": f"{GRID}. Reply in JSON."},
        {"type": "image_url", "image_url": image},
    ]
    return [{"role": "user", "content": parts}]


# -- strict_schema_rules -------------------------------------------------------------


def test_a_strict_schema_passes():
    assert strict_violations(GROUNDER_SCHEMA) == []
    nested = {
        "type": "object",
        "properties": {"a": {"$ref": "#/$defs/A"}},
        "required": ["a"],
        "additionalProperties": False,
        "$defs": {
            "A": {
                "type": "object",
                "properties": {"n": {"type": "integer", "minimum": 0}},
                "required": ["n"],
                "additionalProperties": False,
            }
        },
    }
    assert strict_violations(nested) == []


@pytest.mark.parametrize(
    ("schema", "expected"),
    [
        ({"anyOf": [GROUNDER_SCHEMA]}, "#: the root must not use 'anyOf'"),
        ({"type": "array", "items": {"type": "string"}}, "#: the root must be of type 'object'"),
        (
            {"type": "object", "properties": {"a": {"type": "string"}}, "required": ["a"]},
            "#: 'additionalProperties' is required to be supplied and to be false",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string"}, "b": {"type": "string"}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#: 'required' is required to be supplied and to be an array including every key in "
            "properties. Missing 'b'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string", "minLength": 1}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'minLength'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string", "maxLength": 9}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'maxLength'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string", "default": "x"}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'default'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"oneOf": [{"type": "string"}]}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'oneOf'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"allOf": [{"type": "string"}]}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'allOf'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"not": {"type": "string"}}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'not'",
        ),
        (
            {
                "type": "object",
                "properties": {},
                "required": [],
                "additionalProperties": False,
                "if": {},
                "then": {},
                "else": {},
            },
            "#: 'if'",
        ),
        (
            {
                "type": "object",
                "properties": {},
                "required": [],
                "additionalProperties": False,
                "patternProperties": {"^x": {"type": "string"}},
            },
            "#: 'patternProperties'",
        ),
        (
            {
                "type": "object",
                "properties": {},
                "required": [],
                "additionalProperties": False,
                "dependentRequired": {},
            },
            "#: 'dependentRequired'",
        ),
        (
            {
                "type": "object",
                "properties": {
                    "a": {"anyOf": [{"type": "string"}], "discriminator": {"propertyName": "t"}}
                },
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'discriminator'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"$ref": "other.json#/A"}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: '$ref' 'other.json#/A'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"$ref": "#/$defs/Missing"}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: '$ref' '#/$defs/Missing'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string", "format": "uri"}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: format 'uri'",
        ),
        (
            {
                "type": "object",
                "properties": {"a": {"type": "string", "uniqueItems": True}},
                "required": ["a"],
                "additionalProperties": False,
            },
            "#/properties/a: 'uniqueItems'",
        ),
    ],
)
def test_each_rule_is_named_with_its_path(schema, expected):
    assert any(v.startswith(expected) for v in strict_violations(schema)), strict_violations(schema)


def test_size_limits():
    deep: dict = {"type": "object", "properties": {}, "required": [], "additionalProperties": False}
    node = deep
    for _ in range(10):  # root + 10 nested objects = 11 levels
        child = {"type": "object", "properties": {}, "required": [], "additionalProperties": False}
        node["properties"]["x"], node["required"] = child, ["x"]
        node = child
    assert any("deeper than 10 levels" in v for v in strict_violations(deep))
    wide = {
        "type": "object",
        "properties": {f"p{i}": {"type": "string"} for i in range(5001)},
        "required": [f"p{i}" for i in range(5001)],
        "additionalProperties": False,
    }
    assert any("5001 object properties" in v for v in strict_violations(wide))
    many = {
        "type": "object",
        "properties": {"e": {"type": "string", "enum": [str(i) for i in range(1001)]}},
        "required": ["e"],
        "additionalProperties": False,
    }
    assert any("1001 enum values" in v for v in strict_violations(many))


# -- fake_model in JSON mode -----------------------------------------------------------


def test_model_answer_finds_the_role_in_json_mode():
    instruction = (
        "Reply with a single JSON object that conforms to this JSON schema:\n"
        + json.dumps(GROUNDER_SCHEMA, separators=(",", ":"), sort_keys=True)
    )
    body = {
        "messages": [
            {"role": "system", "content": f"You ground actions.\n\n{instruction}"},
            {"role": "user", "content": GRID},
        ],
        "response_format": {"type": "json_object"},
    }
    assert schema_name(body) == "GrounderReply"
    assert model_answer(body) == {"reason": "first shown", "view": "bev", "label": 1}


def test_a_get_to_the_scripted_servers_is_501_and_not_recorded():
    with ModelServer() as server, pytest.raises(openai.APIStatusError) as caught:
        client(server).models.list()
    assert caught.value.status_code == 501 and server.requests == []


# -- openai-reasoning ----------------------------------------------------------------


def test_openai_reasoning_serves_a_valid_request():
    with ChatEmulation("openai-reasoning") as api:
        reply = ask(api, max_completion_tokens=4000, reasoning_effort="low")
    assert json.loads(reply.choices[0].message.content) == {
        "reason": "first shown",
        "view": "bev",
        "label": 1,
    }
    assert reply.usage.completion_tokens_details.reasoning_tokens == 200
    served = api.served[-1]
    assert (served.role, served.token_param, served.token_value) == (
        "GrounderReply",
        "max_completion_tokens",
        4000,
    )
    assert (served.reasoning_effort, served.structured, served.finish_reason) == (
        "low",
        "json_schema",
        "stop",
    )
    assert api.refusals == []


def test_openai_reasoning_caches_a_repeated_prefix_from_1024_tokens_in_steps_of_128():
    rules = "rule: reply in JSON. " * 300  # 6,300 characters: 1,575 tokens
    first = [{"role": "system", "content": rules}, {"role": "user", "content": f"{GRID}. 1"}]
    again = [first[0], {"role": "user", "content": f"{GRID}. 2"}]
    short = [{"role": "system", "content": rules[:2000]}, first[1]]
    with ChatEmulation("openai-reasoning") as api:
        cold = ask(api, messages=first, max_completion_tokens=4000)
        warm = ask(api, messages=again, max_completion_tokens=4000)
        small = ask(api, messages=[{"role": "system", "content": "x" * 2000}, first[1]],
                    max_completion_tokens=4000)  # fmt: skip
        cut = ask(api, messages=short, max_completion_tokens=4000)
    assert cold.usage.prompt_tokens_details.cached_tokens == 0  # nothing seen before
    shared = (len(rules) + len(GRID) + 2) // 4  # the rules, then the grid up to ". "
    cached = warm.usage.prompt_tokens_details.cached_tokens
    assert cached % 128 == 0 and shared - 128 < cached <= shared
    assert small.usage.prompt_tokens_details.cached_tokens == 0  # 500 tokens: below 1024
    assert cut.usage.prompt_tokens_details.cached_tokens == 0  # 500 tokens shared only


def test_openai_reasoning_lists_and_retrieves_models():
    with ChatEmulation("openai-reasoning") as api:
        ids = [m.id for m in client(api).models.list()]
        assert client(api).models.retrieve("gpt-5.5").id == "gpt-5.5"
        with pytest.raises(openai.NotFoundError):
            client(api).models.retrieve("gpt-9")
    assert ids[0] == "gpt-5.5" and "o4-mini" in ids
    assert api.refusals[-1].code == "model_not_found"


def test_openai_reasoning_refuses_a_wrong_key_and_an_unknown_model():
    with ChatEmulation("openai-reasoning") as api:
        with pytest.raises(openai.AuthenticationError) as caught:
            ask(api, key="sk-wrong-key-123456", max_completion_tokens=100)
        assert caught.value.body["code"] == "invalid_api_key"
        assert "sk-wrong*******3456" in caught.value.message
        err = refused(api, 404, model="gpt-9", max_completion_tokens=100)
    assert err.body == {
        "message": "The model `gpt-9` does not exist or you do not have access to it.",
        "type": "invalid_request_error",
        "param": None,
        "code": "model_not_found",
    }


def test_openai_reasoning_refuses_max_tokens_and_sampling():
    with ChatEmulation("openai-reasoning") as api:
        err = refused(api, 400, max_tokens=100)
        assert (err.body["param"], err.body["code"]) == ("max_tokens", "unsupported_parameter")
        assert "Use 'max_completion_tokens' instead." in err.message
        err = refused(api, 400, max_completion_tokens=100, temperature=0.2)
        assert err.body["code"] == "unsupported_value"
        assert "'temperature' does not support 0.2 with this model" in err.message
        ask(api, max_completion_tokens=4000, temperature=1)  # the default is taken


@pytest.mark.parametrize(
    ("model", "good", "bad"),
    [
        ("gpt-5", "minimal", "none"),
        ("gpt-5-mini", "high", "xhigh"),
        ("gpt-5.1", "none", "minimal"),
        ("gpt-5.5", "xhigh", "minimal"),
        ("o3", "low", "minimal"),
        ("o4-mini", "high", "none"),
    ],
)
def test_openai_reasoning_efforts_per_family(model, good, bad):
    with ChatEmulation("openai-reasoning", model=model) as api:
        ask(api, max_completion_tokens=8000, reasoning_effort=good)
        err = refused(api, 400, max_completion_tokens=8000, reasoning_effort=bad)
    assert (err.body["param"], err.body["code"]) == ("reasoning_effort", "unsupported_value")
    assert f"'{bad}' is not supported with the '{model}' model" in err.message


def test_openai_refuses_a_schema_violation_and_json_mode_without_the_word():
    loose = {k: v for k, v in GROUNDER_SCHEMA.items() if k != "additionalProperties"}
    with ChatEmulation("openai-reasoning") as api:
        err = refused(api, 400, max_completion_tokens=100, response_format=schema_format(loose))
        assert (err.body["param"], err.body["code"]) == ("response_format", "invalid_json_schema")
        assert err.body["message"].startswith(
            "Invalid schema for response_format 'GrounderReply': In context=()"
        )
        messages = [{"role": "user", "content": GRID}]
        err = refused(
            api,
            400,
            max_completion_tokens=100,
            messages=messages,
            response_format={"type": "json_object"},
        )
        assert err.body["param"] == "messages"


def test_openai_checks_images_and_counts_their_tokens():
    with ChatEmulation("openai-reasoning") as api:
        ask(api, max_completion_tokens=4000, messages=image_message(png(640, 360), "low"))
        ask(api, max_completion_tokens=4000, messages=image_message(png(640, 360), "high"))
        ask(api, max_completion_tokens=4000, messages=image_message(png(64, 64), "original"))
        refused(
            api,
            400,
            max_completion_tokens=100,
            messages=image_message("data:image/png;base64,AAAA"),
        )
        err = refused(
            api, 400, max_completion_tokens=100, messages=image_message(png(8, 8), "ultra")
        )
    assert err.body["code"] == "invalid_value"
    low, high, _ = api.served
    assert (low.images, low.details, high.details) == (1, ("low",), ("high",))
    # 640x360 at high: short side stays 360, 2x1 tiles of 512 px: 85 + 2 * 170 more tokens
    assert high.usage["prompt_tokens"] - low.usage["prompt_tokens"] == 2 * 170


def test_original_detail_only_for_gpt_5_4_and_later():
    with ChatEmulation("openai-reasoning", model="gpt-5") as api:
        err = refused(
            api, 400, max_completion_tokens=100, messages=image_message(png(8, 8), "original")
        )
    assert "Supported values are: 'low', 'high', and 'auto'." in err.message


def test_reasoning_that_fills_the_limit_gives_an_empty_length_reply():
    with ChatEmulation("openai-reasoning", reasoning_tokens=5000) as api:
        reply = ask(api, max_completion_tokens=1000, reasoning_effort="high")
    assert (reply.choices[0].finish_reason, reply.choices[0].message.content) == ("length", "")
    assert (
        reply.usage.completion_tokens
        == reply.usage.completion_tokens_details.reasoning_tokens
        == 1000
    )


def test_a_reply_longer_than_the_limit_is_cut_there():
    with ChatEmulation("openai-reasoning", reasoning_tokens=2) as api:
        reply = ask(api, max_completion_tokens=7)
    assert reply.choices[0].finish_reason == "length"
    assert len(reply.choices[0].message.content) == 4 * (7 - 2)  # 4 characters a token


def test_faults_refusal_content_and_scripted():
    faults = {
        1: ModelRefusal(),
        2: "not json",
        3: error(429, "slow down"),
        4: lambda answer: {**answer, "label": 2},
    }
    with ChatEmulation("openai-reasoning", faults=faults) as api:
        first = ask(api, max_completion_tokens=4000).choices[0].message
        second = ask(api, max_completion_tokens=4000).choices[0].message.content
        with pytest.raises(openai.RateLimitError):
            ask(api, max_completion_tokens=4000)
        fourth = ask(api, max_completion_tokens=4000).choices[0].message.content
    assert first.content is None and first.refusal.startswith("I'm sorry")
    assert second == "not json"
    assert json.loads(fourth)["label"] == 2
    assert len(api.served) == 3 and api.failures == []


# -- openai-chat ---------------------------------------------------------------------


def test_openai_chat_takes_max_tokens_and_temperature_but_not_reasoning_effort():
    with ChatEmulation("openai-chat", model="gpt-4o-mini") as api:
        reply = ask(api, max_tokens=300, temperature=0.2)
        err = refused(api, 400, max_tokens=300, reasoning_effort="low")
    assert reply.usage.completion_tokens_details.reasoning_tokens == 0
    assert api.served[0].token_param == "max_tokens"
    assert err.body == {
        "message": "Unrecognized request argument supplied: reasoning_effort",
        "type": "invalid_request_error",
        "param": None,
        "code": None,
    }


# -- vllm ----------------------------------------------------------------------------


def test_vllm_serves_without_a_key_and_refuses_an_unknown_model_in_its_shape():
    with ChatEmulation("vllm") as api:
        reply = ask(api, key="none", max_tokens=300, reasoning_effort="low", temperature=0.1)
        err = refused(api, 404, model="Qwen/Other", max_tokens=300)
        cards = client(api).models.list().data
    assert reply.choices[0].finish_reason == "stop"
    assert err.body == {
        "message": "The model `Qwen/Other` does not exist.",
        "type": "NotFoundError",
        "param": None,
        "code": 404,
    }
    assert cards[0].id == "Qwen/Qwen2.5-VL-7B-Instruct" and cards[0].max_model_len == 32768
    assert api.refusals[-1] == Refusal(404, 404, None, "The model `Qwen/Other` does not exist.")


def test_vllm_context_limit_message():
    with ChatEmulation("vllm", max_model_len=1000) as api:
        err = refused(api, 400, max_completion_tokens=990)
    assert err.body["type"] == "BadRequestError" and err.body["param"] == "input_tokens"
    assert err.body["message"].startswith(
        "This model's maximum context length is 1000 tokens. However, "
        "you requested 990 output tokens and your prompt contains at "
        "least 11 input tokens, for a total of at least 1001 tokens."
    )


def test_vllm_json_schema_is_not_held_to_openai_strict_rules():
    lenient = json.loads(json.dumps(GROUNDER_SCHEMA))
    lenient["properties"]["reason"]["minLength"] = 1
    with ChatEmulation("vllm") as api:
        ask(api, key="none", max_tokens=300, response_format=schema_format(lenient))
    assert api.served[0].structured == "json_schema"


# -- no-json-schema and ollama -------------------------------------------------------


@pytest.mark.parametrize(
    ("profile", "status", "kind"),
    [
        ("no-json-schema-400", 400, "invalid_request_error"),
        ("no-json-schema-500", 500, "server_error"),
    ],
)
def test_servers_without_json_schema(profile, status, kind):
    with ChatEmulation(profile) as api:
        err = refused(api, status, key="none", max_tokens=300)
        system = (
            "Reply with a single JSON object that conforms to this JSON schema:\n"
            + json.dumps(GROUNDER_SCHEMA)
        )
        messages = [{"role": "system", "content": system}, {"role": "user", "content": GRID}]
        reply = ask(
            api,
            key="none",
            max_tokens=300,
            messages=messages,
            response_format={"type": "json_object"},
        )
    assert err.body == {
        "code": status,
        "type": kind,
        "message": "response_format type must be one "
        'of "text" or "json_object", but got: json_schema',
    }
    assert json.loads(reply.choices[0].message.content)["label"] == 1
    assert api.served[0].structured == "json_object"


def test_ollama_ignores_max_completion_tokens():
    with ChatEmulation("ollama") as api:
        ask(api, key="none", max_completion_tokens=5)
        ask(api, key="none", max_tokens=5)
        err = refused(api, 404, key="none", model="llama9")
    ignored, read = api.served
    assert (ignored.limit_ignored, ignored.finish_reason) == (True, "stop")
    assert (read.limit_ignored, read.finish_reason) == (False, "length")
    assert err.body["type"] == "api_error" and "try pulling it first" in err.message


def test_every_profile_serves_its_default_model():
    for name in PROFILES:
        with ChatEmulation(name) as api:
            messages = [{"role": "user", "content": f"{GRID}. Reply in JSON."}]
            fmt = {"type": "json_object"} if name.startswith("no-json-schema") else schema_format()
            system = [{"role": "system", "content": json.dumps(GROUNDER_SCHEMA)}]
            ask(api, max_completion_tokens=4000, messages=system + messages, response_format=fmt)
        assert len(api.served) == 1, (name, api.refusals)
