"""Errors as a user meets them: the first failure and where its traceback is written, an
immediate "busy" from an environment server, the address in `serve-env` errors, a log
line for a wrong token, and error text printed as written (real processes)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli_checks import one_line_error
from env_servers import TOKEN, start_server
from navprobe.envs.remote import RemoteEnv

NAVPROBE = Path(sys.executable).with_name("navprobe")


def navprobe(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "NAVPROBE_ENV_TOKEN": TOKEN}
    return subprocess.run([str(NAVPROBE), *args], capture_output=True, text=True, env=env,
                          timeout=timeout)  # fmt: skip


@pytest.fixture(scope="module")
def episode(tmp_path_factory) -> str:
    out = tmp_path_factory.mktemp("eps")
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--seed", "3",
                   "--out", str(out))  # fmt: skip
    assert res.returncode == 0, res.stderr
    return str(out / "val" / "val.json.gz")


def test_a_killed_server_is_named_as_the_first_failure_with_the_error_file(tmp_path, episode):
    server, address = start_server(tmp_path / "server.log")
    out = tmp_path / "run"
    env = {**os.environ, "NAVPROBE_ENV_TOKEN": TOKEN}
    run = subprocess.Popen([str(NAVPROBE), "run", "--env", address, "--episode", episode,
                            "--out", str(out), "--quiet", "--env-timeout", "10"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                           env=env)  # fmt: skip
    trace = out / "trace.jsonl"
    deadline = time.monotonic() + 120
    while not (trace.is_file() and trace.read_text()) and time.monotonic() < deadline:
        assert run.poll() is None, run.stderr.read()
        time.sleep(0.02)
    server.send_signal(signal.SIGKILL)  # while the agent plays its first decision
    server.wait(10)
    _, err = run.communicate(timeout=120)
    res = subprocess.CompletedProcess(run.args, run.returncode, "", err)
    message = one_line_error(res, 1, f"environment server {address}: ", str(out / "error.txt"))
    first = message.split(f"environment server {address}: ", 1)[1]
    assert not first.startswith("metrics"), message  # the first failure, not the last
    assert "EnvironmentConnectionError" in (out / "error.txt").read_text()


def test_a_second_client_is_told_the_server_is_busy_within_a_second(tmp_path, episode):
    server, address = start_server(tmp_path / "server.log")
    try:
        with RemoteEnv(address, token=TOKEN, timeout_s=10):  # the first client
            res = navprobe("run", "--env", address, "--episode", episode, "--env-timeout", "1",
                           "--out", str(tmp_path / "second"), "--quiet")  # fmt: skip
    finally:
        server.terminate()
        server.wait(10)
    # a reply, not the time-out: with --env-timeout 1 a silent server gives "no reply"
    one_line_error(res, 2, f"{address}: hello: busy", "one at a time")
    log = (tmp_path / "server.log").read_text()
    assert "refused a client from 127.0.0.1:" in log and "busy" in log


def test_a_wrong_token_is_logged_by_the_server(tmp_path):
    server, address = start_server(tmp_path / "server.log")
    try:
        with pytest.raises(ConnectionError, match="auth"):
            RemoteEnv(address, token="wrong", timeout_s=5)
    finally:
        server.terminate()
        server.wait(10)
    assert "auth: wrong authentication token" in (tmp_path / "server.log").read_text()


@pytest.mark.slow
def test_serve_env_errors_name_the_address_or_the_path(tmp_path):
    server, address = start_server(tmp_path / "server.log")
    try:
        port = address.rsplit(":", 1)[1]
        res = navprobe("serve-env", "builtin", "--port", port, timeout=60)
        one_line_error(res, 2, f"127.0.0.1:{port}", "in use")
    finally:
        server.terminate()
        server.wait(10)
    (tmp_path / "file").write_text("")
    sock = tmp_path / "file" / "env.sock"
    res = navprobe("serve-env", "builtin", "--unix", str(sock), timeout=60)
    one_line_error(res, 2, str(sock))


def test_error_text_is_printed_as_written(tmp_path):
    name = tmp_path / ":100: [bold]x[/bold].json.gz"
    res = navprobe("sim", "oracle", "--episode", str(name), "--out", str(tmp_path / "o"))
    one_line_error(res, 2, ":100:", "[bold]x[/bold]")


def test_an_unreachable_world_is_one_line_and_touches_no_folder(tmp_path, episode):
    out = tmp_path / "run"
    res = navprobe("run", "--env", "remote://127.0.0.1:9", "--episode", episode, "--out",
                   str(out), "--quiet", "--env-timeout", "3")  # fmt: skip
    one_line_error(res, 2, "remote://127.0.0.1:9", "cannot connect")
    assert not out.exists()
