"""The HTML reports, generated from real traces of built-in runs and opened in headless
Chromium (driven over its DevTools pipe with the standard library only).

An episode is played by the scripted agent with an instruction carrying markup and
script; a 2-episode evaluation is run by the real runner. Browser tests skip when
Debian's `chromium` is not installed.
"""

from __future__ import annotations

import base64
import dataclasses
import io
import json
import os
import re
import select
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image
from typer.testing import CliRunner

from eval_fixtures import SMALL_CAMERA, small_settings, vln_episodes
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.cli.main import app
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.eval.executors import LocalExecutor
from navprobe.eval.labeller import RuleLabeller
from navprobe.eval.report import build_report
from navprobe.eval.report_site import write_run_site
from navprobe.eval.runner import evaluate
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.viz.html.episode_data import load_episode
from navprobe.viz.html.site import write_episode_site
from navprobe.viz.html.video import FPS

pytestmark = pytest.mark.slow  # evaluations, episode sites and a headless browser

INJECTED = ("<script>document.title='pwned';window.pwned=1</script>"
            "<img src=x onerror=\"document.title='pwned';window.pwned=2\">")  # fmt: skip
CHROMIUM = shutil.which("chromium")
TIMEOUT_S = 20
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed "
                                    "(apt-get install chromium; .ci/run does)")  # fmt: skip


