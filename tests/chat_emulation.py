"""A strict emulation of chat completions, served over real HTTP on 127.0.0.1.

`ChatEmulation(profile)` is a real HTTP server (a `FakeOpenAIServer`) that answers like
one provider: it refuses what that provider refuses, with that provider's status code and
error body, and answers every valid request with a valid reply for its role (played by
`fake_model.model_answer`). Tests drive the real client through it to show the client
works on a user's first real run.

    with ChatEmulation("openai-reasoning") as api:   # api.base_url, api.requests
        ...                                          # api.refusals, api.served

Besides POST /v1/chat/completions it serves GET /v1/models (OpenAI's list format with the
profile's model ids) and GET /v1/models/{id} (404 in the provider's shape for an unknown
id); profiles that need a key check it on every request.

Profiles (`PROFILES`, or build a `Profile`):
- `openai-reasoning`: gpt-5.5 (default), gpt-5.4, gpt-5.2, gpt-5.1, gpt-5, gpt-5-mini,
  gpt-5-nano, o3, o4-mini. Needs `Authorization: Bearer <api_key>`; refuses `max_tokens`,
  a non-default `temperature`/`top_p`, other sampling knobs, a `reasoning_effort` the model
  family does not take, strict-schema violations, bad images; reports reasoning tokens and
  answers `finish_reason: "length"` when reasoning and reply do not fit the limit: with
  empty content when reasoning alone fills it, else with the reply cut where the limit
  falls (every profile cuts a reply longer than the limit it reads).
- `openai-chat`: gpt-4o, gpt-4o-mini, gpt-4.1, gpt-4.1-mini. Takes `max_tokens` and
  `max_completion_tokens` and `temperature`; refuses `reasoning_effort`.
- `vllm`: one served model (default "Qwen/Qwen2.5-VL-7B-Instruct"), no key, vLLM's error
  body, takes both token parameters and `reasoning_effort`, json_schema without OpenAI's
  strict rules, and a context limit `max_model_len` (default 32768).
- `no-json-schema-400` / `no-json-schema-500`: a llama.cpp-like server that refuses
  `response_format: json_schema` (400 like llama.cpp before json_schema support, 500 like
  the ik_llama.cpp fork) and serves `json_object`.
- `ollama`: Ollama's OpenAI layer: reads `max_tokens` only (a request with only
  `max_completion_tokens` is served with no limit; `Served.limit_ignored` says so).

Faults: `faults[k]` changes the k-th POST /v1/chat/completions (1-based, refused ones
counted). A `Scripted` is sent as is before any check (a rate limit, an outage); after the
checks pass, a `ModelRefusal` answers with OpenAI's structured-outputs refusal shape, a str
or dict replaces the reply content, and a callable gets the valid answer (a dict) and
returns any of these.

Token counts are estimates, not a tokenizer: text is 4 characters a token; an OpenAI image
costs 85 tokens at detail "low", else 85 + 170 per 512-px tile after fitting 2048x2048 and
shrinking the short side to 768 (the formula OpenAI documents for gpt-4o; its newer models
count 32-px patches with per-model multipliers, not emulated); a vLLM (Qwen2.5-VL) image
costs one token per 28x28 pixels. Reasoning tokens come from the synthetic table
`REASONING_TOKENS` (overridable with `reasoning_tokens=`), not from any measurement.

Verified provider facts (sources found with the search tool; message texts are API facts):
- OpenAI error body {"error": {"message", "type", "param", "code"}}; 401
  "Incorrect API key provided: <masked>. You can find your API key at ..." with code
  invalid_api_key (chatanywhere/GPT_API_free#62, continuedev/continue#11409); 404 "The model
  `<id>` does not exist or you do not have access to it." code model_not_found
  (openai/openai-agents-python#458).
- "Unsupported parameter: 'max_tokens' is not supported with this model. Use
  'max_completion_tokens' instead.", param max_tokens, code unsupported_parameter
  (griptape-ai/ComfyUI-Griptape#312, fish2018/YPrompt#26).
- "Unsupported value: 'temperature' does not support 0 with this model. Only the default
  (1) value is supported.", param temperature, code unsupported_value (johny-b/llmcomp#69).
- reasoning_effort per family (openai-python/openai-ruby `ReasoningEffort` docstring:
  gpt-5.1 takes none/low/medium/high and defaults to none; models before gpt-5.1 default to
  medium and do not take none; gpt-5-pro only high; xhigh for models after
  gpt-5.1-codex-max; gpt-5.5 defaults to medium per OpenAI's reasoning guide and takes
  none..xhigh); the refusal "Unsupported value: 'minimal' is not supported with the
  'gpt-5.1' model. Supported values are: 'none', 'low', 'medium', and 'high'." code
  unsupported_value (anomalyco/opencode#4451, openai/openai-agents-python#2089).
- gpt-4o given reasoning_effort: "Unrecognized request argument supplied:
  reasoning_effort", type invalid_request_error, param and code null
  (davidmigloz/langchain_dart#712, AAswordman/Operit#1048).
- Strict-schema 400: "Invalid schema for response_format '<name>': In context=(...), ..."
  with param response_format; code invalid_json_schema (mavam/pi-web-providers#14; Azure
  answers the same text with code null, moeru-ai/xsai#202). The schema rules themselves:
  see strict_schema_rules.py.
- JSON mode: "'messages' must contain the word 'json' in some form, to use
  'response_format' of type 'json_object'.", param messages, code null
  (ultimatejimmy/xray.koplugin#33); a bad response_format type: "Invalid value: 'object'.
  Supported values are: 'json_object', 'json_schema', and 'text'.", param
  response_format.type, code invalid_value (epuerta9/deep-research-py#19).
- Images: formats png, jpeg, gif, webp and "You uploaded an unsupported image. Please make
  sure your image has of one the following formats: ['png', 'jpeg', 'gif', 'webp']."
  (marketing-factory/ai-filemetadata#18); detail low/high/auto, and "original" for
  gpt-5.4 and gpt-5.5 only (openai-python `ImageURL.detail`; simonw/llm#1418 quoting the
  images guide); the gpt-4o tile formula (OpenAI vision guide as quoted on several pages).
- Reasoning models spend the limit on reasoning: HTTP 200, finish_reason "length", empty
  content (64bit/async-openai#424, covan-ai/covan#112); usage has
  completion_tokens_details.reasoning_tokens and the message has `refusal`
  (openai-python types).
- vLLM: ErrorResponse {"error": {"message", "type", "param", "code": <status int>}}
  (vllm/entrypoints/openai/engine/protocol.py ErrorInfo; older releases sent a flat
  {"object": "error", "message", "type", "param", "code"}); 404 "The model `<id>` does not
  exist." type NotFoundError (serving_engine `_check_model`); validation errors are
  BadRequestError whose message ends " (parameter=<p>, value=<v>)" (vllm/exceptions.py);
  the context message "This model's maximum context length is M tokens. However, you
  requested N output tokens and your prompt contains at least P input tokens, for a total
  of at least T tokens. Please reduce the length of the input prompt or the number of
  requested output tokens." with param input_tokens, "at least" because the prompt is
  tokenized only to the allowed length + 1 (vllm/renderers/params.py, quoted with vLLM
  0.29-0.31 in several repositories); ChatCompletionRequest takes max_tokens (deprecated),
  max_completion_tokens and reasoning_effort none..max (chat_completion/protocol.py);
  ModelCard has owned_by "vllm", root, parent, max_model_len, permission.
- llama.cpp: "response_format type must be one of \\"text\\" or \\"json_object\\", but got:
  json_schema" (server-common.cpp, thrown as invalid_argument, a 400); the ik_llama.cpp
  fork answered it with 500 {"error": {"code": 500, "message": ..., "type":
  "server_error"}} (ikawrakow/ik_llama.cpp#778).
- Ollama: ChatCompletionRequest reads max_tokens (mapped to num_predict), json_schema,
  json_object and reasoning_effort, and has no max_completion_tokens (openai/openai.go;
  ollama#7125 and the open PR ollama#14464 to add it); error body {"error": {"message",
  "type", "param": null, "code": null}}; an unknown model is a 404 "model \\"<id>\\" not
  found, try pulling it first" with type api_error (netease-youdao/QAnything#555).

Not verified (emulated by analogy, say so if a test depends on them): the code name of
the image-format error (here invalid_image_format) and of a bad `detail` (invalid_value,
param path here messages[i].content[j].image_url.detail); the refusal of `top_p` (same
text as temperature) and of presence/frequency penalties and logprobs on reasoning models
(unsupported_parameter); the 401 text when no Authorization header is sent; the key
masking rule (first 8 and last 4 characters shown); that temperature stays refused on
gpt-5.1+ at reasoning_effort "none"; the default effort of gpt-5.2 and gpt-5.4 (none);
the exact vLLM text for max_tokens above max_model_len and for a reasoning_effort outside
its set; whether vLLM serves GET /v1/models/{id} (served here); that llama.cpp ignores the
model name; the owned_by value of OpenAI's model list ("system").
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import re
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any, Literal, NamedTuple
from urllib.parse import unquote

from fake_model import model_answer, schema_name, user_text
from fake_openai_server import FakeOpenAIServer, Received, Scripted
from strict_schema_rules import find_violations

ErrorShape = Literal["openai", "vllm", "llama", "ollama"]
Structured = Literal["json_schema", "json_object"]
CHAT_PATH = "/v1/chat/completions"
REASONING_TOKENS = {"none": 0, "minimal": 0, "low": 200, "medium": 800, "high": 2000, "xhigh": 4000}
DETAILS = ("low", "high", "auto")
IMAGE_FORMATS = {
    "png": b"\x89PNG\r\n\x1a\n",
    "jpeg": b"\xff\xd8\xff",
    "gif": b"GIF8",
    "webp": b"RIFF",
}
SAMPLING_DEFAULT_ONLY = ("temperature", "top_p")
SAMPLING_UNSUPPORTED = ("presence_penalty", "frequency_penalty", "logprobs", "top_logprobs")
VLLM_EFFORTS = ("none", "minimal", "low", "medium", "high", "xhigh", "max")
NAME_PATTERN = re.compile(r"^[a-zA-Z0-9_-]{1,64}$")


@dataclass(frozen=True)
class Efforts:
    """The reasoning efforts a model family takes, its default, and `detail: original`."""

    allowed: tuple[str, ...]
    default: str
    original_detail: bool = False


_GPT5 = Efforts(("minimal", "low", "medium", "high"), "medium")
_GPT51 = Efforts(("none", "low", "medium", "high"), "none")
_GPT52 = Efforts(("none", "low", "medium", "high", "xhigh"), "none")
_GPT54 = Efforts(("none", "low", "medium", "high", "xhigh"), "none", original_detail=True)
_GPT55 = Efforts(("none", "low", "medium", "high", "xhigh"), "medium", original_detail=True)
_O_SERIES = Efforts(("low", "medium", "high"), "medium")
OPENAI_EFFORTS: dict[str, Efforts] = {
    "gpt-5.5": _GPT55,
    "gpt-5.4": _GPT54,
    "gpt-5.2": _GPT52,
    "gpt-5.1": _GPT51,
    "gpt-5": _GPT5,
    "gpt-5-mini": _GPT5,
    "gpt-5-nano": _GPT5,
    "o3": _O_SERIES,
    "o4-mini": _O_SERIES,
}


@dataclass(frozen=True)
class Profile:
    """What one provider accepts and how it answers; see the module docstring."""

    name: str
    models: tuple[str, ...]  # served model ids, the first is the default
    error_shape: ErrorShape = "openai"
    needs_key: bool = False
    limit_params: tuple[str, ...] = ("max_completion_tokens", "max_tokens")  # read, in order
    refuses_max_tokens: bool = False
    reasoning: Literal["per_model", "refused", "accepted"] = "accepted"
    default_sampling_only: bool = False
    strict_schemas: bool = False
    json_schema: Literal["accepted", "refused_400", "refused_500"] = "accepted"
    needs_json_word: bool = False
    checks_images: bool = False
    checks_model: bool = True
    context_limit: bool = False
    image_tokens: Literal["openai_tiles", "qwen_patches"] = "openai_tiles"
    usage_details: bool = False
    owned_by: str = "system"


PROFILES: dict[str, Profile] = {
    "openai-reasoning": Profile(
        "openai-reasoning",
        tuple(OPENAI_EFFORTS),
        needs_key=True,
        refuses_max_tokens=True,
        reasoning="per_model",
        default_sampling_only=True,
        strict_schemas=True,
        needs_json_word=True,
        checks_images=True,
        usage_details=True,
    ),
    "openai-chat": Profile(
        "openai-chat",
        ("gpt-4o", "gpt-4o-mini", "gpt-4.1", "gpt-4.1-mini"),
        needs_key=True,
        reasoning="refused",
        strict_schemas=True,
        needs_json_word=True,
        checks_images=True,
        usage_details=True,
    ),
    "vllm": Profile(
        "vllm",
        ("Qwen/Qwen2.5-VL-7B-Instruct",),
        error_shape="vllm",
        context_limit=True,
        image_tokens="qwen_patches",
        owned_by="vllm",
    ),
    "no-json-schema-400": Profile(
        "no-json-schema-400",
        ("local-model",),
        error_shape="llama",
        json_schema="refused_400",
        checks_model=False,
        owned_by="llamacpp",
    ),
    "no-json-schema-500": Profile(
        "no-json-schema-500",
        ("local-model",),
        error_shape="llama",
        json_schema="refused_500",
        checks_model=False,
        owned_by="llamacpp",
    ),
    "ollama": Profile(
        "ollama",
        ("qwen2.5vl:7b",),
        error_shape="ollama",
        limit_params=("max_tokens",),
        owned_by="library",
    ),
}


class Refusal(NamedTuple):
    """One error answer: HTTP status and the body's code, param and message."""

    status: int
    code: str | int | None
    param: str | None
    message: str


