"""`navprobe serve-env WORLD`: serve a world over the environment protocol.

The token comes from an environment variable (`NAVPROBE_ENV_TOKEN` by default) and is
never printed; clients use the same variable. The address printed on start-up is what
`--env` takes.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
from pathlib import Path
from typing import Any

import typer

from navprobe.cli.errors import fail, user_errors

app = typer.Typer(help="Serve a world over the environment protocol.", no_args_is_help=True)
HOST = typer.Option("127.0.0.1", help="address to listen on (loopback unless --allow-remote)")
PORT = typer.Option(0, help="TCP port (0: any free port)")
UNIX = typer.Option(None, help="listen on this Unix socket path instead of TCP")
TOKEN_ENV = typer.Option("NAVPROBE_ENV_TOKEN", help="environment variable holding the token")
ALLOW_REMOTE = typer.Option(False, help="allow a non-loopback --host (exposes the world)")


@app.command("builtin")
def builtin(
    host: str = HOST, port: int = PORT, unix: str = UNIX, token_env: str = TOKEN_ENV,
    allow_remote: bool = ALLOW_REMOTE,
    resolution: str = typer.Option("960x540", help="camera WIDTHxHEIGHT in pixels"),
    max_actions: int = typer.Option(500, help="default action budget of an episode"),
) -> None:  # fmt: skip
    """Serve the built-in simulator."""
    from navprobe.core.camera import CameraConfig
    from navprobe.envs.builtin import BuiltinEnv
    from navprobe.envs.served import BuiltinBackend

    width, height = parse_resolution(resolution)
    with user_errors():
        camera = CameraConfig(width=width, height=height)
    backend = BuiltinBackend(BuiltinEnv(camera=camera, max_actions=max_actions))
    serve_backend(backend, host, port, unix, token_env, allow_remote)


@app.command("habitat", context_settings={"allow_extra_args": True,
                                          "ignore_unknown_options": True})  # fmt: skip
def habitat(
    config: str = typer.Option("r2r", help="benchmark: r2r, rxr or objectnav"),
) -> None:
    """Say how to start the Habitat server (it runs beside habitat-sim, not here); exit 2."""
    print(habitat_instructions(config))
    raise typer.Exit(2)


def habitat_instructions(config: str) -> str:
    """How to start the Habitat server for `config`, with this checkout's paths."""
    src = Path(__file__).resolve().parents[2]
    venv = src.parent / ".venv" / "habitat" / "bin" / "python"
    python = str(venv) if venv.exists() else "python"
    split = "val" if config == "objectnav" else "val_unseen"
    lines = [
        "The Habitat server runs in the Python environment that has habitat-sim and",
        "habitat-lab (not NavProbe's), with NavProbe's src/ on PYTHONPATH:",
        "",
        f"  PYTHONPATH={src} {python} -m navprobe_envkit.habitat --config {config} \\",
        f"      --split {split} --data-root DATA_ROOT --check-install",
        f"  NAVPROBE_ENV_TOKEN=... PYTHONPATH={src} {python} -m navprobe_envkit.habitat \\",
        f"      --config {config} --split {split} --data-root DATA_ROOT --gpu 0   (-1: CPU)",
        "",
        "It prints the address to give `navprobe run/eval --env` (same NAVPROBE_ENV_TOKEN).",
        "Without Matterport3D/HM3D: `navprobe sim export-habitat --out DATA_ROOT ...` makes a",
        "data root of built-in houses. See docs/habitat.md.",
    ]
    if not venv.exists():
        lines.append("This checkout has no Habitat venv (`make habitat-venv` builds one from the "
                     "habitat-sim wheel, where there is one).")  # fmt: skip
    return "\n".join(lines)


def parse_resolution(text: str) -> tuple[int, int]:
    """(width, height) of `WIDTHxHEIGHT`, or a one-line error."""
    w, sep, h = text.lower().partition("x")
    if not sep or not w.isdigit() or not h.isdigit() or int(w) == 0 or int(h) == 0:
        raise fail(f"--resolution must be WIDTHxHEIGHT, for example 960x540, got {text!r}")
    return int(w), int(h)


def serve_backend(backend: Any, host: str, port: int, unix: str | None, token_env: str,
                  allow_remote: bool) -> None:  # fmt: skip
    """Serve `backend` until Ctrl-C or SIGTERM, printing the address once listening."""
    from navprobe_envkit.server import serve

    token = os.environ.get(token_env)
    if not token:
        raise fail(f"environment variable {token_env} is not set: export a secret token "
                   f"(for example `export {token_env}=$(openssl rand -hex 16)`) for the server "
                   "and its clients")  # fmt: skip
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s")
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    name = getattr(backend, "name", "world")

    def ready(address: object) -> None:
        print(f"serving {name} on {address}", flush=True)

    with user_errors(), contextlib.suppress(KeyboardInterrupt):
        serve(backend, token, host, port, unix, allow_remote, ready=ready)
