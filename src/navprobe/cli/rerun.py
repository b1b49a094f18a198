"""Rerunning from a written configuration: `run --config OUT/config.json` (an episode
folder's) and `eval --config DIR/configs/<hash>.json` (an evaluation's).

The file sets everything its configuration hash covers, so flags that would change it
are refused beside `--config`; what the hash leaves out comes from the command line
(the output folder, the world's address, and for `eval` the dataset, runs, workers,
the model endpoint and the cache). With the same NavProbe the configuration hash comes
out the same; when it does not (the prompts or the agent's settings changed since),
`changed_keys` names what differs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer
from pydantic import ValidationError

from navprobe.agent.config import AgentConfig
from navprobe.core.camera import CameraConfig
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.factory import ReasonerOptions

CONFIG_HELP = "rerun the configuration written in this config.json (see README: Rerunning)"
MODEL_FLAGS = ("reasoner", "model_config", "model", "reasoning_effort", "max_tokens",
               "image_detail", "structured")  # fmt: skip
RUN_SET_BY_FILE = ("episode", *MODEL_FLAGS, "base_url", "api_key_env", "model_timeout",
                   "token_param", "ablation", "index_geometry", "max_decisions", "cache",
                   "cache_path", "seed", "detector", "yolo_weights")  # fmt: skip
EVAL_SET_BY_FILE = (*MODEL_FLAGS, "ablation", "index_geometry", "max_decisions", "max_actions",
                    "resolution", "seed", "detector", "yolo_weights")  # fmt: skip
UNHASHED = ("config_hash", "model_in_use")  # written beside the configuration, not in it


@dataclass(frozen=True)
class RunSetup:
    """What `navprobe run` plays: the episode reference and every hashed setting."""

    episode: str  # FILE#ID
    agent: AgentConfig
    reasoner: ReasonerOptions
    detector: str
    yolo_weights: Path | None


@dataclass(frozen=True)
class EvalSetup:
    """One evaluation configuration read back: what `make_settings` hashes."""

    agent: AgentConfig
    reasoner: str
    backend: BackendConfig | None
    camera: CameraConfig | None  # None: written for a remote world
    seed: int
    detector: str
    yolo_weights: Path | None


def refuse_flags(ctx: typer.Context, names: tuple[str, ...], config: Path) -> None:
    """ValueError naming the first of `names` given on the command line beside --config."""
    for name in names:
        source = ctx.get_parameter_source(name)  # typer's own click: compared by name
        if source is not None and source.name in ("COMMANDLINE", "ENVIRONMENT"):
            flag = f"--{name.replace('_', '-')}"
            raise ValueError(f"{flag} cannot be given with --config: {config} sets it")


def read_config(path: Path) -> dict[str, Any]:
    """The JSON object in `path`; ValueError naming the file otherwise."""
    try:
        value = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as e:
        raise ValueError(f"--config {path}: cannot read ({e.strerror or e})") from None
    except ValueError as e:
        raise ValueError(f"--config {path}: not JSON ({e})") from None
    if not isinstance(value, dict):
        raise ValueError(f"--config {path}: expected a JSON object")
    return value


def run_setup(path: Path) -> RunSetup:
    """An episode folder's config.json as what `run` plays; ValueError naming the field."""
    cfg = read_config(path)
    detector = _field(path, cfg, "detector", dict)
    return RunSetup(
        episode=_field(path, cfg, "episode", str),
        agent=_model(path, "agent", AgentConfig, _field(path, cfg, "agent", dict)),
        reasoner=_model(path, "reasoner", ReasonerOptions, _field(path, cfg, "reasoner", dict)),
        detector=str(detector.get("name", "sensor")), yolo_weights=_weights(detector),
    )  # fmt: skip


def eval_setup(path: Path, endpoint: dict[str, Any]) -> EvalSetup:
    """An evaluation's configs/<hash>.json as one configuration; `endpoint` holds the
    unhashed model settings from the command line (base_url, api_key_env, token_param,
    timeout_s: None when not given)."""
    cfg = read_config(path)
    reasoner = _field(path, cfg, "reasoner", dict)
    detector = _field(path, cfg, "detector", dict)
    camera = cfg.get("camera")
    return EvalSetup(
        agent=_model(path, "agent", AgentConfig, _field(path, cfg, "agent", dict)),
        reasoner=str(reasoner.get("name", "scripted")),
        backend=_backend(path, reasoner, endpoint) if reasoner.get("name") == "openai" else None,
        camera=_model(path, "camera", CameraConfig, camera) if camera is not None else None,
        seed=_field(path, cfg, "seed", int), detector=str(detector.get("name", "sensor")),
        yolo_weights=_weights(detector),
    )  # fmt: skip


def changed_keys(written: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The top-level settings that differ between a written configuration and today's."""
    keys = (set(written) | set(now)) - set(UNHASHED)
    return sorted(k for k in keys if written.get(k) != now.get(k))


def hash_line(path: Path, written: dict[str, Any], now: dict[str, Any], digest: str) -> str:
    """One line saying whether the configuration hash came out as written in `path`."""
    if written.get("config_hash") == digest:
        return f"configuration {digest}, as written in {path}"
    changed = ", ".join(changed_keys(written, now)) or "nothing visible"
    return (f"warning: configuration {digest}, not {written.get('config_hash')} as written in "
            f"{path}: {changed} changed since")  # fmt: skip


def _backend(path: Path, reasoner: dict[str, Any], endpoint: dict[str, Any]) -> BackendConfig:
    """The openai reasoner's settings: roles and formats from the file, the endpoint (and
    the per-request time-out, which the hash leaves out) from the command line."""
    roles = _field(path, reasoner, "roles", dict)
    timeout = {"timeout_s": endpoint["timeout_s"]} if endpoint.get("timeout_s") else {}
    given = {k: v for k, v in endpoint.items() if v is not None and k != "timeout_s"}
    try:
        return BackendConfig(
            roles={name: RoleConfig(**role, **timeout) for name, role in roles.items()},
            structured=reasoner.get("structured", "auto"),
            image_max_size=tuple(reasoner.get("image_max_size", (640, 360))),
            jpeg_quality=reasoner.get("jpeg_quality", 85), **given,
        )  # fmt: skip
    except (ValidationError, TypeError) as e:
        raise ValueError(f"--config {path}: reasoner: {_first_error(e)}") from None


def _field(path: Path, cfg: dict[str, Any], name: str, kind: type) -> Any:
    value = cfg.get(name)
    if not isinstance(value, kind) or isinstance(value, bool):
        raise ValueError(f"--config {path}: field {name!r} must be a {kind.__name__}, "
                         f"got {value!r}")  # fmt: skip
    return value


def _model(path: Path, name: str, model: Any, value: Any) -> Any:
    """`model(**value)` (a pydantic model or a dataclass); ValueError naming the field."""
    if not isinstance(value, dict):
        raise ValueError(f"--config {path}: field {name!r} must be an object, got {value!r}")
    try:
        return model(**value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"--config {path}: {name}: {_first_error(e)}") from None


def _first_error(e: Exception) -> str:
    if isinstance(e, ValidationError):
        err = e.errors()[0]
        where = ".".join(str(p) for p in err["loc"])
        return f"{where}: {err['msg']}" if where else err["msg"]
    return str(e)


def _weights(detector: dict[str, Any]) -> Path | None:
    weights = detector.get("weights")
    return Path(weights) if weights else None
