"""The model options `navprobe run` and `navprobe eval` share, and their resolution.

With `--reasoner openai` a model must be named (`--model`, or a model file with
`--model-config FILE|paper`); flags override the file. Offline reasoners take no model
options, so a forgotten `--reasoner openai` is an error rather than a silent offline run.
"""

from __future__ import annotations

import typer

from navprobe.reasoning.config import BackendConfig
from navprobe.reasoning.model_settings import ModelOverrides, backend_config

MODEL_CONFIG = typer.Option(
    None,
    "--model-config",
    help="per-role model settings: a YAML file, or 'paper' (the paper's run)",
)
MODEL = typer.Option(None, help="model of every role (openai reasoner), e.g. gpt-5.5")
BASE_URL = typer.Option(None, help="OpenAI-compatible endpoint, e.g. http://127.0.0.1:8000/v1")
API_KEY_ENV = typer.Option(None, help="environment variable of the key [NAVPROBE_API_KEY]")
EFFORT = typer.Option(
    None, help="reasoning effort of every role: none, minimal, low, medium, high, xhigh"
)
MAX_TOKENS = typer.Option(None, help="completion-token limit of every role (reasoning included)")
MODEL_TIMEOUT = typer.Option(None, help="seconds allowed per model request")
IMAGE_DETAIL = typer.Option(None, help="image detail sent with every image: auto | low | high")
TOKEN_PARAM = typer.Option(None, help="auto | max_tokens | max_completion_tokens [auto]")
STRUCTURED = typer.Option(None, help="auto | json_schema | json_object [auto]")


def resolve_backend(reasoner: str, model_config: str | None,
                    overrides: ModelOverrides) -> BackendConfig | None:  # fmt: skip
    """The openai reasoner's settings, or None for an offline reasoner; ValueError for
    model options given to an offline reasoner or an openai reasoner without a model."""
    given = [k for k, v in overrides.model_dump().items() if v is not None]
    if reasoner != "openai":
        if model_config or given:
            flags = ", ".join(f"--{k.replace('_', '-')}" for k in given) or "--model-config"
            raise ValueError(f"{flags} only apply to --reasoner openai (got --reasoner {reasoner})")
        return None
    return backend_config(model_config, overrides)


def overrides_of(model: str | None, base_url: str | None, api_key_env: str | None,
                 reasoning_effort: str | None, max_tokens: int | None,
                 model_timeout: float | None, image_detail: str | None, token_param: str | None,
                 structured: str | None) -> ModelOverrides:  # fmt: skip
    """The command line's model flags (None: not given)."""
    return ModelOverrides(model=model, base_url=base_url, api_key_env=api_key_env,
                          reasoning_effort=reasoning_effort, max_tokens=max_tokens,
                          timeout_s=model_timeout, image_detail=image_detail,
                          token_param=token_param, structured=structured)  # fmt: skip


def preflight(backend: BackendConfig | None, cache_mode: str) -> None:
    """Check the endpoint before the first episode (not when replaying a cache offline)."""
    if backend is None or cache_mode == "replay":
        return
    from navprobe.reasoning.preflight import check_endpoint

    check_endpoint(backend)
