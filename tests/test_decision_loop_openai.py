"""The decision of DECISION_LOOP.md section 1 on the OpenAI path: the real OpenAI
reasoner and backend over HTTP to a local model server (tests/fake_model.py) whose
replies are scripted per role and per call so that each branch is taken. Each test
reads what the server received (request bodies) and what the agent recorded (trace).

Every role answers validly by default (`fake_model.model_answer`: explore, retrieve n0
when allowed, "done" in a terminal check, the first label shown); a script replaces
one role's replies where a branch must be forced."""

from __future__ import annotations

import itertools
import re

import pytest

from fake_model import REJECTED, ModelServer, Turn
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.observation import DIRECTIONS
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory.evidence_records import ground_distance
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.reasoning.roles import ROLES
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)
TERMINAL = "Terminal check: yes"
STOPPING = "next to the tv monitor, facing it"


@pytest.fixture(autouse=True)
def _key(monkeypatch):
    monkeypatch.setenv("NAVPROBE_API_KEY", "test-key")


def _play(server: ModelServer, tmp_path, kind="objectnav", seed=3, env=None, **cfg):
    """One built-in episode with the OpenAI reasoner on `server`: its metrics and the
    trace's decisions."""
    role = RoleConfig(model="fake-model", max_tokens=800, timeout_s=20)
    config = BackendConfig(roles=dict.fromkeys(ROLES, role), base_url=server.base_url,
                           structured="json_schema", backoff_base_s=0.0)  # fmt: skip
    reasoner = OpenAIReasoner(OpenAIBackend(config, sleep=lambda s: None))
    agent = NavProbeAgent(reasoner, AgentConfig(**{"max_decisions": 3, **cfg}),
                          lambda c: SensorDetector(c, seed=1))  # fmt: skip
    episode = next(iter_episodes(kind, 1, seed))
    try:
        metrics = run_one(env or BuiltinEnv(camera=CAM), episode, agent, tmp_path, {})
    finally:
        reasoner.close()
    return metrics, [s for s in read_trace(tmp_path) if s["decision"] >= 0]


def _stop_at(decision: int, approach: str = "the open floor in the front view"):
    """A skill policy that stops (with `approach`) at `decision`, else explores."""

    def script(t: Turn):
        if t.decision == decision:
            return {"action": {"type": "Stop", "approach": approach,
                               "stop_objective": STOPPING,
                               "reason": "the target is in the front view"}}  # fmt: skip
        return None

    return script


def _images(t: Turn) -> list[str]:
    """The image data URLs of a request's user message, in order."""
    content = t.body["messages"][1]["content"]
    return [p["image_url"]["url"] for p in content if p.get("type") == "image_url"]


def _captions(t: Turn) -> list[str]:
    return re.findall(r"^image \d+: (.+)$", t.text, flags=re.M)


def _working_memory(t: Turn) -> str:
    """The working memory the request shows for its latest round."""
    return t.latest.split("Working memory of this decision:\n", 1)[1]


def _labels(t: Turn) -> dict[int, list[str]]:
    """A grounder request's candidates: label -> the views it is seen in."""
    out = {}
    for label, views in re.findall(r"^(\d+): ([a-zBEV ,]+);", t.text, flags=re.M):
        out[int(label)] = [] if views == "BEV only" else views.split(", ")
    return out


