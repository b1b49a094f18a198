"""Output folders: refuse to mix new results with old ones, and never delete a user's file.

Every command that writes a folder (`run`, `demo`, `eval`, `sim episodes|render|oracle`,
`report`) declares the top-level entries it writes there (`Outputs`) and opens the
folder with `claimed`:

- before anything is created, the folder is checked: a file where the folder should
  be, a parent that is a file, a folder another NavProbe command is writing (it is
  named: see `folder_lock`) and a folder that already holds something are one-line
  errors (ValueError);
- `--force` removes the entries NavProbe recorded in the folder's `.navprobe.json`
  when it wrote them, and nothing else: a file it did not write stays, and if such a
  file has a name the command writes, the command refuses rather than mix or delete;
- `eval` resumes its own evaluation folder without `--force` (that is how it resumes);
- `report` writes derived files only: it replaces its own earlier report without
  `--force` (a folder whose manifest names `report`);
- caches a command reads again (`cache.sqlite`, the query-label store) are kept and do
  not make a folder "not empty".

The folder is then created, locked for the command's lifetime, and its manifest
written before the first result, so a killed command leaves a folder `--force` can
clear.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

import typer

from navprobe.cli.folder_lock import LOCK_FILE, FolderLock, check_unlocked

MANIFEST = ".navprobe.json"
BOOKKEEPING = (MANIFEST, LOCK_FILE)
CACHE = ("cache.sqlite", "cache.sqlite-wal", "cache.sqlite-shm")
FORCE = typer.Option(False, "--force", help="replace what navprobe wrote in the output folder "
                     "(files it did not write stay)")  # fmt: skip


@dataclass(frozen=True)
class Outputs:
    """What a command writes in its folder: `entries` (glob patterns of top-level names)
    are replaced by `--force`; `kept` ones (caches) are never removed; `resumes` names
    the file that marks a folder the command continues on its own (eval's results);
    `derived` outputs replace the command's own earlier ones without `--force`."""

    command: str
    entries: tuple[str, ...]
    kept: tuple[str, ...] = ()
    resumes: str | None = None
    derived: bool = False


RUN = Outputs("run", ("config.json", "trace.jsonl", "metrics.json", "route.png", "records",
                      "report", "error.txt"), CACHE)  # fmt: skip
DEMO = Outputs("demo", ("episodes", "vln", "objectnav"))
EVAL = Outputs("eval", ("results.jsonl", "results.jsonl.torn", "configs", "episodes", "report",
                        ".env-locks"), (*CACHE, "query_labels.jsonl"), "results.jsonl")  # fmt: skip
EPISODES = Outputs("sim episodes", ("*.json.gz", "content"))
RENDER = Outputs("sim render", ("panorama_*.png", "plan.png"))
ORACLE = Outputs("sim oracle", ("start_panorama_*.png", "route.png"))
REPORT = Outputs(
    "report", ("tables.md", "tables.tex", "*.csv", "metrics.json", "site"), derived=True
)


def check_output(folder: Path, outputs: Outputs, force: bool) -> None:
    """ValueError (one line) unless `folder` may be written; creates and changes nothing."""
    folder = Path(folder)
    _check_path(folder)
    if folder.exists():
        check_unlocked(folder)
        _removals(folder, outputs, force)


@contextmanager
def claimed(folder: Path, outputs: Outputs, force: bool) -> Iterator[None]:
    """Check, create and lock `folder` for the `with` block, clear what `--force`
    replaces and record this command's entries (with those of a resumed folder)."""
    folder = Path(folder)
    check_output(folder, outputs, force)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(folder, outputs.command)
    except OSError as e:
        raise ValueError(f"output folder {folder} is not writable ({e.strerror or e})") from None
    try:
        resume, doomed = _removals(folder, outputs, force)  # again, under the lock
        for path in doomed:
            _remove(path)
        _write_manifest(folder, outputs, _manifest(folder) if resume else None)
        yield
    finally:
        lock.release()


def _check_path(folder: Path) -> None:
    """ValueError for a file where the folder (or one of its parents) should be, or a
    folder that cannot be written."""
    if folder.is_file():
        raise ValueError(f"output folder {folder} is a file")
    existing = folder
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing != folder and not existing.is_dir():
        raise ValueError(f"output folder {folder} cannot be created: {existing} is a file")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f"output folder {folder} is not writable ({existing}: permission denied)")


def _removals(folder: Path, outputs: Outputs, force: bool) -> tuple[bool, list[Path]]:
    """(resume, the paths `--force` removes); ValueError when the folder is refused."""
    names = [p for p in folder.iterdir() if not _bookkeeping(p.name)]
    present = sorted(p for p in names if not _matches(p.name, outputs.kept))
    record = _manifest(folder)
    if not present:
        return False, []
    own = record is not None and record.get("command") == outputs.command
    force = force or (outputs.derived and own)
    if not force and _resumable(folder, outputs, record):
        return True, []
    if not force:
        raise ValueError(_not_empty(folder, outputs, present))
    ours = [*record.get("entries", []), *record.get("kept", [])] if record else []
    foreign = [p for p in present if not _matches(p.name, ours)]
    clash = [p for p in foreign if _matches(p.name, outputs.entries)]
    if clash:
        raise ValueError(f"{clash[0]} was not written by navprobe (it is not listed in "
                         f"{folder / MANIFEST}); move it away or choose another --out")  # fmt: skip
    return False, [p for p in present if p not in foreign]


def _not_empty(folder: Path, outputs: Outputs, present: list[Path]) -> str:
    more = f" and {len(present) - 1} more" if len(present) > 1 else ""
    text = f"output folder {folder} is not empty ({present[0].name}{more})"
    if outputs.resumes:
        text += f" and holds no {outputs.command} to resume"
    return (f"{text}; pass --force to replace what navprobe wrote there (other files stay), "
            "or choose another --out")  # fmt: skip


def _resumable(folder: Path, outputs: Outputs, record: dict | None) -> bool:
    """The command's own folder, to continue: its manifest says so, or (a folder written
    before manifests existed) its results file is there."""
    if outputs.resumes is None:
        return False
    if record is not None:
        return record.get("command") == outputs.command
    return (folder / outputs.resumes).is_file()


def _bookkeeping(name: str) -> bool:
    """The lock, the manifest and a manifest's temporary file."""
    return name in BOOKKEEPING or name.startswith(f"{MANIFEST}.")


def _matches(name: str, patterns) -> bool:
    return any(fnmatch(name, p) for p in patterns)


def _remove(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink()


def _manifest(folder: Path) -> dict | None:
    try:
        record = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def _write_manifest(folder: Path, outputs: Outputs, earlier: dict | None) -> None:
    """Record what this command writes (kept with what a resumed folder recorded)."""
    entries = dict.fromkeys([*(earlier or {}).get("entries", []), *outputs.entries])
    record = {"written_by": "navprobe", "command": outputs.command, "entries": list(entries),
              "kept": list(outputs.kept)}  # fmt: skip
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f"{MANIFEST}.")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
    os.replace(tmp, folder / MANIFEST)
