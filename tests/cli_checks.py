"""Checks shared by the tests that run the `navprobe` command as a user does."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

NAVPROBE = Path(sys.executable).with_name("navprobe")


def navprobe(*args: str) -> subprocess.CompletedProcess:
    """The `navprobe` command of this environment, run to completion (5 min at most)."""
    return subprocess.run([str(NAVPROBE), *args], capture_output=True, text=True, timeout=300)


def written_episodes(out: Path, kind: str, seed: int) -> str:
    """`sim episodes` of one episode of `kind` into `out`; its episode file."""
    res = navprobe("sim", "episodes", "--kind", kind, "--count", "1", "--seed", str(seed),
                   "--out", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    return str(out / "val" / "val.json.gz")


def one_line_error(res: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """The error line of a command that failed with `code`: one line starting with
    "error:" and naming every word of `words`."""
    assert res.returncode == code, res.stderr
    err = res.stderr.strip()
    assert err.startswith("error:") and "\n" not in err, err
    for w in words:
        assert w in err, err
    return err
