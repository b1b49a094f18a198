"""What a model call returns: the validated reply or an error, and one record per attempt."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Generic, Literal

from navprobe.reasoning.structured import StructuredMode, T

ErrorKind = Literal[
    "timeout",  # no reply within the role's timeout
    "connection",  # the server could not be reached
    "http",  # an HTTP error status (the message names it)
    "structured_rejected",  # the server refused json_schema; the backend now uses json_object
    "token_param_rejected",  # the server refused the token parameter's name; now the other
    "refusal",  # the model refused to answer (its refusal text is the message)
    "empty",  # a reply without choices or text content
    "truncated",  # finish_reason "length"; the next attempt gets more max_tokens
    "json",  # the reply text is not JSON
    "validation",  # the JSON does not match the schema
    "check",  # the caller's semantic check refused the reply
    "cache_miss",  # replay mode and the request was never recorded
]


@dataclass(frozen=True)
class AttemptRecord:
    """One attempt of a call (one request, or one cache lookup).

    `max_tokens` is the limit sent, under the name `token_param`; `retry_delay_s` the
    sleep before the next attempt; `request_key` the cache key of the canonical request;
    `call_id` the attempt's line in the episode's call log (`call_log`; None when none is
    kept, and in traces written before it existed).
    Token counts are None when the server reports no usage; `completion_tokens`
    includes `reasoning_tokens`, `prompt_tokens` includes `cached_tokens` (served from
    the provider's prefix cache, billed at its cached rate).
    """

    role: str
    model: str
    attempt: int
    structured: StructuredMode
    max_tokens: int
    request_key: str
    token_param: str = "max_tokens"
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    reasoning_tokens: int | None = None
    cached_tokens: int | None = None
    latency_s: float = 0.0
    cache_hit: bool = False
    finish_reason: str | None = None
    error_kind: ErrorKind | None = None
    error: str | None = None
    retry_delay_s: float | None = None
    call_id: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


@dataclass(frozen=True)
class CallResult(Generic[T]):
    """A validated `reply`, or `error` (why every attempt failed), and the attempt records."""

    reply: T | None
    error: str | None
    records: tuple[AttemptRecord, ...]

    @property
    def ok(self) -> bool:
        """True when a validated reply came back."""
        return self.reply is not None