# -- 1. Stop: the terminal check at the next decision -----------------------------------------
def test_a_stop_is_judged_at_the_next_decision_on_the_views_after_the_approach(tmp_path):
    with ModelServer(stop_at=99, roles={"skill_policy": _stop_at(1)}) as server:
        metrics, steps = _play(server, tmp_path)
    before, after = steps[1], steps[2]
    assert before["action"]["type"] == "Stop" and metrics["ended_by"] == "stop", metrics
    grounder = [t for t in server.of("grounder") if '"type":"Stop"' in t.text]
    assert len(grounder) == 1 and "; stop\n" in grounder[0].text  # on stop candidates
    outcome = before["action"]["outcome"]
    assert outcome["reached"] and outcome["terminal_check"] == "next decision"

    check = after["terminal_check"]  # the next decision, at a new place at the endpoint
    assert check["node"] == after["node"] != before["node"]
    assert ground_distance(after["pose"]["position"], outcome["path"][-1][:3]) < 0.01
    assert set(check["obs_ids"]).isdisjoint(before["obs_ids"])
    assert check["frame_ids"] and set(check["frame_ids"]) <= set(outcome["frame_ids"])
    assert check["objective"] == STOPPING
    assert check["plan"] == ("Stop, approach 'the open floor in the front view': the target "
                             "is in the front view")  # fmt: skip

    asked = [t for t in server.of("executive") if TERMINAL in t.latest]
    assert asked and {t.decision for t in asked} == {2}  # not in the decision that stopped
    first = asked[0]
    assert (f"the stop objective is '{STOPPING}'; the preceding action's plan: "
            f"{check['plan']}") in first.latest  # fmt: skip
    assert "Retrieval allowed: yes" in first.latest
    captions = _captions(first)
    assert captions[:4] == [f"current view {after['node']} {d}" for d in DIRECTIONS]
    frames = [c for c in captions if c.startswith("approach move frame")]
    assert len(frames) == len(check["frame_ids"]) and len(_images(first)) == len(captions)
    assert check["terminal"] == "done" and after["action"]["type"] == "STOP"
    assert steps[-1] is after  # "done" ended the episode


def test_a_failed_approach_is_a_failed_move_not_checked_as_an_arrival(tmp_path):
    with ModelServer(stop_at=99, roles={"skill_policy": _stop_at(1)}) as server:
        metrics, steps = _play(server, tmp_path, move_max_actions=1)
    before, after = steps[1], steps[2]
    outcome = before["action"]["outcome"]
    assert before["action"]["type"] == "Stop" and not outcome["reached"]  # 1 action: short
    assert outcome["terminal_check"] == "none: the approach failed"
    assert "terminal_check" not in after and not any(
        TERMINAL in t.latest for t in server.of("executive")
    )
    said = [e["text"] for e in after["working_memory"] if e["kind"] == "previous_move"]
    assert (
        said
        and said[0].startswith(
            "the last move (Stop approaching 'the open floor in the front view') did not reach"
        )
        and said[0].endswith("the stop was not checked")
    )
    assert metrics["ended_by"] != "stop"


def test_a_terminal_continue_brings_its_missing_constraints_to_the_skill_policy(tmp_path):
    missing = ["the tv monitor is not within 1 m", "the screen is not facing the robot"]

    def executive(t: Turn):
        if TERMINAL in t.latest:
            return {**t.answer, "terminal": "continue", "missing_constraints": missing,
                    "retrieval": None}  # fmt: skip
        return None

    roles = {"skill_policy": _stop_at(1), "executive": executive}
    with ModelServer(stop_at=99, roles=roles) as server:
        metrics, steps = _play(server, tmp_path)
    check = steps[2]["terminal_check"]
    assert check["terminal"] == "continue" and check["missing_constraints"] == missing
    assert metrics["ended_by"] != "stop" and steps[2]["action"]["type"] == "GoToWaypoint"
    said = "missing: " + "; ".join(missing)
    skill = [t for t in server.of("skill_policy") if t.decision == 2]
    assert len(skill) == 1 and said in _working_memory(skill[0])
    rounds = [t for t in server.of("executive") if t.decision == 2 and TERMINAL not in t.latest]
    assert rounds and all(said in _working_memory(t) for t in rounds)
    assert not any(said in t.text for t in server.turns if t.decision in (0, 1))


# -- 2. "No candidate fits": grounding feedback ---------------------------------------------
def _none_fits(up_to: int):
    """A grounder that finds no fitting label in its first `up_to` requests."""

    def script(t: Turn):
        if t.k > up_to:
            return None
        return {"reason": f"no doorway lies on the left (grounder call {t.k})", "view": None,
                "label": None}  # fmt: skip

    return script


