"""Model cost of an episode: calls and tokens per role, read from its trace, and a price.

Every attempt record in a step's `model_calls` counts as one call of its role. A cache
hit is counted (`cache_hits`) but its tokens are not: nothing was sent. `cached_tokens`
are the prompt tokens a provider served from its prefix cache (part of `prompt_tokens`).
The price is estimated from a price table (USD per million prompt and completion tokens,
and cached prompt tokens when the table gives `cached_prompt`, per model name); a model
missing from the table, or a server that reports no usage, leaves the price unknown
(None) rather than guessing zero.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

OFFLINE_MODELS = frozenset({"scripted", "random"})  # reasoners that run no model
# completion_tokens include reasoning_tokens, prompt_tokens include cached_tokens (the
# server's own split, when it reports it)
ROLE_FIELDS = ("calls", "prompt_tokens", "completion_tokens", "reasoning_tokens",
               "cached_tokens", "cache_hits", "errors", "latency_s")  # fmt: skip
TOKEN_FIELDS = ROLE_FIELDS[1:5]


class ModelPrice(BaseModel):
    """USD per million tokens; `cached_prompt` for prompt tokens served from the
    provider's prefix cache (the `prompt` rate when not given)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    prompt: float = Field(ge=0)
    completion: float = Field(ge=0)
    cached_prompt: float | None = Field(None, ge=0)


PriceTable = Mapping[str, ModelPrice]


def load_prices(path: str | Path) -> dict[str, ModelPrice]:
    """A price table from YAML or JSON: `{model: {prompt: USD/1M, completion: USD/1M}}`,
    optionally `cached_prompt: USD/1M` beside them."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"{path}: cannot read the price table ({e.strerror or e})") from None
    except yaml.YAMLError as e:
        raise ValueError(f"{path}: not valid YAML/JSON ({' '.join(str(e).split())})") from None
    if not isinstance(raw, dict) or not raw:
        raise ValueError(f"{path}: expected {{model: {{prompt: ..., completion: ...}}}}")
    try:
        return {str(model): ModelPrice.model_validate(p) for model, p in raw.items()}
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(x) for x in first["loc"])
        raise ValueError(f"{path}: {where}: {first['msg']} (USD per 1M tokens)") from None


def _add_call(acc: dict[str, float], call: Mapping[str, Any]) -> None:
    acc["calls"] += 1
    acc["latency_s"] += call.get("latency_s") or 0.0
    if call.get("error_kind"):
        acc["errors"] += 1
    if call.get("cache_hit"):
        acc["cache_hits"] += 1
        return
    for key in TOKEN_FIELDS:
        acc[key] += call.get(key) or 0


def _price(calls: Iterable[Mapping[str, Any]], prices: PriceTable | None) -> float | None:
    if prices is None:
        return None
    total = 0.0
    for call in calls:
        if call.get("cache_hit") or (call.get("error_kind") and not call.get("prompt_tokens")):
            continue
        price = prices.get(call.get("model", ""))
        if price is None or call.get("prompt_tokens") is None:
            return None
        sent, got = call["prompt_tokens"], call.get("completion_tokens") or 0
        cached = min(call.get("cached_tokens") or 0, sent)
        cached_rate = price.prompt if price.cached_prompt is None else price.cached_prompt
        total += ((sent - cached) * price.prompt + cached * cached_rate
                  + got * price.completion) / 1e6  # fmt: skip
    return round(total, 6)


def trace_costs(steps: Iterable[Mapping[str, Any]], prices: PriceTable | None = None) -> dict:
    """`{"by_role": {role: {calls, prompt_tokens, ...}}, "calls", "prompt_tokens",
    "completion_tokens", "reasoning_tokens", "cached_tokens", "price_usd"}` over every
    step of a trace.

    Offline reasoners (scripted, random) record calls with model "scripted"/"random";
    they count as calls and cost nothing (their price is 0 when a table is given).
    """
    calls = [c for s in steps for c in s.get("model_calls", [])]
    by_role: dict[str, dict[str, float]] = {}
    for call in calls:
        _add_call(by_role.setdefault(call.get("role", "?"), dict.fromkeys(ROLE_FIELDS, 0)), call)
    for acc in by_role.values():
        acc["latency_s"] = round(acc["latency_s"], 4)
    paid = [c for c in calls if c.get("model") not in OFFLINE_MODELS]
    return {
        "by_role": by_role,
        **{k: sum(int(r[k]) for r in by_role.values()) for k in ROLE_FIELDS[:5]},
        "price_usd": _price(paid, prices),
    }
