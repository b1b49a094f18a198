"""The call log of an episode: every attempt's request as the model reads it, and its reply.

`calls.jsonl` (in the episode's `records/`) holds one JSON line per attempt (a request
sent, a cache hit, or a cache miss in replay), appended and fsynced when the attempt
ends: `id` (its number in the episode, from 0: the `call_id` of its entry in the trace's
`model_calls`), `role`, `model`, `attempt`, `structured`, `token_param`, `max_tokens`,
`request_key`, `cache_hit`, `messages` (in order, each its `role` and `parts`, a part
`{"text": ...}` or `{"image": "calls/<sha256-16>.jpg", "width", "height"}`; text-only
messages are sent as their parts joined by a blank line), `reply` (`text` as returned,
before parsing, `finish_reason`, `refusal`, `usage`; null when nothing came back),
`error_kind` and `error`. Each distinct image is written once, before the first line that
names it, as `calls/<name>`: the JPEG bytes the request carried, named by their sha256.
No header and no API key enter the log: the backend passes every text through its
`redact` first. Readers skip a torn last line (a crash mid-write).
"""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from navprobe.reasoning.cache import Completion
from navprobe.reasoning.messages import EncodedImage, EncodedMessage
from navprobe.reasoning.result import AttemptRecord

CALL_LOG = "calls.jsonl"
IMAGE_DIR = "calls"
HASH_CHARS = 16
RECORD_FIELDS = ("role", "model", "attempt", "structured", "token_param", "max_tokens",
                 "request_key", "cache_hit")  # fmt: skip
USAGE_FIELDS = ("prompt_tokens", "completion_tokens", "reasoning_tokens", "cached_tokens")


def image_name(image: EncodedImage) -> str:
    """The file an image is stored as, relative to the log's folder."""
    return f"{IMAGE_DIR}/{image.sha256[:HASH_CHARS]}.jpg"


class CallLog:
    """Appends the attempts of one episode to `<folder>/calls.jsonl`; thread-safe."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self.path = self.folder / CALL_LOG
        self._next = 0
        self._stored: set[str] = set()
        self._lock = threading.Lock()

    def append(
        self,
        record: AttemptRecord,
        messages: Sequence[EncodedMessage],
        reply: Completion | None,
        redact: Callable[[str], str] = str,
    ) -> int:
        """Log one attempt (its `messages` as sent, its `reply` as received); its id."""
        with self._lock:
            (self.folder / IMAGE_DIR).mkdir(parents=True, exist_ok=True)
            line = {"id": self._next, **{k: getattr(record, k) for k in RECORD_FIELDS},
                    "messages": [self._message(m, redact) for m in messages],
                    "reply": _reply(reply, redact), "error_kind": record.error_kind,
                    "error": record.error}  # fmt: skip
            with self.path.open("a", encoding="utf-8") as f:
                f.write(json.dumps(line, ensure_ascii=False) + "\n")
                f.flush()
                os.fsync(f.fileno())
            self._next += 1
            return line["id"]

    def _message(self, message: EncodedMessage, redact: Callable[[str], str]) -> dict[str, Any]:
        parts = [{"text": redact(p)} if isinstance(p, str) else self._image(p)
                 for p in message.parts]  # fmt: skip
        return {"role": message.role, "parts": parts}

    def _image(self, image: EncodedImage) -> dict[str, Any]:
        """The image's part, its file written first (once: complete, or not at all)."""
        name = image_name(image)
        if name not in self._stored:
            path = self.folder / name
            if not path.is_file():
                tmp = path.with_suffix(".tmp")
                with tmp.open("wb") as f:
                    f.write(image.jpeg)
                    f.flush()
                    os.fsync(f.fileno())
                os.replace(tmp, path)
            self._stored.add(name)
        return {"image": name, "width": image.width, "height": image.height}


def _reply(reply: Completion | None, redact: Callable[[str], str]) -> dict[str, Any] | None:
    if reply is None:
        return None
    usage = {k: getattr(reply, k) for k in USAGE_FIELDS}
    return {"text": None if reply.text is None else redact(reply.text),
            "finish_reason": reply.finish_reason,
            "refusal": None if reply.refusal is None else redact(reply.refusal),
            "usage": usage}  # fmt: skip


def read_call_log(folder: str | Path) -> dict[int, dict[str, Any]]:
    """The lines of `<folder>/calls.jsonl` by id; {} without one; a torn line is skipped."""
    path = Path(folder) / CALL_LOG
    if not path.is_file():
        return {}
    out = {}
    for text in path.read_text(encoding="utf-8").splitlines():
        try:
            line = json.loads(text)
        except json.JSONDecodeError:
            continue
        out[line["id"]] = line
    return out
