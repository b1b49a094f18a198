"""A model that is dead or goes away is an error, never a result.

Before the first episode `run` and `eval` check the endpoint and stop in one line when
it does not answer. A model that answers the check and then drops every request (a
crashed server behind a live proxy) makes each episode an error: `run` exits 1 with no
metrics table, `eval` writes error rows, stops after consecutive connection failures,
`report` counts them, and `--retry-errors` runs them again once the model is back.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from fake_model import ModelServer

MODEL = "local-vl"
SMALL = ["--max-decisions", "2", "--resolution", "320x180"]


def navprobe(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("navprobe")
    return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=300)


class _DropsRequests(BaseHTTPRequestHandler):
    """Lists one model; every chat completion's connection is cut before a reply."""

    def do_GET(self) -> None:
        body = json.dumps(
            {
                "object": "list",
                "data": [{"id": MODEL, "object": "model", "created": 0, "owned_by": "me"}],
            }
        )
        self.send_response(200)
        self.send_header("content-type", "application/json")
        self.send_header("content-length", str(len(body)))
        self.end_headers()
        self.wfile.write(body.encode())

    def do_POST(self) -> None:
        self.rfile.read(int(self.headers.get("content-length", 0)))
        self.connection.shutdown(socket.SHUT_RDWR)
        self.close_connection = True

    def log_message(self, *args) -> None:
        """Quiet."""


@pytest.fixture
def gone():
    """The base URL of a model endpoint that lists its model but drops every request."""
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _DropsRequests)
    threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.02},
                     daemon=True).start()  # fmt: skip
    yield f"http://127.0.0.1:{httpd.server_address[1]}/v1"
    httpd.shutdown()
    httpd.server_close()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _episode(tmp_path: Path) -> str:
    res = navprobe("sim", "episodes", "--kind", "vln", "--count", "1", "--seed", "5",
                   "--out", str(tmp_path / "eps"))  # fmt: skip
    assert res.returncode == 0, res.stderr
    return f"{tmp_path / 'eps' / 'val' / 'val.json.gz'}#0"


def _model(url: str) -> list[str]:
    return ["--reasoner", "openai", "--model", MODEL, "--base-url", url, "--model-timeout", "2"]


@pytest.mark.slow
def test_a_dead_endpoint_stops_run_and_eval_before_anything_runs(tmp_path):
    dead = f"http://127.0.0.1:{_free_port()}/v1"
    res = navprobe("run", "--episode", _episode(tmp_path), *_model(dead),
                   "--out", str(tmp_path / "run"))  # fmt: skip
    assert res.returncode == 2 and "does not answer" in res.stderr and dead in res.stderr
    assert not (tmp_path / "run").exists()
    res = navprobe("eval", "--dataset", "builtin:vln:2", *_model(dead), *SMALL,
                   "--out", str(tmp_path / "eval"))  # fmt: skip
    assert res.returncode == 2 and "does not answer" in res.stderr
    assert not (tmp_path / "eval" / "results.jsonl").exists()


def test_no_model_named_is_an_error(tmp_path):
    res = navprobe("run", "--episode", _episode(tmp_path), "--reasoner", "openai",
                   "--out", str(tmp_path / "run"))  # fmt: skip
    assert res.returncode == 2 and "has no model" in res.stderr


@pytest.mark.slow
def test_run_with_a_model_that_goes_away_exits_1_without_metrics(tmp_path, gone):
    res = navprobe("run", "--episode", _episode(tmp_path), *_model(gone),
                   "--out", str(tmp_path / "run"))  # fmt: skip
    assert res.returncode == 1, res.stderr
    assert "no metrics" in res.stdout and "SPL" not in res.stdout
    assert "ended by error" in res.stderr and "connection" in res.stderr.lower()
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["ended_by"] == "error" and metrics["error_kind"] == "model_connection"


def _rows(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]


@pytest.mark.slow
def test_eval_records_error_rows_stops_reports_and_retries_them(tmp_path, gone):
    out = tmp_path / "eval"
    common = ["eval", "--dataset", "builtin:vln:4", "--runs", "1", *SMALL, "--out", str(out)]
    res = navprobe(*common, *_model(gone), "--max-connection-failures", "2")
    assert res.returncode == 1 and "2 episodes in a row could not reach the model" in res.stderr
    rows = _rows(out)
    assert len(rows) == 2 and {r["status"] for r in rows} == {"error"}
    assert {r["error_kind"] for r in rows} == {"model_connection"}
    assert all("success" not in r for r in rows)

    res = navprobe("report", str(out))
    assert res.returncode == 0, res.stderr
    table = (out / "report" / "tables.md").read_text()
    header = next(line for line in table.splitlines() if "errors" in line)
    cells = [c.strip() for c in table.splitlines()[table.splitlines().index(header) + 2].split("|")]
    assert cells[[c.strip() for c in header.split("|")].index("errors")] == "2"

    with ModelServer() as server:
        res = navprobe(*common, *_model(server.base_url), "--retry-errors")
    assert res.returncode == 0, res.stderr
    last = {r["episode_key"]: r for r in _rows(out)}
    assert len(last) == 4 and {r["status"] for r in last.values()} == {"done"}


@pytest.mark.slow
def test_an_eval_whose_every_episode_ended_by_model_error_exits_1(tmp_path):
    def nonsense(turn):
        return {"nonsense": 1}  # never valid: every call fails after its attempts

    out = tmp_path / "eval"
    with ModelServer(roles={"landmark_categories": nonsense}) as server:
        res = navprobe("eval", "--dataset", "builtin:vln:2", "--runs", "1", *SMALL,
                       *_model(server.base_url), "--out", str(out))  # fmt: skip
    assert res.returncode == 1, res.stderr
    assert "every episode of this run ended by error" in " ".join(res.stderr.split())
    rows = _rows(out)
    assert len(rows) == 2 and {r["error_kind"] for r in rows} == {"model"}
