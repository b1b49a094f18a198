"""Output folders: refuse to mix new results with old ones, and never touch a user's file.

Every command that writes a folder (`run`, `demo`, `eval`, `sim episodes|export-habitat|
scenarios|render|oracle`, `report`) declares the top-level entries it writes there
(`Outputs`) and opens the folder with `claimed`:

- before anything is created, the folder is checked: a file where the folder should
  be, a parent that is a file, a folder another NavProbe command is writing (it is
  named: see `folder_lock`) and a folder that already holds something are one-line
  errors (ValueError);
- a file NavProbe did not write (not recorded in the folder's `.navprobe.json`) is
  never claimed, read or removed: if it has a name the command writes, the command
  refuses, with or without `--force`, naming it;
- `--force` removes the entries NavProbe recorded writing there, and nothing else;
- `eval` resumes its own evaluation folder without `--force` (that is how it resumes);
- `report` writes derived files only: it replaces its own earlier report without
  `--force` (a folder whose manifest names `report`);
- caches a command reads again (`cache.sqlite`, the query-label store) are kept and do
  not make a folder "not empty".

The folder is then created, locked for the command's lifetime (SIGTERM is handled as
Ctrl-C so that the lock is released), and its manifest written before the first
result with the patterns of what the command writes, so a killed command leaves a
folder `--force` can clear; when the command ends, however it ends, the manifest
records the names it wrote and the lock file is removed.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from fnmatch import fnmatch
from pathlib import Path

import typer
from rich.text import Text

from navprobe.cli.errors import err_console
from navprobe.cli.folder_lock import (
    LOCK_FILE,
    FolderLock,
    check_unlocked,
    sigterm_as_interrupt,
    stale_note,
)
from navprobe.eval.result_log import written_by_navprobe

MANIFEST = ".navprobe.json"
BOOKKEEPING = (MANIFEST, LOCK_FILE)
CACHE = ("cache.sqlite", "cache.sqlite-wal", "cache.sqlite-shm")
KEEP_RECORDS = typer.Option(
    "compact", "--keep-records",
    help="after each episode: compact (views and frames smaller, about 150 kB per "
    "decision) | all (every record as written)",
)  # fmt: skip
FORCE = typer.Option(False, "--force", help="replace what navprobe wrote in the output folder "
                     "(files it did not write stay)")  # fmt: skip


def check_keep_records(value: str) -> None:
    """ValueError unless `value` is a `--keep-records` choice."""
    from navprobe.memory.records_kept import KEEP_CHOICES

    if value not in KEEP_CHOICES:
        raise ValueError(f"--keep-records must be {' or '.join(KEEP_CHOICES)}, got {value!r}")


@dataclass(frozen=True)
class Outputs:
    """What a command writes in its folder: `entries` (glob patterns of top-level names)
    are replaced by `--force`; `kept` ones (caches) are never removed; `resumes` names
    the file that marks a folder the command continues on its own (eval's results);
    `derived` outputs replace the command's own earlier ones without `--force`;
    `recognizes` tells a folder the command wrote before folders had manifests."""

    command: str
    entries: tuple[str, ...]
    kept: tuple[str, ...] = ()
    resumes: str | None = None
    derived: bool = False
    recognizes: Callable[[Path], bool] | None = None


RUN = Outputs("run", ("config.json", "trace.jsonl", "metrics.json", "route.png", "records",
                      "report", "error.txt"), CACHE)  # fmt: skip
DEMO = Outputs("demo", ("episodes", "vln", "objectnav"))
EVAL = Outputs("eval", ("results.jsonl", "results.jsonl.torn", "results.corrupt.jsonl",
                        "configs", "episodes", "report", ".env-locks"),
               (*CACHE, "query_labels.jsonl"), "results.jsonl",
               recognizes=written_by_navprobe)  # fmt: skip
EPISODES = Outputs("sim episodes", ("*.json.gz", "content"))


def _scene_written_before_manifests(folder: Path) -> bool:
    """A house's scene folder export-habitat wrote before folders had manifests: only
    its scene files, named after the folder."""
    from navprobe.sim.habitat_scene import SCENE_FILES

    names = {p.name for p in folder.iterdir() if not _bookkeeping(p.name)}
    return bool(names) and names <= {folder.name + suffix for suffix in SCENE_FILES}


# a house's scene folder of a Habitat data root; the kinds exported to one root share
# their houses, so an export replaces the scene files an earlier one wrote
SCENE = Outputs("sim export-habitat", ("*.glb", "*.stage_config.json", "*.semantic.txt"),
                derived=True, recognizes=_scene_written_before_manifests)  # fmt: skip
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
    replaces and record this command's entries (with those of a resumed folder); at
    the end record the names written and remove the lock."""
    folder = Path(folder)
    check_output(folder, outputs, force)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        lock = FolderLock(folder, outputs.command)
    except OSError as e:
        raise ValueError(f"output folder {folder} is not writable ({e.strerror or e})") from None
    try:
        if lock.stale:
            note = stale_note(folder, lock.stale)
            err_console.print(Text.assemble(("note:", "yellow"), " ", note), soft_wrap=True)
        with sigterm_as_interrupt():
            resume, doomed = _removals(folder, outputs, force)  # again, under the lock
            for path in doomed:
                _remove(path)
            record = _write_manifest(folder, outputs, _record(folder, outputs) if resume else None)
            try:
                yield
            finally:
                with suppress(OSError):  # the manifest written above stays valid
                    _record_written(folder, record)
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
    if not present:
        return False, []
    record = _record(folder, outputs)
    ours = [p for p in present if _wrote(p, record)]
    clash = [p for p in present if p not in ours and _matches(p.name, outputs.entries)]
    if clash:
        why = f"{folder / MANIFEST} does not list it" if record else f"{folder} has no {MANIFEST}"
        raise ValueError(f"{clash[0]} was not written by navprobe ({why}), and this command "
                         "writes that name; move it away or choose another --out")  # fmt: skip
    own = record is not None and record.get("command") == outputs.command
    if not force and own and outputs.resumes:
        return True, []
    if not force and not (own and outputs.derived):
        raise ValueError(_not_empty(folder, outputs, present))
    return False, ours


def _record(folder: Path, outputs: Outputs) -> dict | None:
    """The folder's manifest; for a folder the command wrote before manifests existed,
    the manifest it would have written."""
    record = _manifest(folder)
    if record is None and outputs.recognizes is not None and outputs.recognizes(folder):
        return {"command": outputs.command, "entries": list(outputs.entries)}
    return record


def _wrote(path: Path, record: dict | None) -> bool:
    """Whether NavProbe wrote `path`: the manifest names it (a command that did not end
    recorded only its patterns), or it is a folder with a manifest of its own."""
    if record is not None:
        names = record.get("written")
        if names is None and _matches(path.name, [*record.get("entries", []),
                                                  *record.get("kept", [])]):  # fmt: skip
            return True
        if names is not None and path.name in names:
            return True
    return path.is_dir() and _manifest(path) is not None


def _not_empty(folder: Path, outputs: Outputs, present: list[Path]) -> str:
    more = f" and {len(present) - 1} more" if len(present) > 1 else ""
    text = f"output folder {folder} is not empty ({present[0].name}{more})"
    if outputs.resumes:
        text += f" and holds no {outputs.command} to resume"
    return (f"{text}; pass --force to replace what navprobe wrote there (other files stay), "
            "or choose another --out")  # fmt: skip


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
    """The manifest NavProbe wrote in `folder`, or None."""
    try:
        record = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) and record.get("written_by") == "navprobe" else None


def _write_manifest(folder: Path, outputs: Outputs, earlier: dict | None) -> dict:
    """Record what this command writes (kept with what a resumed folder recorded)."""
    entries = dict.fromkeys([*(earlier or {}).get("entries", []), *outputs.entries])
    record = {"written_by": "navprobe", "command": outputs.command, "entries": list(entries),
              "kept": list(outputs.kept)}  # fmt: skip
    _save(folder, record)
    return record


def _record_written(folder: Path, record: dict) -> None:
    """Add to the manifest the names the command wrote: at its end every name its
    patterns match was its own (the claim refused any other) or written since."""
    names = [p.name for p in folder.iterdir() if not _bookkeeping(p.name)]
    _save(folder, {**record, "written": sorted(n for n in names if _matches(n, record["entries"]))})


def _save(folder: Path, record: dict) -> None:
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f"{MANIFEST}.")
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
    os.replace(tmp, folder / MANIFEST)
