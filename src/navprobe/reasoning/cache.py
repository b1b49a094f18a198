"""A SQLite cache of model replies keyed by the canonical request, for offline replay.

The key is the sha256 of a canonical JSON of everything that shapes the reply (model,
messages with images by hash, schema, output parameters); no headers and no API key
enter it. Modes: `off` (no file), `readwrite` (hits are replayed, misses recorded),
`replay` (a miss is a `CacheMiss`). Several processes may share one file (WAL mode,
busy timeout); the first reply stored for a key wins.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

CacheMode = Literal["off", "readwrite", "replay"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS replies (
    key TEXT PRIMARY KEY,
    role TEXT NOT NULL,
    model TEXT NOT NULL,
    text TEXT NOT NULL,
    finish_reason TEXT,
    prompt_tokens INTEGER,
    completion_tokens INTEGER,
    created_at REAL NOT NULL
)
"""


class CacheMiss(LookupError):
    """Replay mode found no recorded reply for a request."""

    def __init__(self, role: str, key: str) -> None:
        super().__init__(
            f"replay cache miss for role {role!r}: request {key[:16]} was never recorded"
        )
        self.role = role
        self.key = key


@dataclass(frozen=True)
class Completion:
    """A model reply as received: raw text, finish reason and token usage.

    `completion_tokens` includes `reasoning_tokens` (as servers report them);
    `cached_tokens` are the prompt tokens the provider served from its prefix cache
    (included in `prompt_tokens`); `refusal` is the model's refusal text, when it
    refused instead of answering. Neither the reasoning nor the cached tokens nor
    refusals are stored here (a replayed reply costs no tokens).
    """

    text: str | None
    finish_reason: str | None = None
    prompt_tokens: int | None = None
    completion_tokens: int | None = None
    reasoning_tokens: int | None = None
    refusal: str | None = None
    cached_tokens: int | None = None


def canonical_json(value: Any) -> str:
    """Deterministic JSON: sorted keys, no spaces, no NaN."""
    return json.dumps(
        value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False
    )


def request_key(request: dict[str, Any]) -> str:
    """The sha256 (hex) of the canonical JSON of a request."""
    return hashlib.sha256(canonical_json(request).encode("utf-8")).hexdigest()


class ResponseCache:
    """Replies by request key in one SQLite file; safe to share between processes and threads."""

    def __init__(
        self, path: str | Path, mode: CacheMode = "readwrite", *, busy_timeout_s: float = 30.0
    ) -> None:
        if mode not in ("off", "readwrite", "replay"):
            raise ValueError(f"cache mode must be off, readwrite or replay, got {mode!r}")
        self.path = Path(path)
        self.mode: CacheMode = mode
        self._lock = threading.Lock()
        self._db = None if mode == "off" else _connect(self.path, mode, busy_timeout_s)

    def get(self, key: str, role: str) -> Completion | None:
        """The stored reply for `key`; None on a miss, or `CacheMiss` in replay mode."""
        if self._db is None:
            return None
        with self._lock:
            row = self._db.execute(
                "SELECT text, finish_reason, prompt_tokens, completion_tokens"
                " FROM replies WHERE key = ?",
                (key,),
            ).fetchone()
        if row is None and self.mode == "replay":
            raise CacheMiss(role, key)
        return None if row is None else Completion(*row)

    def put(self, key: str, role: str, model: str, completion: Completion) -> None:
        """Record a reply with text (readwrite mode only); an existing entry is kept."""
        if self._db is None or self.mode != "readwrite" or completion.text is None:
            return
        row = (key, role, model, completion.text, completion.finish_reason)
        usage = (completion.prompt_tokens, completion.completion_tokens, time.time())
        with self._lock:
            self._db.execute(
                "INSERT OR IGNORE INTO replies VALUES (?, ?, ?, ?, ?, ?, ?, ?)", row + usage
            )

    def __len__(self) -> int:
        if self._db is None:
            return 0
        with self._lock:
            return self._db.execute("SELECT COUNT(*) FROM replies").fetchone()[0]

    def close(self) -> None:
        """Close the database file."""
        if self._db is not None:
            self._db.close()
            self._db = None

    def __enter__(self) -> ResponseCache:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _connect(path: Path, mode: CacheMode, busy_timeout_s: float) -> sqlite3.Connection:
    if mode == "replay" and not path.is_file():
        raise FileNotFoundError(f"replay cache {path} does not exist")
    path.parent.mkdir(parents=True, exist_ok=True)
    db = sqlite3.connect(
        path, timeout=busy_timeout_s, isolation_level=None, check_same_thread=False
    )
    db.execute(f"PRAGMA busy_timeout = {int(busy_timeout_s * 1000)}")
    db.execute("PRAGMA journal_mode = WAL")
    db.execute(_SCHEMA)
    return db
