"""Per-role model settings: a YAML file (`--model-config`), command-line overrides, and
the paper's run shipped as a preset.

A file holds the endpoint options of `BackendConfig` at its top level, `defaults` for
every role, and `roles` with what differs per role (`RoleConfig` fields)::

    base_url: http://127.0.0.1:8000/v1     # omitted: OpenAI
    api_key_env: NAVPROBE_API_KEY
    structured: auto                       # auto | json_schema | json_object
    token_param: auto                      # auto | max_tokens | max_completion_tokens
    defaults: {model: gpt-5.5, reasoning_effort: medium, max_tokens: 2048, timeout_s: 120}
    roles:
      executive: {reasoning_effort: xhigh, max_tokens: 8192}

`--model-config paper` names the preset `models/paper.yaml` (the paper's run). Without a
file, `--model M` alone gives every role the paper's completion-token limit and time-out
for that role, and the paper's reasoning effort where M's family takes one (the nearest
it offers: xhigh becomes high for gpt-5, any effort high for gpt-5-pro; none for chat
models and for models outside OpenAI's families). Flags
given on the command line override the file: `--model`, `--reasoning-effort`,
`--max-tokens`, `--timeout` and `--image-detail` for every role, the endpoint flags for
the endpoint. Every role ends up with a model, or the settings are refused; settings a
known OpenAI model would refuse are refused before anything is sent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, ValidationError

from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.model_families import family_of
from navprobe.reasoning.roles import ROLES

PRESETS = Path(__file__).parent / "models"
ENDPOINT_FLAGS = ("base_url", "api_key_env", "structured", "token_param")
ROLE_FLAGS = ("model", "reasoning_effort", "max_tokens", "timeout_s", "image_detail")


class ModelOverrides(BaseModel):
    """Model settings given on the command line; None means not given."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    model: str | None = None
    reasoning_effort: str | None = None
    max_tokens: int | None = None
    timeout_s: float | None = None
    image_detail: str | None = None
    base_url: str | None = None
    api_key_env: str | None = None
    structured: str | None = None
    token_param: str | None = None


def resolve_model_file(name: str | Path) -> Path:
    """`paper` (or any preset name) -> its packaged file; anything else is a path."""
    preset = PRESETS / f"{name}.yaml"
    if isinstance(name, str) and "/" not in name and preset.is_file():
        return preset
    path = Path(name)
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in PRESETS.glob("*.yaml")))
        raise ValueError(f"--model-config: {name} is neither a file nor a preset ({known})")
    return path


def backend_config(
    model_file: str | Path | None, overrides: ModelOverrides, roles: tuple[str, ...] = ROLES
) -> BackendConfig:
    """The settings of `roles` from `model_file` (optional) and the overrides.

    ValueError (one line, naming the file and field) for an unreadable file, unknown
    keys, a role without a model, or settings the role's model would refuse.
    """
    where = str(model_file) if model_file is not None else "the command line"
    raw = _read(resolve_model_file(model_file)) if model_file is not None else {}
    defaults = raw.pop("defaults", None) or {}
    per_role = raw.pop("roles", None) or {}
    if model_file is None and overrides.model:
        per_role = paper_limits(overrides.model, roles)
    unknown = sorted(set(per_role) - set(roles))
    if unknown:
        raise ValueError(f"{where}: unknown roles {unknown}; known: {', '.join(roles)}")
    configs = {name: _role(where, name, {**defaults, **(per_role.get(name) or {}),
                                         **_given(overrides, ROLE_FLAGS)})
               for name in roles}  # fmt: skip
    endpoint = {**raw, **_given(overrides, ENDPOINT_FLAGS)}
    try:
        return BackendConfig(roles=configs, **endpoint)
    except ValidationError as err:
        raise ValueError(f"{where}: {_first_error(err)}") from None


def paper_limits(model: str, roles: tuple[str, ...] = ROLES) -> dict[str, dict[str, Any]]:
    """Per role: the paper preset's completion-token limit and time-out, and its
    reasoning effort fitted to `model`'s family (see the module notes)."""
    paper = _read(resolve_model_file("paper"))
    defaults, per_role = paper.get("defaults") or {}, paper.get("roles") or {}
    out = {}
    for name in roles:
        fields = {**defaults, **(per_role.get(name) or {})}
        kept = {k: fields[k] for k in ("max_tokens", "timeout_s") if k in fields}
        effort = _fitted_effort(model, fields.get("reasoning_effort"))
        out[name] = {**kept, **({"reasoning_effort": effort} if effort else {})}
    return out


def _fitted_effort(model: str, effort: str | None) -> str | None:
    """`effort` if `model`'s family offers it, else the nearest it offers (None for a
    family without efforts, or outside OpenAI's)."""
    family = family_of(model)
    if effort is None or family.open or not family.efforts:
        return None
    if effort in family.efforts:
        return effort
    order = ("none", "minimal", "low", "medium", "high", "xhigh")
    rank = order.index(effort) if effort in order else len(order)
    return min(family.efforts, key=lambda e: abs(order.index(e) - rank))


def _role(where: str, name: str, fields: dict[str, Any]) -> RoleConfig:
    if not fields.get("model"):
        raise ValueError(
            f"{where}: role {name!r} has no model; name one with --model or in a model "
            "file (--model-config FILE, or --model-config paper for the paper's run)"
        )
    try:
        return RoleConfig(**fields)
    except ValidationError as err:
        raise ValueError(f"{where}: role {name!r}: {_first_error(err)}") from None


def _given(overrides: ModelOverrides, keys: tuple[str, ...]) -> dict[str, Any]:
    return {k: getattr(overrides, k) for k in keys if getattr(overrides, k) is not None}


def _read(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as err:
        raise ValueError(f"{path}: not a readable YAML file ({type(err).__name__})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping of model settings")
    for key in ("defaults", "roles"):
        if data.get(key) is not None and not isinstance(data[key], dict):
            raise ValueError(f"{path}: '{key}' must be a mapping")
    return dict(data)


def _first_error(err: ValidationError) -> str:
    e = err.errors(include_url=False)[0]
    loc = ".".join(str(p) for p in e["loc"])
    message = e["msg"].removeprefix("Value error, ")
    return f"{loc}: {message}" if loc else message
