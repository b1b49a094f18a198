"""Every prompt and reply kept: `navprobe run --reasoner openai` against the local model
server writes the call log (records/calls.jsonl: one line per attempt, the request as
the server received it, images once each by content hash, the raw reply), the trace
names each attempt's line, the episode page shows them, the run prints the model, calls,
tokens and cost, and the API key is written nowhere."""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fake_model import ModelServer
from fake_openai_server import Received, Scripted, reply
from navprobe.cli.main import app
from navprobe.core.trace_file import read_trace
from navprobe.episodes import write_vln_dataset
from navprobe.reasoning.call_log import CALL_LOG, read_call_log
from navprobe.reasoning.prompts import load_prompt
from navprobe.sim.episodes import iter_episodes

MODEL = "local-vl"
KEY = "sk-call-log-sentinel-0123456789"
# the first landmark-categories reply, sent as is: valid JSON with odd spacing, but not
# the schema (an extra field), so the call is repaired in a second attempt
RAW = '{ "categories" : ["chair"],\n  "unexpected": true }'


class _Recording(ModelServer):
    """The model server, keeping each request with the reply it sent, in order."""

    def __init__(self, **kw) -> None:
        super().__init__(**kw)
        self.exchanges: list[tuple[Received, Scripted]] = []

    def respond_to(self, received: Received) -> Scripted:
        sent = super().respond_to(received)
        self.exchanges.append((received, sent))
        return sent


def _categories(turn):
    return reply(RAW) if turn.k == 1 else None


def _leaky_executive(turn):
    """A first reply that is no JSON and repeats the API key (a server echoing it)."""
    return reply(f"no JSON here, and the key {KEY}") if turn.k == 1 else None


@pytest.fixture(scope="module")
def played(tmp_path_factory):
    """One episode of 2 decisions with its page; (folder, stdout, server)."""
    tmp = tmp_path_factory.mktemp("call_log")
    episode = next(iter_episodes("vln", 1, 21))
    file = write_vln_dataset([episode], tmp / "eps", "val")[0]
    (tmp / "prices.yaml").write_text(f"{MODEL}: {{prompt: 2.0, completion: 8.0}}\n")
    out = tmp / "run"
    with (
        pytest.MonkeyPatch.context() as mp,
        _Recording(
            stop_at=2, roles={"landmark_categories": _categories, "executive": _leaky_executive}
        ) as server,
    ):
        mp.setenv("OPENAI_API_KEY", KEY)
        res = CliRunner().invoke(app, [
            "run", "--episode", f"{file}#{episode.episode_id}", "--reasoner", "openai",
            "--model", MODEL, "--base-url", server.base_url, "--max-decisions", "2",
            "--prices", str(tmp / "prices.yaml"), "--report", "--out", str(out)])  # fmt: skip
    assert res.exit_code == 0, res.output
    return out, res.output, server


def _lines(out: Path) -> list[dict]:
    return [json.loads(x) for x in (out / "records" / CALL_LOG).read_text().splitlines()]


def _sent_parts(received: Received) -> list[tuple[str, list]]:
    """(role, parts) of each message the server received: text (the key masked, as the
    log keeps it), or the image's bytes."""
    out = []
    for m in received.body["messages"]:
        content = m["content"]
        if isinstance(content, str):
            out.append((m["role"], [_masked(content)]))
            continue
        parts = [_masked(p["text"]) if p["type"] == "text" else _data(p["image_url"]["url"])
                 for p in content]  # fmt: skip
        out.append((m["role"], parts))
    return out


def _masked(text: str) -> str:
    return text.replace(KEY, "***")


def _data(url: str) -> bytes:
    """The bytes of a base64 data URL."""
    return base64.b64decode(url.split(",", 1)[1])


def _logged_parts(line: dict, records: Path) -> list[tuple[str, list]]:
    """The same from a log line: text-only messages joined as they are sent."""
    out = []
    for m in line["messages"]:
        parts = [p["text"] if "text" in p else (records / p["image"]).read_bytes()
                 for p in m["parts"]]  # fmt: skip
        if all(isinstance(p, str) for p in parts):
            parts = ["\n\n".join(parts)]
        out.append((m["role"], parts))
    return out


def test_every_attempt_has_one_line_with_the_request_and_the_raw_reply(played):
    out, _, server = played
    lines = _lines(out)
    assert [line["id"] for line in lines] == list(range(len(lines)))
    assert len(lines) == len(server.exchanges) and not any(x["cache_hit"] for x in lines)
    for line, (received, sent) in zip(lines, server.exchanges, strict=True):
        assert _logged_parts(line, out / "records") == _sent_parts(received)
        text = sent.body["choices"][0]["message"]["content"]
        assert line["reply"]["text"] == _masked(text)
        assert line["reply"]["usage"]["prompt_tokens"] == sent.body["usage"]["prompt_tokens"]
        system = line["messages"][0]["parts"][0]["text"]
        fixed = next(x for x in load_prompt(line["role"]).system.splitlines() if "{" not in x)
        assert line["messages"][0]["role"] == "system" and fixed in system


def test_a_repaired_call_keeps_the_rejected_raw_reply_and_the_feedback(played):
    out, _, _ = played
    first, second = [x for x in _lines(out) if x["role"] == "landmark_categories"]
    assert first["reply"]["text"] == RAW and first["error_kind"] == "validation"
    assert first["error"] and second["attempt"] == 2 and second["error_kind"] is None
    assistant, feedback = second["messages"][-2:]
    assert assistant == {"role": "assistant", "parts": [{"text": RAW}]}
    assert "rejected" in feedback["parts"][0]["text"]


