"""Structured replies: strict JSON schemas from pydantic models, and judging a reply.

A reply is judged by parsing it as JSON, validating it against the schema and running the
caller's semantic check; a rejection carries compact feedback for the model.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, TypeVar

from pydantic import BaseModel, ValidationError

StructuredMode = Literal["json_schema", "json_object"]
T = TypeVar("T", bound=BaseModel)
Check = Callable[[T], str | None]

_SCHEMA_MAPS = ("properties", "$defs")
_SCHEMA_LISTS = ("anyOf", "oneOf", "allOf", "prefixItems")
_MAX_ERRORS = 8
# Keywords left out of every schema sent: OpenAI's fine-tuned models refuse the
# type-specific ones, other providers refuse the length ones, Azure refuses `default`.
_LEFT_OUT = (
    "default",
    "minLength",
    "maxLength",
    "pattern",
    "format",
    "minimum",
    "maximum",
    "exclusiveMinimum",
    "exclusiveMaximum",
    "multipleOf",
    "minItems",
    "maxItems",
)


@dataclass(frozen=True)
class Rejection:
    """Why a reply was refused: `kind` json, validation or check, and feedback for the model."""

    kind: Literal["json", "validation", "check"]
    feedback: str


def strict_schema(model: type[BaseModel]) -> dict[str, Any]:
    """The model's JSON schema in the form strict structured output accepts.

    Every object is closed (`additionalProperties: false`) and lists all its properties
    as required; a `$ref` with sibling keys is inlined; discriminated unions (`oneOf` +
    `discriminator`) become plain `anyOf`. Keywords some providers refuse are left out:
    the type-specific ones (`pattern`, `format`, `minimum`, `maximum`, the exclusive
    bounds, `multipleOf`, `minItems`, `maxItems`: OpenAI's fine-tuned models refuse
    them), `minLength` and `maxLength` (other OpenAI-compatible providers, and OpenAI's
    fine-tuned models) and every `default` (Azure). Replies are still validated against
    the pydantic model, so those constraints still hold (a reply breaking one is sent
    back with the problem, as any invalid reply).
    """
    root = model.model_json_schema()
    return _strict(root, root)


def response_format(mode: StructuredMode, model: type[BaseModel], schema: dict[str, Any]) -> dict:
    """The `response_format` request parameter for `mode`."""
    if mode == "json_object":
        return {"type": "json_object"}
    name = re.sub(r"[^A-Za-z0-9_-]", "_", model.__name__)[:64]
    return {"type": "json_schema", "json_schema": {"name": name, "schema": schema, "strict": True}}


def json_instruction(schema: dict[str, Any]) -> str:
    """The instruction that carries the schema when the server only offers JSON mode."""
    compact = json.dumps(schema, separators=(",", ":"), sort_keys=True)
    return f"Reply with a single JSON object that conforms to this JSON schema:\n{compact}"


def judge(text: str, model: type[T], check: Check[T] | None = None) -> T | Rejection:
    """Parse and validate `text` as `model`, then apply `check`; a Rejection on failure."""
    try:
        reply = model.model_validate_json(text)
    except ValidationError as err:
        errors = err.errors(include_url=False)
        kind = "json" if any(e["type"] == "json_invalid" for e in errors) else "validation"
        return Rejection(kind, describe_errors(errors))
    problem = check(reply) if check is not None else None
    return reply if problem is None else Rejection("check", problem)


def describe_errors(errors: list[Any]) -> str:
    """Validation errors as one compact line: `field.path: message (got value)`; ..."""
    shown = [_describe(e) for e in errors[:_MAX_ERRORS]]
    if len(errors) > _MAX_ERRORS:
        shown.append(f"and {len(errors) - _MAX_ERRORS} more errors")
    return "; ".join(shown)


def feedback_message(rejection: Rejection) -> str:
    """The user message that asks the model to correct a rejected reply."""
    return (
        f"Your previous reply was rejected ({rejection.kind} error): {rejection.feedback}\n"
        "Reply again with only the corrected JSON object."
    )


def _describe(error: Any) -> str:
    path = ".".join(str(p) for p in error["loc"]) or "(root)"
    text = f"{path}: {error['msg']}"
    value = error.get("input")
    scalar = isinstance(value, str | int | float | bool) or value is None
    if error["type"] not in ("missing", "json_invalid") and scalar:
        text += f" (got {json.dumps(value)[:60]})"
    return text


def _strict(node: dict[str, Any], root: dict[str, Any]) -> dict[str, Any]:
    if "$ref" in node and len(node) > 1:
        siblings = {k: v for k, v in node.items() if k != "$ref"}
        node = {**_resolve(root, node["$ref"]), **siblings}
    out = dict(node)
    if "oneOf" in out:  # strict mode accepts anyOf only; pydantic validates the union anyway
        out["anyOf"] = out.pop("oneOf")
    out.pop("discriminator", None)
    for key in _SCHEMA_MAPS:
        if isinstance(out.get(key), dict):
            out[key] = {name: _strict(sub, root) for name, sub in out[key].items()}
    for key in _SCHEMA_LISTS:
        if isinstance(out.get(key), list):
            out[key] = [_strict(sub, root) for sub in out[key]]
    for key in ("items", "additionalProperties"):
        if isinstance(out.get(key), dict):
            out[key] = _strict(out[key], root)
    if out.get("type") == "object":
        out.setdefault("additionalProperties", False)
    if isinstance(out.get("properties"), dict):
        out["required"] = list(out["properties"])
    for key in _LEFT_OUT:
        out.pop(key, None)
    return out


def _resolve(root: dict[str, Any], ref: str) -> dict[str, Any]:
    if not ref.startswith("#/"):
        raise ValueError(f"unsupported $ref {ref!r}")
    node: Any = root
    for key in ref[2:].split("/"):
        node = node[key]
    return node
