"""One NavProbe command at a time per output folder: an exclusive lock on `.navprobe.lock`.

The command that writes a folder (the `navprobe eval` driver, a `navprobe run`...) takes
an exclusive `flock` on `<folder>/.navprobe.lock` and holds it until it ends; `release()`
removes the file and frees the lock, and the kernel frees it anyway when the process
dies, so a killed command never leaves the folder locked. The file holds who took the
lock (pid, host, command, start time), so a second command on the same folder can name
the first, and a command that finds a file it can lock knows its holder ended without
releasing it (killed with SIGKILL, a power cut): it takes the lock over and says so
(`FolderLock.stale`). Evaluation workers (local worker processes and Ray workers) never
take this lock: they claim environment servers with their own locks
(`navprobe.eval.env_slots`), so they are no second command.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_FILE = ".navprobe.lock"


class FolderInUse(ValueError):
    """Another live NavProbe command holds the folder's lock."""


class FolderLock:
    """The held lock on one folder; `release()` removes its file and frees it. `stale` is
    the record a holder that ended without releasing left in the file (else None)."""

    def __init__(self, folder: Path, command: str):
        self.path = Path(folder) / LOCK_FILE
        while True:
            fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise FolderInUse(in_use_message(Path(folder))) from None
            if _is_current(fd, self.path):
                break
            os.close(fd)  # its holder removed that file as it released it: lock the new one
        self.stale = _holder_record(os.read(fd, 65536))
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(_holder(command)).encode(), 0)
        self._fd, self._pid = fd, os.getpid()

    def release(self) -> None:
        """Remove the lock file (while still holding it) and free the lock."""
        if self._fd < 0:
            return
        if os.getpid() == self._pid and _is_current(self._fd, self.path):
            self.path.unlink(missing_ok=True)
        os.close(self._fd)
        self._fd = -1


def stale_note(folder: Path, record: dict) -> str:
    """One line saying whose stale lock on `folder` was taken over."""
    alive = record["host"] == socket.gethostname() and _alive(record["pid"])
    state = "ended without releasing it" if not alive else "no longer holds it"
    return (f"took over the lock on {folder} left by navprobe {record['command']} (pid "
            f"{record['pid']} on {record['host']}, started {record['started']}), which "
            f"{state}")  # fmt: skip


@contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises KeyboardInterrupt (as Ctrl-C does), so that
    `finally` clauses release what the command holds; only in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt(f"signal {signum}")

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def check_unlocked(folder: Path) -> None:
    """FolderInUse if a live command holds `folder`'s lock; creates nothing."""
    path = Path(folder) / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # no lock file (or none we can read): nobody to wait for
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise FolderInUse(in_use_message(Path(folder))) from None
    finally:
        os.close(fd)


def in_use_message(folder: Path) -> str:
    """One line naming the process that holds `folder`'s lock, as far as it is known."""
    holder = _read_holder(folder / LOCK_FILE)
    who = f"navprobe {holder['command']} (pid {holder['pid']} on {holder['host']}, " \
          f"started {holder['started']})" if holder else "another navprobe command"  # fmt: skip
    return (f"{folder} is in use by {who}: one command at a time writes a folder; wait "
            "for it to end or choose another --out")  # fmt: skip


def _holder(command: str) -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "command": command,
            "argv": sys.argv[1:], "started": time.strftime("%Y-%m-%d %H:%M:%S")}  # fmt: skip


def _holder_record(data: bytes) -> dict | None:
    """The holder record in a lock file's bytes, or None."""
    try:
        record = json.loads(data or b"null")
    except ValueError:
        return None
    keys = {"pid", "host", "command", "started"}
    return record if isinstance(record, dict) and keys <= set(record) else None


def _read_holder(path: Path, attempts: int = 20) -> dict | None:
    """The holder record; the holder writes it just after locking, so an empty file is
    read again a few times (for up to 0.2 s)."""
    for _ in range(attempts):
        try:
            record = _holder_record(path.read_bytes())
        except OSError:
            record = None
        if record is not None:
            return record
        time.sleep(0.01)
    return None


def _is_current(fd: int, path: Path) -> bool:
    """Whether `fd` is the file now at `path` (not one a releasing holder removed)."""
    try:
        here, there = os.fstat(fd), os.stat(path)
    except OSError:
        return False
    return (here.st_dev, here.st_ino) == (there.st_dev, there.st_ino)


def _alive(pid: object) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        pass
    return True