def test_no_candidate_fits_goes_to_the_executive_at_once_and_the_policy_chooses_again(tmp_path):
    with ModelServer(stop_at=99, roles={"grounder": _none_fits(1)}) as server:
        metrics, steps = _play(server, tmp_path, max_decisions=1)
    feedback = "no waypoint fits: no doorway lies on the left (grounder call 1)"
    order = [t.role for t in server.turns if t.role in ("executive", "skill_policy", "grounder")]
    assert order == ["executive", "skill_policy", "grounder", "executive", "skill_policy",
                     "grounder"]  # fmt: skip
    reassess, again = server.of("executive")[1], server.of("skill_policy")[1]
    assert feedback in _working_memory(reassess) and feedback in _working_memory(again)
    assert feedback not in server.of("executive")[0].text
    assert feedback in _working_memory(server.of("grounder")[1])
    step = steps[0]
    assert step["preparations"] == 1 and len(step["skills"]) == 2
    assert step["grounding"][0] == {"failure": feedback}
    assert "label" in step["action"]["outcome"] and metrics["ended_by"] != "grounding failure"


def test_two_failed_preparations_end_the_episode_with_both_feedbacks(tmp_path):
    with ModelServer(stop_at=99, roles={"grounder": _none_fits(99)}) as server:
        metrics, steps = _play(server, tmp_path, max_decisions=3)
    assert metrics["ended_by"] == "grounding failure" and metrics["decisions"] == 1
    assert "(grounder call 1)" in metrics["error"] and "(grounder call 2)" in metrics["error"]
    assert len(server.of("grounder")) == 2 and len(server.of("skill_policy")) == 2
    assert "(grounder call 1)" in _working_memory(server.of("executive")[1])
    assert steps[0]["preparations"] == 2 and "label" not in steps[0]["action"]["outcome"]


def test_one_retrieval_budget_per_decision_and_the_ekm_once_at_its_end(tmp_path):
    def grounder(t: Turn):  # decision 0 grounds once; decision 1's first finds nothing
        if t.k == 2:
            return {"reason": "nothing on the left", "view": None, "label": None}
        return None

    with ModelServer(stop_at=99, roles={"grounder": grounder}) as server:
        _, steps = _play(server, tmp_path, max_decisions=2)
    turns = server.turns
    start = next(i for i, t in enumerate(turns) if t.decision == 1)
    rest = turns[start:]
    runs = [t for t in rest if t.role == "executive" and t.decision == 1]
    used = [int(re.search(r"Retrieval workspace: (\d+) of 6 rounds used", t.latest)[1])
            for t in runs]  # fmt: skip
    assert used == [0, 1, 1, 2]  # retrieve, conclude; the reassessment goes on from 1
    assert re.search(r"Round (\d+)", runs[2].latest)[1] == "2"  # calls counted on
    assert "round 1: query: what was at n0?" in runs[2].text  # the first run's round, kept
    ekm = [i for i, t in enumerate(rest) if t.role == "ekm"]
    last = max(i for i, t in enumerate(rest) if t.role in ("skill_policy", "grounder"))
    assert len(ekm) == 1 and ekm[0] > last  # once, after the decision's last choice
    consolidation = rest[ekm[0]]
    assert "round 1: query:" in consolidation.text and "round 2: query:" in consolidation.text
    assert "image_url" not in str(consolidation.body) and "records:" not in consolidation.text
    assert steps[1]["preparations"] == 1 and len(steps[1]["retrieval_rounds"]) == 2


# -- 3. Backtrack: a switch of the planning viewpoint --------------------------------------
class _Backtracking:
    """Skill and grounder scripts: at decision 2 the policy switches to the first anchor
    listed; every skill and grounder request records where the robot really is then
    (the simulator's pose while the client waits for the reply)."""

    def __init__(self, env: BuiltinEnv):
        self.env, self.seen = env, []

    def skill(self, t: Turn):
        self.seen.append((t, tuple(self.env.sim.pose.position)))
        anchors = re.search(r"^Backtrack anchors: (n\d+)", t.text, flags=re.M)
        if t.decision == 2 and "Planning from: the current place" in t.text and anchors:
            return {"action": {"type": "Backtrack", "anchor_node_id": anchors.group(1),
                               "reason": "plan from the first place"}}  # fmt: skip
        return None

    def grounder(self, t: Turn):
        self.seen.append((t, tuple(self.env.sim.pose.position)))

    def pose_at(self, turn: Turn):
        return next(pose for t, pose in self.seen if t is turn)


