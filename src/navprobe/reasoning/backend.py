"""The OpenAI-compatible backend: one validated, typed reply per call, or an error.

A call has an attempt budget (3 by default) shared by transport errors, truncated,
unparsable, invalid, refused and check-refused replies. Transport errors (connection,
timeout, HTTP 408/409/429/5xx) are retried after an exponential backoff with jitter, or
after the server's `Retry-After` (capped). A truncated reply is retried with twice the
completion-token limit (capped), and the raised limit is kept for the role; one cut off
at the cap is final, naming the role, the limit and how to raise it. A reply that
fails parsing, validation or the caller's check is answered with the precise problem and
retried. Every other HTTP 400 (a context length exceeded, a bad parameter) is final and
carries the server's own message.

Two discoveries about the server happen at most once per backend and do not spend the
budget: in `auto` structured mode, an error about the response format (a 400 or a 5xx
whose `param` starts with `response_format`, whose code is `invalid_json_schema`, or
whose message names json_schema or response_format) switches to json_object for good;
with `token_param: auto`, a 400 that refuses the token parameter's name switches that
model to the other name. A bad reply never raises: it ends in `CallResult.error`. The
SDK's own retries are off so the budget is ours. Given a `CallLog`, every attempt's
request as sent and its raw reply are logged (`call_log`), the record naming its line.
"""

from __future__ import annotations

import json
import math
import random
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, Generic

from openai import APIConnectionError, APIStatusError, APITimeoutError, OpenAI
from openai.types.chat import ChatCompletion

from navprobe.reasoning.cache import CacheMiss, Completion, ResponseCache, request_key
from navprobe.reasoning.call_log import CallLog
from navprobe.reasoning.config import NO_KEY, BackendConfig, RoleConfig, resolve_api_key
from navprobe.reasoning.messages import EncodedMessage, Message, encode_messages
from navprobe.reasoning.model_families import family_of
from navprobe.reasoning.result import AttemptRecord, CallResult, ErrorKind
from navprobe.reasoning.structured import (
    Check,
    Rejection,
    StructuredMode,
    T,
    feedback_message,
    json_instruction,
    judge,
    response_format,
    strict_schema,
)

RETRYABLE_STATUS = frozenset({408, 409, 429})
TOKEN_PARAMS = ("max_tokens", "max_completion_tokens")
DISCOVERIES = frozenset({"structured_rejected", "token_param_rejected"})
_MAX_MESSAGE = 300
_REFUSES = ("unsupported", "not supported", "unrecognized", "unknown parameter",
            "extra inputs", "not permitted")  # fmt: skip


@dataclass(frozen=True)
class _Failure:
    """A failed attempt: its kind and message, and what the next attempt should do."""

    kind: ErrorKind
    message: str
    final: bool = False  # retrying cannot help
    backoff: bool = False  # sleep before the next attempt
    retry_after_s: float | None = None  # the server's requested delay
    repair: tuple[EncodedMessage, ...] = ()  # the rejected reply and feedback to append