@dataclass(frozen=True)
class Served:
    """One successful completion: what was asked and what the emulation reported."""

    role: str | None
    token_param: str | None  # the limit parameter sent (max_completion_tokens wins)
    token_value: int | None
    limit_ignored: bool  # a limit was sent but the provider does not read it (Ollama)
    reasoning_effort: str | None  # as sent
    structured: Structured | None
    images: int
    details: tuple[str | None, ...]  # per image, None when not sent
    usage: dict[str, Any]
    finish_reason: str


@dataclass(frozen=True)
class ModelRefusal:
    """Fault: the model refuses (OpenAI's structured-outputs refusal: `refusal` text, null
    content)."""

    text: str = "I'm sorry, I can't assist with that request."


Fault = Scripted | ModelRefusal | str | dict | Callable[[dict], Any]


@dataclass(frozen=True)
class _Reject:
    """A refusal before it is shaped into the provider's error body."""

    status: int
    message: str
    type: str = "invalid_request_error"
    param: str | None = None
    code: str | None = None


@dataclass
class _Image:
    detail: str | None
    width: int
    height: int


@dataclass
class _Request:
    """What the checks learned about a chat request."""

    body: dict[str, Any]
    model: str = ""
    structured: Structured | None = None
    images: list[_Image] = field(default_factory=list)