@pytest.fixture(scope="module")
def backtracked(tmp_path_factory):
    """A VLN episode whose policy backtracks at decision 2: the server, the trace's
    decisions and the scripts (with the robot's poses)."""
    env = BuiltinEnv(camera=CAM)
    script = _Backtracking(env)
    roles = {"skill_policy": script.skill, "grounder": script.grounder}
    with pytest.MonkeyPatch.context() as mp, ModelServer(stop_at=99, roles=roles) as server:
        mp.setenv("NAVPROBE_API_KEY", "test-key")
        _, steps = _play(server, tmp_path_factory.mktemp("backtrack"), "vln", 4, env)
    return server, steps, script


def test_a_backtrack_switches_the_viewpoint_and_the_robot_moves_only_after(backtracked):
    server, steps, script = backtracked
    step = steps[2]
    assert step["backtracks"] == ["n0"]
    assert [k["place"] for k in step["skills"]] == [step["node"], "n0"]
    first = next(t for t in server.of("skill_policy") if t.decision == 2)
    after = server.turns[server.turns.index(first) + 1 :]
    k = next(i for i, t in enumerate(after) if t.role != "executive")
    reassess, (stored, grounder) = after[:k], after[k : k + 2]  # nothing else in between
    assert reassess and {t.decision for t in reassess} == {2}  # the executive first
    assert " at n0 (its stored views; the robot is not here)" in reassess[0].text
    assert _captions(reassess[0])[:4] == [f"stored view n0 {d}" for d in DIRECTIONS]
    assert "planning viewpoint switched to n0" in _working_memory(reassess[0])
    assert (stored.role, stored.decision, grounder.role) == ("skill_policy", 2, "grounder")
    assert reassess[-1].answer["assessment"] in stored.text  # the reassessment, passed on
    assert ("Planning from: the stored views of n0, switched to by Backtrack; the robot has "
            "not moved") in stored.text  # fmt: skip
    assert _captions(stored)[:4] == [f"stored view n0 {d}" for d in DIRECTIONS]
    assert f"the robot has not moved (it is at {step['node']})" in _working_memory(stored)
    visited = re.search(r"^Visited places: (.+)$", stored.text, flags=re.M).group(1)
    assert "n0 (floor 0, current)" not in visited, visited  # the robot is not at n0
    assert "n0 (floor 0, planning viewpoint, the robot is not here)" in visited
    assert "Decision 2, at n0 (its stored views; the robot is not here)" in stored.text

    here = step["pose"]["position"]  # the robot stays where it is until the move
    for turn in (first, stored, grounder):
        assert ground_distance(script.pose_at(turn), here) < 0.01
    outcome = step["action"]["outcome"]
    assert ground_distance(outcome["path"][0][:3], here) < 0.3  # the move starts there
    assert ground_distance(outcome["path"][-1][:3], here) > 0.3  # and then it moved


def test_after_a_backtrack_the_grounder_is_told_the_views_are_stored(backtracked):
    server, steps, _ = backtracked
    first = next(t for t in server.of("skill_policy") if t.decision == 2)
    grounder = next(t for t in server.turns[server.turns.index(first) :] if t.role == "grounder")
    assert steps[2]["backtracks"] == ["n0"]
    n0 = re.search(r"^Decision 0, at n0, floor 0, (\(x, z\) \S+ \S+) m",
                   server.of("executive")[0].text, flags=re.M).group(1)  # fmt: skip
    robot = re.search(r"^Robot at (.+)$", grounder.text, flags=re.M).group(1)
    assert not robot.startswith(n0)  # the robot is not at n0
    assert not any(c.startswith("current view") for c in _captions(grounder))
    assert "the views are the stored views of n0" in robot