class Browser:
    """One headless Chromium page over the DevTools protocol on `--remote-debugging-pipe`
    (fd 3 in, fd 4 out, messages ended by NUL)."""

    def __init__(self, profile: Path, width: int = 1400, height: int = 1000):
        to_child, self._out = os.pipe()
        self._in, from_child = os.pipe()

        def pipes() -> None:
            os.dup2(to_child, 3)
            os.dup2(from_child, 4)

        args = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                "--no-first-run", "--disable-background-networking", "--disable-sync",
                "--disable-component-update", "--hide-scrollbars", "--remote-debugging-pipe",
                f"--user-data-dir={profile}", "about:blank"]  # fmt: skip
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        fds = (to_child, from_child, 3, 4)
        self.proc = subprocess.Popen(args, preexec_fn=pipes, pass_fds=fds, **quiet)
        os.close(to_child)
        os.close(from_child)
        self._buffer, self._id, self._events = b"", 0, []
        target = self._call("Target.createTarget", url="about:blank")["targetId"]
        self._session = self._call("Target.attachToTarget", targetId=target, flatten=True)[
            "sessionId"
        ]
        self.call("Page.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=width, height=height,
                  deviceScaleFactor=1, mobile=False)  # fmt: skip

    def _call(self, method: str, session: str | None = None, **params) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params}
        if session:
            msg["sessionId"] = session
        os.write(self._out, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply["result"]
            self._events.append(reply)

    def _read(self) -> dict:
        while b"\0" not in self._buffer:
            if not select.select([self._in], [], [], TIMEOUT_S)[0]:
                raise TimeoutError(f"chromium sent nothing for {TIMEOUT_S} s")
            chunk = os.read(self._in, 1 << 16)
            if not chunk:
                raise RuntimeError("chromium closed the DevTools pipe")
            self._buffer += chunk
        line, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(line)

    def call(self, method: str, **params) -> dict:
        return self._call(method, self._session, **params)

    def open(self, url: str) -> None:
        """Load `url` (a page again after about:blank, so that its script starts anew)."""
        for target in ("about:blank", url):
            self._events.clear()
            self.call("Page.navigate", url=target)
            while not any(e.get("method") == "Page.loadEventFired" for e in self._events):
                self._events.append(self._read())

    def eval(self, expression: str):
        return self.call("Runtime.evaluate", expression=expression, returnByValue=True)[
            "result"
        ].get("value")

    def key(self, key: str) -> None:
        code = {"ArrowRight": 39, "ArrowLeft": 37, "j": 74, "k": 75}[key]
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, windowsVirtualKeyCode=code,
                      code=key if key.startswith("Arrow") else f"Key{key.upper()}")  # fmt: skip

    def screenshot(self) -> np.ndarray:
        data = self.call("Page.captureScreenshot", format="png")["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait()
        os.close(self._in)
        os.close(self._out)


@pytest.fixture(scope="module")
def episode_folder(tmp_path_factory) -> Path:
    """A built-in VLN episode, its instruction carrying markup, played by the scripted
    agent for up to 5 decisions."""
    folder = tmp_path_factory.mktemp("episode")
    spec = next(iter(vln_episodes(1)))
    spec = dataclasses.replace(spec, instruction=f"{spec.instruction} Then stop. {INJECTED}")
    agent = NavProbeAgent(ScriptedReasoner(), AgentConfig(max_decisions=5),
                          lambda cats: SensorDetector(cats))  # fmt: skip
    run_one(BuiltinEnv(camera=SMALL_CAMERA), spec, agent, folder, {"test": True})
    return folder


@pytest.fixture(scope="module")
def episode_page(episode_folder) -> Path:
    return write_episode_site(episode_folder, video=True)


@pytest.fixture(scope="module")
def run_page(tmp_path_factory) -> Path:
    """A 2-episode evaluation (one run, 3 decisions each) and its site."""
    out = tmp_path_factory.mktemp("eval")
    executor = LocalExecutor(2)
    try:
        evaluate([small_settings(out)], vln_episodes(2), 1, out, executor)
    finally:
        executor.close()
    return write_run_site(build_report(out, RuleLabeller()))


@pytest.fixture()
def browser(tmp_path):
    b = Browser(tmp_path / "profile")
    yield b
    b.close()


def _decisions(folder: Path) -> list[dict]:
    return [s for s in read_trace(folder) if s["decision"] >= 0]


def _not_blank(image: np.ndarray) -> None:
    assert image.shape[0] > 500 and image.std() > 20, "the screenshot is blank"


class _Links(HTMLParser):
    def __init__(self):
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.links += [v for k, v in attrs if k in ("src", "href") and v]


def _links(page: Path) -> list[str]:
    parser = _Links()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser.links


@needs_chromium
def test_the_episode_page_shows_every_decision_and_keys_step_through_them(
    episode_page, episode_folder, browser
):
    n = len(_decisions(episode_folder))
    assert n >= 2
    browser.open(episode_page.as_uri())
    assert browser.eval("document.querySelectorAll('section.decision').length") == n
    assert browser.eval("document.querySelectorAll('.timeline a.tick').length") == n
    assert browser.eval("document.querySelector('#episode').dataset.decisions") == str(n)
    _not_blank(browser.screenshot())
    shown = "[...document.querySelectorAll('section.decision')].filter(s => s.offsetParent)"
    current = "document.body.dataset.current"
    assert browser.eval(current) == "0" and browser.eval(f"{shown}.length") == 1
    browser.key("ArrowRight")
    assert browser.eval(current) == "1" and browser.eval("location.hash") == "#d1"
    assert browser.eval(f"{shown}[0].dataset.decision") == "1"
    browser.key("j")
    browser.key("k")
    assert browser.eval(current) == "1"
    browser.key("ArrowLeft")
    browser.key("ArrowLeft")  # stays on the first decision
    assert browser.eval(current) == "0"
    browser.open(f"{episode_page.as_uri()}#d{n - 1}")
    assert browser.eval(current) == str(n - 1)
    assert browser.eval(f"{shown}[0].querySelectorAll('.views img').length") == 4


@needs_chromium
def test_injected_markup_in_the_instruction_and_replies_is_text_never_run(episode_page, browser):
    text = episode_page.read_text(encoding="utf-8")
    assert "<script>document" not in text and "<img src=x" not in text
    assert text.count("&lt;script&gt;document") >= 3  # the goal, the agenda, the assessments
    browser.open(episode_page.as_uri())
    assert browser.eval("document.title").startswith("NavProbe · vln")
    assert browser.eval("typeof window.pwned") == "undefined"
    assert browser.eval("document.scripts.length") == 1  # the page's own navigation
    assert browser.eval("document.querySelectorAll('img[src=x]').length") == 0
    assert INJECTED in browser.eval("document.querySelector('.goal').textContent")


@needs_chromium
def test_the_run_page_lists_sortable_episodes_linking_to_their_pages(run_page, browser):
    rows = [json.loads(x) for x in (run_page.parents[2] / "results.jsonl").read_text().splitlines()]
    browser.open(run_page.as_uri())
    _not_blank(browser.screenshot())
    table = "document.querySelector('table.sortable')"
    assert browser.eval(f"{table}.tBodies[0].rows.length") == len(rows) == 2
    assert browser.eval("document.querySelectorAll('svg').length") == 3
    assert browser.eval("document.querySelectorAll('section.card h2').length") >= 5
    column = f"[...{table}.tBodies[0].rows].map(r => r.cells[6].dataset.sort)"
    browser.eval(f"{table}.tHead.rows[0].cells[6].click()")
    ascending = [float(v) for v in browser.eval(column)]
    browser.eval(f"{table}.tHead.rows[0].cells[6].click()")
    assert ascending == sorted(ascending) and browser.eval(column)[0] == str(max(ascending))
    hrefs = browser.eval(f"[...{table}.querySelectorAll('a')].map(a => a.href)")
    assert len(hrefs) == 2
    for href in hrefs:
        browser.open(href)
        assert browser.eval("document.querySelectorAll('section.decision').length") == 3
        assert browser.eval("document.querySelector('header a').href") == run_page.as_uri()


def test_pages_link_only_files_beside_them(episode_page, run_page):
    pages = [episode_page, run_page, *run_page.parent.glob("episodes/**/index.html")]
    assert len(pages) == 4
    for page in pages:
        links = _links(page)
        assert links
        for link in links:
            assert not re.match(r"^[a-z]+:|^//", link), f"{page}: {link} is not a relative link"
            if not link.startswith("#"):
                assert (page.parent / link).is_file(), f"{page}: {link} is missing"
        assert not re.search(r"https?://", page.read_text(encoding="utf-8"))


def test_the_views_and_frames_of_each_decision_are_found_in_the_records(episode_folder):
    episode = load_episode(episode_folder)
    frames = sorted(episode_folder.glob("records/f*.jpg"))
    observed = [d for d in episode.decisions if "pose" in d.step]
    assert observed and all(len(d.obs_ids) == 4 for d in observed)
    assert sum(len(d.frame_ids) for d in episode.decisions) == len(frames)
    moved = [d for d in episode.decisions if d.frame_ids]
    assert moved and all(len(d.frame_ids) == d.outcome["actions"] // 2 for d in moved)
    assert all(len(d.path) == d.outcome["actions"] for d in moved)


def test_a_trace_without_record_ids_falls_back_to_inferring_them(episode_folder, tmp_path):
    """Traces written before `obs_ids`, `frame_ids` and `path`: the views and the stored
    moves' frames are found from the numbering (the last move's frames were never stored)."""
    episode = load_episode(episode_folder)
    old = tmp_path / "old"
    shutil.copytree(episode_folder, old)
    last = set(episode.decisions[-1].frame_ids)
    index = old / "records" / "records.jsonl"
    lines = [x for x in index.read_text().splitlines() if json.loads(x)["id"] not in last]
    index.write_text("".join(f"{x}\n" for x in lines))
    drop = {"obs_ids", "frame_ids", "path"}
    steps = [json.loads(json.dumps(s), object_hook=lambda d: {k: v for k, v in d.items()
                                                               if k not in drop})
             for s in read_trace(episode_folder)]  # fmt: skip
    del steps[0]["goal"]  # the goal then comes from the initial task state
    (old / "trace.jsonl").write_text("".join(json.dumps(s) + "\n" for s in steps))
    inferred = load_episode(old)
    assert [d.obs_ids for d in inferred.decisions] == [d.obs_ids for d in episode.decisions]
    assert [d.frame_ids for d in inferred.decisions[:-1]] == [
        d.frame_ids for d in episode.decisions[:-1]
    ]
    assert inferred.goal == episode.goal and write_episode_site(old).is_file()


def test_the_video_holds_every_decision_and_move_frame(episode_page, episode_folder):
    capture = cv2.VideoCapture(str(episode_page.parent / "episode.mp4"))
    count = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
    ok, frame = capture.read()
    capture.release()
    episode = load_episode(episode_folder)
    moves = sum(len(d.frame_ids) for d in episode.decisions)
    assert ok and frame.shape == (480, 1280, 3) and frame.std() > 10
    assert count == FPS * len(episode.decisions) + moves


def test_navprobe_report_html_writes_an_episode_site_and_prints_its_path(episode_folder, tmp_path):
    res = CliRunner().invoke(app, ["report", str(episode_folder), "--html", "--out",
                                   str(tmp_path)])  # fmt: skip
    assert res.exit_code == 0, res.output
    page = tmp_path / "site" / "index.html"
    assert res.output.strip() == str(page) and page.is_file()
    res = CliRunner().invoke(app, ["report", str(episode_folder), "--video"])
    assert res.exit_code == 2 and "--video needs --html" in res.output


def test_a_retried_episode_has_one_row_its_last_attempt(run_page, tmp_path):
    folder = run_page.parents[2]
    rows = [json.loads(x) for x in (folder / "results.jsonl").read_text().splitlines()]
    copy = tmp_path / "eval"
    shutil.copytree(folder, copy, ignore=shutil.ignore_patterns("report"))
    retried = {**rows[0], "status": "error", "error": "a later attempt failed"}
    with (copy / "results.jsonl").open("a") as f:
        f.write(json.dumps(retried) + "\n")
    seen: list[tuple[int, int]] = []
    report = build_report(copy, RuleLabeller())
    page = write_run_site(report, on_page=lambda k, n: seen.append((k, n)))
    body = page.read_text().split("<tbody>", 1)[1].split("</tbody>", 1)[0]  # the episodes
    assert body.count("<tr") == len(rows) == 2
    assert ">error<" in body and seen == [(1, 2), (2, 2)]