class ChatEmulation(FakeOpenAIServer):
    """A provider's chat completions on 127.0.0.1; use as a context manager.

    `base_url`, `requests` (every `Received`, GETs included: filter on `method`),
    `refusals` (`Refusal` per error answer),
    `served` (`Served` per successful completion), `model` (the default model id),
    `profile`, and `failures` (exceptions inside the emulation, answered with 500).
    """

    def __init__(
        self,
        profile: str | Profile = "openai-reasoning",
        *,
        model: str | None = None,
        stop_at: int = 1,
        api_key: str = "test-key",
        faults: dict[int, Fault] | None = None,
        reasoning_tokens: int | dict[str, int] | None = None,
        max_model_len: int | None = None,
    ) -> None:
        super().__init__()
        self.profile = PROFILES[profile] if isinstance(profile, str) else profile
        self.profile = _with_model(self.profile, model)
        self.model = model or self.profile.models[0]
        self.stop_at, self.api_key = stop_at, api_key
        self.faults = dict(faults or {})
        self.reasoning_tokens = _token_table(reasoning_tokens)
        self.max_model_len = max_model_len or 32768
        self.refusals: list[Refusal] = []
        self.served: list[Served] = []
        self.failures: list[BaseException] = []
        self._chat_count = 0
        self._prefixes: list[list[tuple]] = []  # the segments of every request served

    def respond_to(self, received: Received) -> Scripted:
        """Record a POST and answer it as the profile's provider would."""
        return self._recorded(received, self._post)

    def respond_to_get(self, received: Received) -> Scripted:
        """Record a GET and answer it (the model list and a model's card)."""
        return self._recorded(received, self._get)

    def _recorded(self, received: Received, answer: Callable[[Received], Scripted]) -> Scripted:
        with self._lock:
            self.requests.append(received)
        try:
            if self.profile.needs_key and (reject := self._check_key(received.headers)):
                return self._refuse(reject)
            return answer(received)
        except Exception as exc:  # a bug in the emulation, not a provider answer
            self.failures.append(exc)
            body = {"error": {"message": f"chat emulation failed: {exc!r}", "type": "emulation"}}
            return Scripted(500, body)

    # -- routing ---------------------------------------------------------------------

    def _post(self, received: Received) -> Scripted:
        path = received.path.split("?", 1)[0]
        if path != CHAT_PATH:
            return self._refuse(_Reject(404, f"Invalid URL (POST {path})"))
        with self._lock:
            self._chat_count += 1
            k = self._chat_count
        fault = self.faults.get(k)
        if isinstance(fault, Scripted):
            return fault
        request = _Request(received.body)
        reject = self._check(request)
        return self._refuse(reject) if reject else self._complete(request, fault)

    def _get(self, received: Received) -> Scripted:
        path = received.path.split("?", 1)[0]
        if path == "/v1/models":
            return Scripted(
                200, {"object": "list", "data": [self._card(m) for m in self.profile.models]}
            )
        if path.startswith("/v1/models/"):
            wanted = unquote(path[len("/v1/models/") :])
            if wanted in self.profile.models:
                return Scripted(200, self._card(wanted))
            return self._refuse(self._unknown_model(wanted))
        return self._refuse(_Reject(404, f"Invalid URL (GET {path})"))

    def _card(self, model_id: str) -> dict[str, Any]:
        card = {"id": model_id, "object": "model", "created": 0, "owned_by": self.profile.owned_by}
        if self.profile.error_shape == "vllm":
            card |= {
                "root": model_id,
                "parent": None,
                "max_model_len": self.max_model_len,
                "permission": [],
            }
        return card

    # -- checks, in the order a provider runs them ---------------------------------

    def _check(self, request: _Request) -> _Reject | None:
        checks = (
            self._check_model,
            self._check_messages,
            self._check_limit,
            self._check_sampling,
            self._check_effort,
            self._check_format,
            self._check_images,
            self._check_context,
        )
        for check in checks:
            if reject := check(request):
                return reject
        return None

    def _check_key(self, headers: dict[str, str]) -> _Reject | None:
        sent = headers.get("authorization", "")
        if sent == f"Bearer {self.api_key}":
            return None
        if not sent.startswith("Bearer ") or not sent[7:].strip():
            message = (
                "You didn't provide an API key. You need to provide your API key in an "
                "Authorization header using Bearer auth (i.e. Authorization: Bearer "
                "YOUR_KEY)."
            )
            return _Reject(401, message)
        message = (
            f"Incorrect API key provided: {_mask(sent[7:].strip())}. You can find your "
            "API key at https://platform.openai.com/account/api-keys."
        )
        return _Reject(401, message, code="invalid_api_key")

    def _check_model(self, request: _Request) -> _Reject | None:
        request.model = model = str(request.body.get("model") or "")
        if not self.profile.checks_model or model in self.profile.models:
            return None
        return self._unknown_model(model)

    def _unknown_model(self, model: str) -> _Reject:
        shape = self.profile.error_shape
        if shape == "vllm":
            return _Reject(404, f"The model `{model}` does not exist.", type="NotFoundError")
        if shape == "ollama":
            return _Reject(
                404, f'model "{model}" not found, try pulling it first', type="api_error"
            )
        message = f"The model `{model}` does not exist or you do not have access to it."
        return _Reject(404, message, code="model_not_found")

    def _check_messages(self, request: _Request) -> _Reject | None:
        messages = request.body.get("messages")
        if isinstance(messages, list) and messages:
            return None
        return _Reject(400, "[] is too short - 'messages'", param="messages")

    def _check_limit(self, request: _Request) -> _Reject | None:
        body = request.body
        if self.profile.refuses_max_tokens and body.get("max_tokens") is not None:
            message = (
                "Unsupported parameter: 'max_tokens' is not supported with this model. "
                "Use 'max_completion_tokens' instead."
            )
            return _Reject(400, message, param="max_tokens", code="unsupported_parameter")
        return None

    def _check_sampling(self, request: _Request) -> _Reject | None:
        if not self.profile.default_sampling_only:
            return None
        for name in SAMPLING_DEFAULT_ONLY:
            value = request.body.get(name)
            if value is not None and value != 1:
                message = (
                    f"Unsupported value: '{name}' does not support {_num(value)} with this "
                    "model. Only the default (1) value is supported."
                )
                return _Reject(400, message, param=name, code="unsupported_value")
        for name in SAMPLING_UNSUPPORTED:
            if request.body.get(name) not in (None, False, 0):
                message = f"Unsupported parameter: '{name}' is not supported with this model."
                return _Reject(400, message, param=name, code="unsupported_parameter")
        return None

    def _check_effort(self, request: _Request) -> _Reject | None:
        effort = request.body.get("reasoning_effort")
        if effort is None:
            return None
        if self.profile.reasoning == "refused":
            return _Reject(400, "Unrecognized request argument supplied: reasoning_effort")
        if self.profile.reasoning == "per_model":
            allowed = _efforts(request.model).allowed
            if effort not in allowed:
                message = (
                    f"Unsupported value: '{effort}' is not supported with the "
                    f"'{request.model}' model. Supported values are: {_listing(allowed)}."
                )
                return _Reject(400, message, param="reasoning_effort", code="unsupported_value")
        elif self.profile.error_shape == "vllm" and effort not in VLLM_EFFORTS:
            message = f"reasoning_effort must be one of {_listing(VLLM_EFFORTS, 'or')}"
            return _Reject(400, message, type="BadRequestError", param="reasoning_effort")
        return None

    def _check_format(self, request: _Request) -> _Reject | None:
        fmt = request.body.get("response_format")
        if fmt is None:
            return None
        kind = fmt.get("type") if isinstance(fmt, dict) else None
        if kind not in ("text", "json_object", "json_schema"):
            message = (
                f"Invalid value: '{kind}'. Supported values are: 'json_object', "
                "'json_schema', and 'text'."
            )
            return _Reject(400, message, param="response_format.type", code="invalid_value")
        if kind == "text":
            return None
        request.structured = kind
        if kind == "json_object":
            return self._check_json_word(request)
        return self._check_json_schema(fmt.get("json_schema"))

    def _check_json_word(self, request: _Request) -> _Reject | None:
        if not self.profile.needs_json_word or "json" in user_text(request.body).lower():
            return None
        message = (
            "'messages' must contain the word 'json' in some form, to use "
            "'response_format' of type 'json_object'."
        )
        return _Reject(400, message, param="messages")

    def _check_json_schema(self, spec: Any) -> _Reject | None:
        if self.profile.json_schema != "accepted":
            message = (
                'response_format type must be one of "text" or "json_object", but got: json_schema'
            )
            if self.profile.json_schema == "refused_500":
                return _Reject(500, message, type="server_error")
            return _Reject(400, message)
        if not isinstance(spec, dict) or not isinstance(spec.get("schema"), dict):
            message = "Missing required parameter: 'response_format.json_schema'."
            return _Reject(
                400, message, param="response_format.json_schema", code="missing_required_parameter"
            )
        name = spec.get("name")
        if self.profile.strict_schemas and not NAME_PATTERN.match(str(name)):
            message = (
                f"Invalid 'response_format.json_schema.name': string does not match "
                f"pattern. Expected a string that matches the pattern "
                f"'{NAME_PATTERN.pattern}'."
            )
            return _Reject(
                400, message, param="response_format.json_schema.name", code="invalid_value"
            )
        strict = self.profile.strict_schemas and spec.get("strict") is True
        if strict and (violations := find_violations(spec["schema"])):
            first = violations[0]
            message = (
                f"Invalid schema for response_format '{name}': In context="
                f"{first.path!r}, {first.problem}."
            )
            return _Reject(400, message, param="response_format", code="invalid_json_schema")
        return None

    def _check_images(self, request: _Request) -> _Reject | None:
        for where, part in _image_parts(request.body):
            image = part.get("image_url") if isinstance(part.get("image_url"), dict) else {}
            detail = image.get("detail")
            if reject := self._check_detail(request.model, detail, where):
                return reject
            size = _image_size(str(image.get("url", "")))
            if size is None:
                if not self.profile.checks_images:
                    size = (512, 512)
                else:
                    message = (
                        "You uploaded an unsupported image. Please make sure your image "
                        "has of one the following formats: ['png', 'jpeg', 'gif', "
                        "'webp']."
                    )
                    return _Reject(400, message, code="invalid_image_format")
            request.images.append(_Image(detail, *size))
        return None

    def _check_detail(self, model: str, detail: Any, where: str) -> _Reject | None:
        if not self.profile.checks_images or detail is None:
            return None
        efforts = OPENAI_EFFORTS.get(model)
        allowed = DETAILS + (("original",) if efforts and efforts.original_detail else ())
        if detail in allowed:
            return None
        message = f"Invalid value: '{detail}'. Supported values are: {_listing(allowed)}."
        return _Reject(400, message, param=f"{where}.image_url.detail", code="invalid_value")

    def _check_context(self, request: _Request) -> _Reject | None:
        if not self.profile.context_limit:
            return None
        param, out = self._limit(request.body)
        out = out or 0
        limit = self.max_model_len
        if out > limit:
            message = (
                f"{param}={out} cannot be greater than max_model_len={limit}. Please "
                f"request fewer output tokens. (parameter={param}, value={out})"
            )
            return _Reject(400, message, type="BadRequestError", param=param)
        prompt = self._prompt_tokens(request)
        max_input = limit - out
        if prompt <= max_input:
            return None
        seen = min(prompt, max_input + 1)
        least = "at least " if seen == max_input + 1 else ""
        message = (
            f"This model's maximum context length is {limit} tokens. However, you "
            f"requested {out} output tokens and your prompt contains {least}{seen} input "
            f"tokens, for a total of {least}{seen + out} tokens. Please reduce the length "
            "of the input prompt or the number of requested output tokens. "
            f"(parameter=input_tokens, value={seen})"
        )
        return _Reject(400, message, type="BadRequestError", param="input_tokens")

    # -- answers ---------------------------------------------------------------------

    def _complete(self, request: _Request, fault: Fault | None) -> Scripted:
        answer = model_answer(request.body, self.stop_at)
        outcome = fault(answer) if callable(fault) else fault
        if isinstance(outcome, Scripted):
            return outcome
        if isinstance(outcome, ModelRefusal):
            return self._reply(request, None, outcome.text)
        content = answer if outcome is None else outcome
        text = content if isinstance(content, str) else json.dumps(content)
        return self._reply(request, text, None)

    def _reply(self, request: _Request, text: str | None, refusal: str | None) -> Scripted:
        param, limit = self._limit(request.body)
        sent_param, sent_value = _sent_limit(request.body)
        reasoning = self._reasoning_tokens(request)
        visible = _tokens(text or refusal or "")
        finish = "stop"
        if limit is not None and reasoning + visible > limit:
            finish, reasoning = "length", min(reasoning, limit)
            visible = limit - reasoning
            text = (text or "")[: visible * 4]
        usage = self._usage(request, visible + reasoning, reasoning)
        message = {"role": "assistant", "content": text, "refusal": refusal, "annotations": []}
        choice = {"index": 0, "message": message, "logprobs": None, "finish_reason": finish}
        body = {
            "id": f"chatcmpl-emulated-{len(self.served) + 1}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": request.model or self.model,
            "choices": [choice],
            "usage": usage,
            "system_fingerprint": None,
        }
        served = Served(
            role=schema_name(request.body),
            token_param=sent_param,
            token_value=sent_value,
            limit_ignored=sent_param is not None and param is None,
            reasoning_effort=request.body.get("reasoning_effort"),
            structured=request.structured,
            images=len(request.images),
            details=tuple(i.detail for i in request.images),
            usage=usage,
            finish_reason=finish,
        )
        with self._lock:
            self.served.append(served)
        return Scripted(200, body)

    def _usage(self, request: _Request, completion: int, reasoning: int) -> dict[str, Any]:
        prompt = self._prompt_tokens(request)
        usage: dict[str, Any] = {
            "prompt_tokens": prompt,
            "completion_tokens": completion,
            "total_tokens": prompt + completion,
        }
        if self.profile.usage_details:
            cached = min(self._cached_tokens(request), prompt)
            usage["prompt_tokens_details"] = {"cached_tokens": cached, "audio_tokens": 0}
            usage["completion_tokens_details"] = {
                "reasoning_tokens": reasoning,
                "audio_tokens": 0,
                "accepted_prediction_tokens": 0,
                "rejected_prediction_tokens": 0,
            }
        return usage

    def _cached_tokens(self, request: _Request) -> int:
        """OpenAI's automatic prompt caching: the longest prefix this request shares with
        an earlier one, counted only from 1024 tokens on and in steps of 128."""
        segments = prompt_segments(request.body)
        with self._lock:
            shared = max((shared_tokens(segments, s) for s in self._prefixes), default=0)
            self._prefixes.append(segments)
        return 0 if shared < CACHE_MIN_TOKENS else shared - (shared - CACHE_MIN_TOKENS) % 128

    def _limit(self, body: dict[str, Any]) -> tuple[str | None, int | None]:
        """The completion limit the provider reads: (parameter, value), or (None, None)."""
        for name in self.profile.limit_params:
            if body.get(name) is not None:
                return name, int(body[name])
        return None, None

    def _reasoning_tokens(self, request: _Request) -> int:
        if self.profile.reasoning != "per_model":
            return 0
        effort = request.body.get("reasoning_effort") or _efforts(request.model).default
        return self.reasoning_tokens.get(effort, 0)

    def _prompt_tokens(self, request: _Request) -> int:
        text = _tokens(user_text(request.body))
        count = (
            _openai_image_tokens
            if self.profile.image_tokens == "openai_tiles"
            else _qwen_image_tokens
        )
        return text + sum(count(image) for image in request.images)

    def _refuse(self, reject: _Reject) -> Scripted:
        body, code = _error_body(self.profile.error_shape, reject)
        with self._lock:
            self.refusals.append(Refusal(reject.status, code, reject.param, reject.message))
        return Scripted(reject.status, body)


