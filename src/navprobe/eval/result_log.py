"""`results.jsonl`: the evaluation's append-only log, one JSON line per finished episode.

Each line is written whole, flushed and fsynced before the next job's result is taken,
so a run killed at any moment loses at most the episodes still in flight. A line torn
by such a kill (bytes after the last newline that are not a whole row) is moved, byte for byte, to
`results.jsonl.torn` when the log is next opened, so the log itself stays valid JSON
Lines and nothing written is lost. A corrupt whole line (not a result row: a disk
fault, an edit) stops a resumed evaluation (`screen`) unless it is set aside: moved,
with its line number, to `results.corrupt.jsonl`, so that its episode runs again.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

RESULTS_FILE = "results.jsonl"
TORN_SUFFIX = ".torn"
CORRUPT_FILE = "results.corrupt.jsonl"
KEY_FIELDS = {"config_hash": str, "run": int, "episode_key": str, "benchmark": str,
              "kind": str, "ablation": str, "status": str}  # fmt: skip


class ResultLog:
    """Appends result rows to `<folder>/results.jsonl`."""

    def __init__(self, folder: Path):
        self.path = Path(folder) / RESULTS_FILE
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.torn_bytes = set_aside_torn_tail(self.path)
        self._file = self.path.open("a", encoding="utf-8")

    def rows(self) -> list[dict[str, Any]]:
        """Every row written so far, in order."""
        text = self.path.read_text(encoding="utf-8")
        return [json.loads(line) for line in text.splitlines() if line.strip()]

    def append(self, row: dict[str, Any]) -> None:
        self._file.write(json.dumps(row, ensure_ascii=False, allow_nan=False) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def row_problem(line: str) -> str | None:
    """What makes `line` no result row (None for a row): bad JSON or a key field."""
    try:
        row = json.loads(line)
    except json.JSONDecodeError as e:
        return f"not valid JSON ({e.msg}, column {e.colno})"
    if not isinstance(row, dict):
        return f"expected a JSON object, got {type(row).__name__}"
    for name, kind in KEY_FIELDS.items():
        value = row.get(name)
        if not isinstance(value, kind) or isinstance(value, bool):
            return f"field {name!r} must be a {kind.__name__}, got {value!r}"
    if row["status"] not in ("done", "error"):
        return f"field 'status' must be 'done' or 'error', got {row['status']!r}"
    return None


def screen(folder: Path, set_aside: bool) -> list[str]:
    """Check `folder/results.jsonl` before an evaluation resumes it; the warnings. A torn
    tail is moved aside first, as `ResultLog` does. A corrupt line is a ValueError naming
    file, line and `--skip-corrupt`; with `set_aside` every such line is moved to
    `results.corrupt.jsonl` instead."""
    path = Path(folder) / RESULTS_FILE
    if not path.is_file():
        return []
    torn = set_aside_torn_tail(path)
    notes = [f"{path}: a torn last line ({torn} bytes, an interrupted write) moved to "
             f"{path}{TORN_SUFFIX}"] if torn else []  # fmt: skip
    lines = path.read_bytes().split(b"\n")[:-1]
    corrupt = {n: problem for n, line in enumerate(lines, 1) if (problem := _problem(line))}
    if not corrupt:
        return notes
    first = min(corrupt)
    if not set_aside:
        more = f" (and {len(corrupt) - 1} more corrupt lines)" if len(corrupt) > 1 else ""
        raise ValueError(f"{path}:{first}: {corrupt[first]}{more}; pass --skip-corrupt to "
                         f"move corrupt lines to {CORRUPT_FILE} and run their episodes "
                         "again")  # fmt: skip
    _move_lines(path, lines, sorted(corrupt))
    return notes + [f"{path}:{n}: {problem}; moved to {path.with_name(CORRUPT_FILE)}, its "
                    "episode runs again" for n, problem in sorted(corrupt.items())]  # fmt: skip


def written_by_navprobe(folder: Path) -> bool:
    """Whether `folder` holds an evaluation NavProbe wrote before folders had manifests:
    every whole line of its results file a row whose configuration is in `configs/`."""
    try:
        lines = (Path(folder) / RESULTS_FILE).read_bytes().split(b"\n")[:-1]
    except OSError:
        return False
    whole = [line for line in lines if line.strip()]
    if not whole or any(_problem(line) for line in whole):
        return False
    hashes = {json.loads(line)["config_hash"] for line in whole}
    return all((Path(folder) / "configs" / f"{h}.json").is_file() for h in hashes)


def set_aside_torn_tail(path: Path) -> int:
    """Move bytes after the last newline to `<path>.torn`; the number of bytes moved."""
    if not path.exists():
        return 0
    data = path.read_bytes()
    cut = data.rfind(b"\n") + 1
    tail = data[cut:]
    if not tail:
        return 0
    if _is_row(tail):  # a whole row that only lacks its newline: keep it
        with path.open("ab") as f:
            f.write(b"\n")
        return 0
    with open(str(path) + TORN_SUFFIX, "ab") as torn:
        torn.write(tail + b"\n")
        torn.flush()
        os.fsync(torn.fileno())
    with path.open("r+b") as f:
        f.truncate(cut)
        f.flush()
        os.fsync(f.fileno())
    return len(tail)


def _problem(line: bytes) -> str | None:
    """`row_problem` of a line as read (None for a blank line)."""
    if not line.strip():
        return None
    try:
        return row_problem(line.decode("utf-8"))
    except UnicodeDecodeError as e:
        return f"not UTF-8 text ({e.reason} at byte {e.start})"


def _move_lines(path: Path, lines: list[bytes], numbers: list[int]) -> None:
    """Append lines `numbers` (1-based) to `results.corrupt.jsonl` as {"line", "text"}
    (bytes that are not UTF-8 kept as surrogate escapes), fsynced, then rewrite `path`
    without them (atomically)."""
    corrupt = path.with_name(CORRUPT_FILE)
    with corrupt.open("a", encoding="utf-8") as f:
        for n in numbers:
            text = lines[n - 1].decode("utf-8", "surrogateescape")
            f.write(json.dumps({"line": n, "text": text}) + "\n")
        f.flush()
        os.fsync(f.fileno())
    gone = set(numbers)
    kept = b"".join(line + b"\n" for n, line in enumerate(lines, 1) if n not in gone)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    os.fchmod(fd, path.stat().st_mode & 0o777)
    with os.fdopen(fd, "wb") as f:
        f.write(kept)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _is_row(data: bytes) -> bool:
    try:
        return isinstance(json.loads(data), dict)
    except ValueError:
        return False


def row_key(row: dict[str, Any]) -> tuple[str, int, str, str]:
    """(config hash, run, benchmark, episode key): what identifies a row's job.

    The benchmark is part of it because two datasets may share scene and episode ids
    (built-in VLN and ObjectNav sets do).
    """
    return (row["config_hash"], int(row["run"]), row["benchmark"], row["episode_key"])
