"""The Habitat server (`python -m navprobe_envkit.habitat`) run for real: habitat-sim 0.3.3
and habitat-lab 0.3.3 from `.venv/habitat` (made by `make test` when the habitat-sim
wheel is present), rendering on the CPU (`--gpu -1`)."""

from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PYTHON = Path(
    os.environ.get("NAVPROBE_HABITAT_PYTHON", ROOT / ".venv" / "habitat" / "bin" / "python")
)
WHEELS = [ROOT.parent / "shared" / "habitat", Path("/work/shared/habitat")]
TOKEN = "habitat-test-token"
START_TIMEOUT_S = 240.0


def skip_reason() -> str | None:
    """Why the Habitat server cannot run here, in one line, or None when it can."""
    if PYTHON.exists():
        return None
    if not any(w.is_dir() and any(w.glob("habitat_sim-*.whl")) for w in WHEELS):
        return "no habitat-sim wheel (../shared/habitat): the Habitat server tests need it"
    return f"no Habitat venv at {PYTHON.parent.parent}: `make test` builds it from the wheel"


requires_habitat = [
    pytest.mark.habitat,
    pytest.mark.skipif(skip_reason() is not None, reason=skip_reason() or ""),
]


def run_module(*args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    """`python -m navprobe_envkit.habitat ARGS` in the Habitat venv, to completion."""
    return subprocess.run([str(PYTHON), "-m", "navprobe_envkit.habitat", *args], env=_env(),
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)  # fmt: skip


def start_server(log: Path, *args: str) -> tuple[subprocess.Popen, str]:
    """The Habitat server with `args` on a free loopback port; (process, address) once it
    prints that it serves. Its stderr goes to `log`."""
    cmd = [str(PYTHON), "-m", "navprobe_envkit.habitat", "--gpu", "-1", "--port", "0", *args]
    with log.open("w") as err:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=_env(),
                                cwd=ROOT)  # fmt: skip
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
        match = re.search(r"serving .* on (remote://\S+)", line)
        if match:
            return proc, match.group(1)
    proc.kill()
    raise AssertionError(f"the Habitat server did not start; its log:\n{log.read_text()[-3000:]}")


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT / "src"), "NAVPROBE_ENV_TOKEN": TOKEN}