# -- helpers -------------------------------------------------------------------------


def _with_model(profile: Profile, model: str | None) -> Profile:
    """The profile serving `model`: one of an OpenAI profile's ids, or any id elsewhere."""
    if model is None or model in profile.models:
        return profile
    if profile.error_shape == "openai":
        raise ValueError(f"{profile.name} serves {profile.models}, not {model!r}")
    return replace(profile, models=(model,))


def _efforts(model: str) -> Efforts:
    """The reasoning efforts of `model`'s family (gpt-5's for an id outside the table)."""
    return OPENAI_EFFORTS.get(model, _GPT5)


def _token_table(override: int | dict[str, int] | None) -> dict[str, int]:
    if override is None:
        return dict(REASONING_TOKENS)
    if isinstance(override, int):
        return dict.fromkeys(REASONING_TOKENS, override)
    return REASONING_TOKENS | override


def _error_body(shape: ErrorShape, reject: _Reject) -> tuple[dict[str, Any], str | int | None]:
    """The provider's error body for `reject`, and the value of its `code` field."""
    if shape == "vllm":
        kind = reject.type if reject.type != "invalid_request_error" else "BadRequestError"
        return {
            "error": {
                "message": reject.message,
                "type": kind,
                "param": reject.param,
                "code": reject.status,
            }
        }, reject.status
    if shape == "llama":
        return {
            "error": {"code": reject.status, "message": reject.message, "type": reject.type}
        }, reject.status
    error = {
        "message": reject.message,
        "type": reject.type,
        "param": reject.param,
        "code": reject.code,
    }
    return {"error": error}, reject.code