class OpenAIBackend:
    """Calls any OpenAI-compatible chat-completions endpoint, per-role settings from config.

    `cache` replays or records replies; `call_log` keeps every attempt's request and reply;
    `sleep` and `rng` drive the backoff (inject them in tests). The API key comes from the
    environment (`config.api_key_env`, then OPENAI_API_KEY, else a dummy for local
    servers) and is kept only by the SDK client.
    """

    def __init__(
        self,
        config: BackendConfig,
        *,
        cache: ResponseCache | None = None,
        call_log: CallLog | None = None,
        sleep: Callable[[float], None] = time.sleep,
        rng: random.Random | None = None,
    ) -> None:
        self.config = config
        self.cache, self.call_log = cache, call_log
        self._sleep = sleep
        self._rng = rng or random.Random()
        self._json_schema_ok = config.structured != "json_object"
        self._token_params: dict[str, str] = {}  # model -> name learnt from a refusal
        self._max_tokens: dict[str, int] = {}  # role -> limit raised after truncation
        self._client = OpenAI(
            api_key=resolve_api_key(config.api_key_env), base_url=config.base_url, max_retries=0
        )

    def __repr__(self) -> str:
        return f"OpenAIBackend(base_url={self.config.base_url!r}, structured={self.structured!r})"

    @property
    def structured(self) -> StructuredMode:
        """The structured-output mode requests use now."""
        return "json_schema" if self._json_schema_ok else "json_object"

    def token_param(self, model: str) -> str:
        """The name the completion-token limit is sent under for `model` now."""
        if model in self._token_params:
            return self._token_params[model]
        setting = self.config.token_param
        return family_of(model).token_param if setting == "auto" else setting

    def max_tokens(self, role: str) -> int:
        """Role `role`'s completion-token limit now (raised after a truncated reply)."""
        return self._max_tokens.get(role, self.config.role(role).max_tokens)

    def in_use(self) -> dict[str, Any]:
        """What requests carry now, learnt or raised during the run: the structured mode,
        and per role its model, token parameter and completion-token limit."""
        roles = {
            name: {"model": r.model, "token_param": self.token_param(r.model),
                   "max_tokens": self.max_tokens(name)}
            for name, r in self.config.roles.items()
        }  # fmt: skip
        return {"structured": self.structured, "roles": roles}

    def call(
        self,
        role: str,
        messages: Sequence[Message],
        schema: type[T],
        *,
        check: Check[T] | None = None,
    ) -> CallResult[T]:
        """Ask role `role` for a reply matching `schema` (and `check`, if given).

        Raises only for programming errors: an unknown role, no messages, or an exception
        raised by `check`.
        """
        if not messages:
            raise ValueError("a call needs at least one message")
        return _Call(self, role, self.config.role(role), messages, schema, check).run()

    def close(self) -> None:
        """Close the HTTP client and the response cache this backend was given."""
        self._client.close()
        if self.cache is not None:
            self.cache.close()

    def __enter__(self) -> OpenAIBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _fall_back_to_json_object(self) -> None:
        self._json_schema_ok = False

    def _switch_token_param(self, model: str, refused: str) -> str | None:
        """The other token parameter for `model`, once, and only with `token_param: auto`."""
        if self.config.token_param != "auto" or model in self._token_params:
            return None
        other = TOKEN_PARAMS[1 - TOKEN_PARAMS.index(refused)]
        self._token_params[model] = other
        return other

    def _keep_max_tokens(self, role: str, limit: int) -> None:
        self._max_tokens[role] = limit

    def _redact(self, text: str) -> str:
        """`text` with the API key masked."""
        key = self._client.api_key
        return text.replace(key, "***") if key and key != NO_KEY else text

    def _scrub(self, text: str) -> str:
        """An error message from the server: redacted, and cut to `_MAX_MESSAGE`."""
        text = self._redact(text)
        return text if len(text) <= _MAX_MESSAGE else text[: _MAX_MESSAGE - 3] + "..."


