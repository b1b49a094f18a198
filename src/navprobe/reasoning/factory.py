"""Building a reasoner from run options: scripted (offline), openai (any compatible
endpoint, optionally cached, its calls logged in the episode folder), or the
random-waypoint baseline."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

from navprobe.memory.records import RECORDS
from navprobe.reasoning.config import BackendConfig

REASONERS = ("scripted", "openai", "random")


class ReasonerOptions(BaseModel):
    """Run options of the reasoner; the API key is never among them (environment only).

    `backend` holds the resolved per-role model settings of the `openai` reasoner
    (`model_settings.backend_config`); it is required for it and unused otherwise.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "scripted"
    backend: BackendConfig | None = None
    cache_mode: str = "off"  # off | readwrite | replay
    cache_path: Path | None = None
    seed: int = 0

    @property
    def model(self) -> str | None:
        """The executive's model (the one that names a run), or None offline."""
        return self.backend.role("executive").model if self.backend else None

    def results_settings(self) -> dict[str, Any]:
        """What changes results: the reasoner, and its role settings (not the endpoint,
        the key's variable or the name of the token parameter)."""
        if self.name != "openai" or self.backend is None:
            return {"name": self.name}
        b = self.backend
        roles = {k: r.model_dump(mode="json", exclude={"timeout_s"}) for k, r in b.roles.items()}
        return {"name": self.name, "roles": roles, "structured": b.structured,
                "image_max_size": list(b.image_max_size),
                "jpeg_quality": b.jpeg_quality}  # fmt: skip


def make_reasoner(opts: ReasonerOptions, episode_folder: Path | None = None) -> Any:
    """The reasoner named by `opts.name`; ValueError for an unknown name or bad options.

    Given the `episode_folder` it plays into, the openai reasoner keeps its call log there
    (`records/calls.jsonl`, see `call_log`)."""
    if opts.name == "scripted":
        from navprobe.reasoning.scripted.reasoner import ScriptedReasoner

        return ScriptedReasoner()
    if opts.name == "random":
        from navprobe.reasoning.random_policy import RandomReasoner

        return RandomReasoner(seed=opts.seed)
    if opts.name == "openai":
        return _openai(opts, episode_folder)
    raise ValueError(f"unknown reasoner {opts.name!r}; expected one of: {', '.join(REASONERS)}")


def _openai(opts: ReasonerOptions, episode_folder: Path | None):
    from navprobe.reasoning.backend import OpenAIBackend
    from navprobe.reasoning.cache import ResponseCache
    from navprobe.reasoning.call_log import CallLog
    from navprobe.reasoning.openai_reasoner import OpenAIReasoner

    if opts.backend is None:
        raise ValueError("the openai reasoner needs model settings (--model or --model-config)")
    cache = None
    if opts.cache_mode != "off":
        if opts.cache_path is None:
            raise ValueError("a cache mode other than 'off' needs a cache path")
        cache = ResponseCache(opts.cache_path, opts.cache_mode)
    log = CallLog(episode_folder / RECORDS) if episode_folder is not None else None
    return OpenAIReasoner(OpenAIBackend(opts.backend, cache=cache, call_log=log))