def _sent_limit(body: dict[str, Any]) -> tuple[str | None, int | None]:
    for name in ("max_completion_tokens", "max_tokens"):
        if body.get(name) is not None:
            return name, int(body[name])
    return None, None


def _image_parts(body: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    for i, message in enumerate(body.get("messages") or []):
        content = message.get("content") if isinstance(message, dict) else None
        if isinstance(content, list):
            for j, part in enumerate(content):
                if isinstance(part, dict) and part.get("type") == "image_url":
                    yield f"messages[{i}].content[{j}]", part


def _image_size(url: str) -> tuple[int, int] | None:
    """(width, height) of a base64 PNG/JPEG/GIF/WEBP data URL whose bytes match its type."""
    match = re.fullmatch(r"data:image/(png|jpeg|jpg|gif|webp);base64,(.+)", url, re.DOTALL)
    if not match:
        return None
    kind = "jpeg" if match.group(1) == "jpg" else match.group(1)
    try:
        data = base64.b64decode(match.group(2), validate=True)
    except (binascii.Error, ValueError):
        return None
    if not data.startswith(IMAGE_FORMATS[kind]):
        return None
    return _dimensions(kind, data)


def _dimensions(kind: str, data: bytes) -> tuple[int, int] | None:
    try:
        if kind == "png":
            return struct.unpack(">II", data[16:24])
        if kind == "gif":
            return struct.unpack("<HH", data[6:10])
        if kind == "jpeg":
            return _jpeg_dimensions(data)
        return (512, 512) if data[8:12] == b"WEBP" else None
    except struct.error:
        return None


def _jpeg_dimensions(data: bytes) -> tuple[int, int] | None:
    """The size in the first start-of-frame marker of a JPEG."""
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        length = struct.unpack(">H", data[i + 2 : i + 4])[0]
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            height, width = struct.unpack(">HH", data[i + 5 : i + 9])
            return width, height
        i += 2 + length
    return None


CACHE_MIN_TOKENS = 1024


def prompt_segments(body: dict[str, Any]) -> list[tuple]:
    """A request's prompt in order as segments: ("role", r) per message, ("text", t) per
    text part, ("image", url, tokens) per image (tokens by the gpt-4o tile formula)."""
    out: list[tuple] = []
    for m in body["messages"]:
        out.append(("role", m["role"]))
        parts = m["content"] if isinstance(m["content"], list) else [m["content"]]
        for p in parts:
            if isinstance(p, str) or p.get("type") == "text":
                out.append(("text", p if isinstance(p, str) else p["text"]))
            else:
                url = str(p["image_url"].get("url", ""))
                size = _image_size(url) or (512, 512)
                image = _Image(p["image_url"].get("detail"), *size)
                out.append(("image", url, _openai_image_tokens(image)))
    return out


def shared_tokens(a: list[tuple], b: list[tuple]) -> int:
    """Tokens of the longest common prefix of two prompts' segments (text at 4
    characters a token, images whole)."""
    chars, tokens = 0, 0
    for x, y in zip(a, b, strict=False):
        if x == y:
            chars += len(x[1]) if x[0] == "text" else 0
            tokens += x[2] if x[0] == "image" else 0
            continue
        if x[0] == y[0] == "text":
            chars += _common_chars(x[1], y[1])
        break
    return tokens + chars // 4


def _common_chars(a: str, b: str) -> int:
    """The length of the longest common prefix of two strings."""
    n = min(len(a), len(b))
    return next((i for i in range(n) if a[i] != b[i]), n)


def _openai_image_tokens(image: _Image) -> int:
    """OpenAI's gpt-4o formula: 85 at detail low, else 85 + 170 per 512-px tile."""
    if image.detail == "low":
        return 85
    width, height = image.width, image.height
    scale = min(1.0, 2048 / max(width, height))
    width, height = width * scale, height * scale
    scale = min(1.0, 768 / min(width, height))
    width, height = width * scale, height * scale
    return 85 + 170 * math.ceil(width / 512) * math.ceil(height / 512)


def _qwen_image_tokens(image: _Image) -> int:
    """Qwen2.5-VL: one token per 28x28 pixels (14-px patches merged 2x2)."""
    return math.ceil(image.width / 28) * math.ceil(image.height / 28)


def _tokens(text: str) -> int:
    return math.ceil(len(text) / 4)


def _mask(key: str) -> str:
    return key if len(key) <= 12 else key[:8] + "*" * (len(key) - 12) + key[-4:]


def _num(value: Any) -> str:
    return str(int(value)) if isinstance(value, float) and value.is_integer() else str(value)


def _listing(values: tuple[str, ...], last: str = "and") -> str:
    quoted = [f"'{v}'" for v in values]
    if len(quoted) <= 2:
        return f" {last} ".join(quoted)
    return ", ".join(quoted[:-1]) + f", {last} {quoted[-1]}"