class _Call(Generic[T]):
    """The attempts of one call; the conversation grows with rejected replies and feedback."""

    def __init__(
        self,
        backend: OpenAIBackend,
        role: str,
        settings: RoleConfig,
        messages: Sequence[Message],
        schema: type[T],
        check: Check[T] | None,
    ) -> None:
        cfg = backend.config
        self.backend, self.role, self.settings = backend, role, settings
        self.schema, self.check = schema, check
        self.json_schema = strict_schema(schema)
        self.convo = encode_messages(
            messages, quality=cfg.jpeg_quality, max_size=cfg.image_max_size
        )
        self.max_tokens = backend.max_tokens(role)
        self.records: list[AttemptRecord] = []

    def run(self) -> CallResult[T]:
        budget, spent, attempt = self.backend.config.attempts, 0, 0
        while spent < budget:
            attempt += 1
            outcome = self._attempt(attempt, last=spent + 1 == budget)
            if not isinstance(outcome, _Failure):
                return CallResult(outcome, None, tuple(self.records))
            if outcome.final:
                return self._error(f"{outcome.kind}: {outcome.message}")
            spent += outcome.kind not in DISCOVERIES
            self.convo = [*self.convo, *outcome.repair]
        last = self.records[-1]
        hint = ("; raise --max-tokens (every role) or the role's max_tokens in "
                "--model-config" if last.error_kind == "truncated" else "")  # fmt: skip
        return self._error(
            f"no valid reply in {budget} attempts; last {last.error_kind}: {last.error}{hint}"
        )

    def _attempt(self, attempt: int, last: bool) -> T | _Failure:
        mode, max_tokens = self.backend.structured, self.max_tokens
        token_param = self.backend.token_param(self.settings.model)
        key = self._key(max_tokens)
        start = time.monotonic()
        fetched, hit = self._fetch(key, mode, max_tokens, token_param)
        latency = 0.0 if hit else time.monotonic() - start
        outcome = self._judge(fetched) if isinstance(fetched, Completion) else fetched
        failure = outcome if isinstance(outcome, _Failure) else None
        delay = None
        if failure is not None and failure.backoff and not last:
            delay = self._delay(attempt, failure.retry_after_s)
        head = AttemptRecord(self.role, self.settings.model, attempt, mode, max_tokens, key,
                             token_param)  # fmt: skip
        self.records.append(self._logged(_filled(head, fetched, hit, latency, failure, delay),
                                         mode, fetched))  # fmt: skip
        if delay is not None:
            self.backend._sleep(delay)
        return outcome

    def _logged(self, record: AttemptRecord, mode: StructuredMode,
                fetched: Completion | _Failure) -> AttemptRecord:  # fmt: skip
        """`record` with its call-log line, written now (unchanged without a log)."""
        log = self.backend.call_log
        if log is None:
            return record
        reply = fetched if isinstance(fetched, Completion) else None
        call_id = log.append(record, self._sent(mode), reply, self.backend._redact)
        return replace(record, call_id=call_id)

    def _sent(self, mode: StructuredMode) -> list[EncodedMessage]:
        """The conversation as sent in `mode` (JSON mode adds the schema instruction)."""
        if mode == "json_object":
            return _with_system_text(self.convo, json_instruction(self.json_schema))
        return self.convo

    def _key(self, max_tokens: int) -> str:
        """The cache key; it holds the configured `structured` setting, not the mode in use,
        so that keys recorded after an `auto` fallback still match in replay."""
        settings = self.settings
        request = {
            "model": settings.model,
            "messages": [m.canonical() for m in self.convo],
            "schema": self.json_schema,
            "max_tokens": max_tokens,
            "temperature": settings.temperature,
            "reasoning_effort": settings.reasoning_effort,
            "structured": self.backend.config.structured,
        }
        if settings.image_detail is not None:  # absent otherwise: older keys still match
            request["image_detail"] = settings.image_detail
        return request_key(request)

    def _fetch(
        self, key: str, mode: StructuredMode, max_tokens: int, token_param: str
    ) -> tuple[Completion | _Failure, bool]:
        cache = self.backend.cache
        if cache is not None:
            try:
                cached = cache.get(key, self.role)
            except CacheMiss as miss:
                return _Failure("cache_miss", str(miss), final=True), False
            if cached is not None:
                return cached, True
        fetched = self._send(mode, max_tokens, token_param)
        if cache is not None and isinstance(fetched, Completion):
            cache.put(key, self.role, self.settings.model, fetched)
        return fetched, False

    def _send(
        self, mode: StructuredMode, max_tokens: int, token_param: str
    ) -> Completion | _Failure:
        try:
            response = self.backend._client.chat.completions.create(
                **self._request(mode, max_tokens, token_param)
            )
        except APITimeoutError:
            return _Failure("timeout", f"no reply within {self.settings.timeout_s} s", backoff=True)
        except APIConnectionError as err:
            return _Failure("connection", self.backend._scrub(str(err)), backoff=True)
        except APIStatusError as err:
            return self._status_failure(err, mode, token_param)
        except json.JSONDecodeError:  # the SDK lets this through for a bad JSON body
            return _Failure("http", "the response body is not valid JSON", backoff=True)
        if not isinstance(response, ChatCompletion):  # e.g. a text/plain body
            return _Failure("http", "the response is not a chat completion", backoff=True)
        if not response.choices:
            return _Failure("empty", "the response has no choices")
        choice, usage = response.choices[0], response.usage
        message = choice.message
        details = getattr(usage, "completion_tokens_details", None)
        prompt_details = getattr(usage, "prompt_tokens_details", None)
        return Completion(
            text=message.content if message else None,
            finish_reason=choice.finish_reason,
            prompt_tokens=usage.prompt_tokens if usage else None,
            completion_tokens=usage.completion_tokens if usage else None,
            reasoning_tokens=getattr(details, "reasoning_tokens", None),
            refusal=getattr(message, "refusal", None) or None,
            cached_tokens=getattr(prompt_details, "cached_tokens", None),
        )

    def _request(self, mode: StructuredMode, max_tokens: int, token_param: str) -> dict[str, Any]:
        settings = self.settings
        request: dict[str, Any] = {
            "model": settings.model,
            "messages": [m.to_openai(settings.image_detail) for m in self._sent(mode)],
            "response_format": response_format(mode, self.schema, self.json_schema),
            token_param: max_tokens,
            "timeout": settings.timeout_s,
        }
        if settings.temperature is not None:
            request["temperature"] = settings.temperature
        if settings.reasoning_effort is not None:
            request["reasoning_effort"] = settings.reasoning_effort
        return request

    def _status_failure(self, err: APIStatusError, mode: StructuredMode,
                        token_param: str) -> _Failure:  # fmt: skip
        backend, status = self.backend, err.status_code
        info = _server_error(err)
        message = backend._scrub(f"HTTP {status}: {info.message}")
        if status == 400 and _refuses_param(info, token_param):
            other = backend._switch_token_param(self.settings.model, token_param)
            if other is not None:
                return _Failure("token_param_rejected", f"{message}; now sending {other}")
        auto = mode == "json_schema" and backend.config.structured == "auto"
        if auto and (status == 400 or status >= 500) and _about_response_format(info):
            backend._fall_back_to_json_object()
            return _Failure("structured_rejected", f"{message}; now using json_object")
        if status in RETRYABLE_STATUS or status >= 500:
            delay = _retry_after(err.response.headers)
            return _Failure("http", message, backoff=True, retry_after_s=delay)
        return _Failure("http", message, final=True)

    def _judge(self, completion: Completion) -> T | _Failure:
        if completion.finish_reason == "length":
            sent = self.max_tokens
            cap = max(sent, self.backend.config.max_tokens_cap)
            if sent >= cap:  # no more to give: another attempt would be cut off again
                return _Failure("truncated", cut_at_cap(sent), final=True)
            self.max_tokens = min(cap, 2 * sent)
            self.backend._keep_max_tokens(self.role, self.max_tokens)
            note = f"reply cut at max_tokens={sent}; next attempt max_tokens={self.max_tokens}"
            return _Failure("truncated", note)
        if completion.refusal:
            return _Failure("refusal", self.backend._scrub(completion.refusal))
        if completion.text is None:
            return _Failure("empty", "the reply has no text content")
        outcome = judge(completion.text, self.schema, self.check)
        if isinstance(outcome, Rejection):
            repair = (
                EncodedMessage("assistant", (completion.text,)),
                EncodedMessage("user", (feedback_message(outcome),)),
            )
            return _Failure(outcome.kind, outcome.feedback, repair=repair)
        return outcome

    def _delay(self, attempt: int, retry_after_s: float | None) -> float:
        cfg = self.backend.config
        if retry_after_s is not None:
            return min(retry_after_s, cfg.retry_after_max_s)
        ceiling = min(cfg.backoff_max_s, cfg.backoff_base_s * 2 ** (attempt - 1))
        return ceiling * (0.5 + 0.5 * self.backend._rng.random())

    def _error(self, message: str) -> CallResult[T]:
        return CallResult(None, f"{self.role}: {message}", tuple(self.records))