def test_images_are_stored_once_each_by_the_hash_of_the_bytes_sent(played):
    out, _, _ = played
    records = out / "records"
    named = [p["image"] for x in _lines(out) for m in x["messages"] for p in m["parts"]
             if "image" in p]  # fmt: skip
    files = sorted(records.glob("calls/*"))
    assert {f"calls/{f.name}" for f in files} == set(named)
    assert len(files) < len(named)  # the views go to the place memory and the executive
    for f in files:
        assert f.suffix == ".jpg" and hashlib.sha256(f.read_bytes()).hexdigest()[:16] == f.stem


def test_the_trace_names_each_attempts_line(played):
    out, _, _ = played
    log = read_call_log(out / "records")
    calls = [c for step in read_trace(out) for c in step["model_calls"]]
    assert [c["call_id"] for c in calls] == sorted(log)
    for c in calls:
        line = log[c["call_id"]]
        assert (line["role"], line["attempt"], line["request_key"]) == (
            c["role"], c["attempt"], c["request_key"])  # fmt: skip


def test_the_page_shows_each_calls_request_images_and_raw_reply(played):
    out, _, _ = played
    page = (out / "report" / "site" / "index.html").read_text()
    lines = _lines(out)
    assert page.count("<details") >= len(lines)
    executive = next(x for x in lines if x["role"] == "executive")
    for part in executive["messages"][1]["parts"]:
        if "text" in part:
            assert html.escape(part["text"]) in page
    assert html.escape(RAW) in page
    stored = {Path(h).name for h in re.findall(r'<img src="([^"]*/calls/[^"]+)"', page)}
    assert stored == {f.name for f in (out / "records" / "calls").iterdir()}
    assert all((out / "records" / "calls" / name).is_file() for name in stored)


def test_run_prints_the_model_calls_tokens_and_cost(played):
    out, output, _ = played
    calls = [c for step in read_trace(out) for c in step["model_calls"]]
    prompt = sum(c["prompt_tokens"] for c in calls)
    completion = sum(c["completion_tokens"] for c in calls)
    assert f"model    {MODEL} (every role)" in output
    assert f"calls    {len(calls)} (0 cache hits, 2 failed attempts)" in output
    assert f"tokens {prompt:,} prompt + {completion:,} completion" in output
    usd = (prompt * 2.0 + completion * 8.0) / 1e6
    assert f"cost     {usd:.4f} USD" in output


def test_no_api_key_is_written_in_the_episode_folder(played):
    out, _, server = played
    assert all(r.headers.get("authorization") == f"Bearer {KEY}" for r, _ in server.exchanges)
    leaked = [p for p in out.rglob("*") if p.is_file() and KEY.encode() in p.read_bytes()]
    assert leaked == []
    echoed = next(x for x in _lines(out) if x["role"] == "executive")
    assert echoed["reply"]["text"] == "no JSON here, and the key ***"


def test_a_replayed_run_logs_its_cache_hits_with_the_recorded_replies(played, tmp_path):
    out, _, _ = played
    episode = json.loads((out / "config.json").read_text())["episode"]
    cache = str(tmp_path / "cache.sqlite")

    def run(folder: str, mode: str, url: str):
        res = CliRunner().invoke(app, [
            "run", "--episode", episode, "--reasoner", "openai", "--model", MODEL,
            "--base-url", url, "--max-decisions", "2", "--cache", mode, "--cache-path", cache,
            "--out", str(tmp_path / folder)])  # fmt: skip
        assert res.exit_code == 0, res.output
        return _lines(tmp_path / folder), res.output

    with ModelServer(stop_at=2) as server:
        recorded, _ = run("recorded", "readwrite", server.base_url)
    replayed, output = run("replayed", "replay", "http://127.0.0.1:9/v1")
    assert len(replayed) == len(recorded) and all(x["cache_hit"] for x in replayed)
    assert not any(x["cache_hit"] for x in recorded)
    assert [x["reply"]["text"] for x in replayed] == [x["reply"]["text"] for x in recorded]
    assert [x["messages"] for x in replayed] == [x["messages"] for x in recorded]
    assert f"calls    {len(recorded)} ({len(recorded)} cache hits" in output


def test_a_torn_last_line_is_skipped(tmp_path):
    (tmp_path / CALL_LOG).write_text('{"id": 0, "role": "ekm"}\n{"id": 1, "ro')
    assert list(read_call_log(tmp_path)) == [0]
    assert read_call_log(tmp_path / "none") == {}


def test_every_eval_episode_keeps_its_call_log(tmp_path, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", KEY)
    out = tmp_path / "eval"
    with ModelServer(stop_at=1) as server:
        res = CliRunner().invoke(app, [
            "eval", "--dataset", "builtin:vln:2", "--runs", "1", "--reasoner", "openai",
            "--model", MODEL, "--base-url", server.base_url, "--max-decisions", "1",
            "--resolution", "320x180", "--out", str(out)])  # fmt: skip
        sent = len(server.requests)
    assert res.exit_code == 0, res.output
    logs = sorted(out.glob(f"episodes/**/records/{CALL_LOG}"))
    assert len(logs) == 2
    assert sum(len(read_call_log(p.parent)) for p in logs) == sent  # every request, logged