# -- 4. "done" while subgoals are active ----------------------------------------------------
def test_done_with_active_subgoals_is_refused_and_corrected_in_the_call(tmp_path):
    def executive(t: Turn):  # a terminal "done" that leaves the agenda as it is
        if TERMINAL in t.latest and not t.repair:
            return {**t.answer, "task_ops": [], "retrieval": None, "terminal": "done"}
        return None

    with ModelServer(stop_at=1, roles={"executive": executive}) as server:
        metrics, steps = _play(server, tmp_path, kind="vln", seed=4)
    asked = [t for t in server.of("executive") if TERMINAL in t.latest]
    assert len(asked) >= 2, "the terminal 'done' was accepted"
    refused, corrected = asked[:2]
    active = re.findall(r"(sg\d+) \[active", refused.latest)
    assert active and not refused.repair and corrected.repair
    feedback = corrected.body["messages"][-1]["content"]
    assert feedback.startswith(REJECTED)
    assert (f"terminal 'done' is refused while subgoals remain active ({', '.join(active)})"
            in feedback)  # fmt: skip
    step = next(s for s in steps if "terminal_check" in s)
    calls = [c for c in step["model_calls"] if c["role"] == "executive"]
    assert calls[0]["error_kind"] == "check" and calls[1]["attempt"] == 2
    assert step["terminal_check"]["terminal"] == "done" and metrics["ended_by"] == "stop"
    assert step["task_state"]["agenda"] == [] and metrics["error"] is None


# -- 5. A label that does not agree with the stated view ------------------------------------
def test_a_label_outside_the_view_named_is_refused_and_corrected(tmp_path):
    picked = {}

    def grounder(t: Turn):
        if t.k > 2:
            return None
        if not t.repair:  # a label seen in some views, said to be in another one
            label, views = next((lab, v) for lab, v in _labels(t).items() if v)
            wrong = next(d for d in DIRECTIONS if d not in views)
            picked.update(label=label, views=views, wrong=wrong)
            return {"reason": "the doorway", "view": wrong, "label": label}
        return {"reason": "the doorway", "view": picked["views"][0], "label": picked["label"]}

    with ModelServer(stop_at=99, roles={"grounder": grounder}) as server:
        metrics, steps = _play(server, tmp_path, max_decisions=1)
    label, views, wrong = picked["label"], picked["views"], picked["wrong"]
    assert len(server.of("grounder")) == 2, "the label was not refused, or not corrected"
    refused, corrected = server.of("grounder")
    assert not refused.repair and corrected.repair
    feedback = corrected.body["messages"][-1]["content"]
    assert (f"label {label} is not in the {wrong} view (it is seen in: {', '.join(views)})"
            in feedback)  # fmt: skip
    step = steps[0]
    calls = [c for c in step["model_calls"] if c["role"] == "grounder"]
    assert [(c["attempt"], c["error_kind"]) for c in calls] == [(1, "check"), (2, None)]
    assert step["grounding"] == [{"label": label, "view": views[0],
                                  "reason": "the doorway"}]  # fmt: skip
    assert step["action"]["outcome"]["label"] == label and metrics["error"] is None


def test_every_image_follows_the_caption_that_names_it(tmp_path):
    with ModelServer() as server:
        _play(server, tmp_path, kind="vln", seed=4)
    parts = [t for t in server.turns if isinstance(t.body["messages"][1]["content"], list)]
    with_images = [t for t in parts if _images(t)]
    assert {t.role for t in with_images} >= {"place_memory", "executive", "skill_policy",
                                             "grounder"}  # fmt: skip
    for t in with_images:
        for message in t.body["messages"]:
            if isinstance(message["content"], list):
                _check_captions(t.role, message["content"])


def _check_captions(role: str, content: list[dict]) -> None:
    """Each text section that says "N images follow this text" is followed by N images,
    each right after its caption "image k: ..." (k from 1 in each section)."""
    k = expected = 0
    for before, part in itertools.pairwise([{"type": "text", "text": ""}, *content]):
        if part.get("type") == "text" and not re.match(r"image \d+: ", part["text"]):
            assert k == expected, (role, k, expected)
            found = re.search(r"(\d+) images follow this text", part["text"])
            k, expected = 0, int(found[1]) if found else 0
        elif part.get("type") == "image_url":
            k += 1
            assert before.get("type") == "text", role
            assert re.fullmatch(rf"image {k}: .+", before["text"]), (role, before)
    assert k == expected, (role, k, expected)