def cut_at_cap(limit: int) -> str:
    """What to do about a reply cut off at the highest completion-token limit (the call's
    error names the role before it)."""
    return (f"the reply was cut off at max_tokens={limit}, the highest limit "
            "(max_tokens_cap): raise it with --max-tokens N (every role) or the role's "
            "max_tokens and max_tokens_cap in --model-config")  # fmt: skip


def _filled(
    record: AttemptRecord,
    fetched: Completion | _Failure,
    hit: bool,
    latency: float,
    failure: _Failure | None,
    delay: float | None,
) -> AttemptRecord:
    """`record` completed with what the attempt received and why it failed."""
    got = fetched if isinstance(fetched, Completion) else Completion(None)
    return replace(
        record,
        prompt_tokens=got.prompt_tokens,
        completion_tokens=got.completion_tokens,
        reasoning_tokens=got.reasoning_tokens,
        cached_tokens=got.cached_tokens,
        latency_s=latency,
        cache_hit=hit,
        finish_reason=got.finish_reason,
        error_kind=failure.kind if failure else None,
        error=failure.message if failure else None,
        retry_delay_s=delay,
    )


def _with_system_text(convo: list[EncodedMessage], text: str) -> list[EncodedMessage]:
    """Add `text` to the leading system message, or put a system message first."""
    if convo and convo[0].role == "system":
        return [EncodedMessage("system", (*convo[0].parts, text)), *convo[1:]]
    return [EncodedMessage("system", (text,)), *convo]


@dataclass(frozen=True)
class _ServerError:
    """An error body's fields: OpenAI's `{error: {message, type, param, code}}`, vLLM's
    `{object: error, message, type, param, code}`, or a bare string."""

    message: str
    code: str | None = None
    param: str | None = None


def _server_error(err: APIStatusError) -> _ServerError:
    body = err.body  # the SDK unwraps an "error" object
    if isinstance(body, str) and body:
        return _ServerError(body)
    if not isinstance(body, Mapping):
        return _ServerError(err.message)
    text, code, param = body.get("message"), body.get("code"), body.get("param")
    return _ServerError(
        text if isinstance(text, str) and text else err.message,
        str(code) if code is not None else None,
        param if isinstance(param, str) else None,
    )


def _refuses_param(info: _ServerError, name: str) -> bool:
    """True when the error refuses the parameter `name` itself (not its value: a limit
    above the context length names the parameter too)."""
    text = info.message.lower()
    if "context length" in text or "too large" in text:
        return False
    return info.param == name or (name in text and any(w in text for w in _REFUSES))


def _about_response_format(info: _ServerError) -> bool:
    text = info.message.lower()
    return (
        (info.param or "").startswith("response_format")
        or info.code == "invalid_json_schema"
        or "json_schema" in text
        or "response_format" in text
    )


def _retry_after(headers: Mapping[str, str]) -> float | None:
    """The `Retry-After` header in seconds, if present and numeric."""
    try:
        seconds = float(headers.get("retry-after"))
    except (TypeError, ValueError):
        return None
    return seconds if math.isfinite(seconds) and seconds >= 0 else None
