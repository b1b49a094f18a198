"""VerticalMove over stairs (DECISION_LOOP.md section 1 item 8), through the real agent
on built-in two-floor episodes: its candidates lie on the detected stairs, the climb
changes floor and the next place is a node on the new floor with a stairs edge; a climb
that fails is reported in the next decision's working memory. The scripted reasoner
plays, with the skill policy's reply replaced to force the branch, and the OpenAI
reasoner plays once against the local model server. The tests read the house's stairs
(privileged) only to check what the agent did."""

from __future__ import annotations

import functools
import re

import numpy as np
import pytest

from fake_model import ModelServer, Turn
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.agent.stairs import StairMove, climb
from navprobe.agent.state import EpisodeMemory
from navprobe.core.camera import CameraConfig
from navprobe.core.geometry import Pose
from navprobe.core.observation import MoveOutcome
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.openai_reasoner import OpenAIReasoner
from navprobe.reasoning.roles import ROLES, SkillReply, VerticalMove
from navprobe.sim.episodes import iter_episodes
from navprobe.sim.house import generate_house
from navprobe.viz.html.site import write_episode_site
from test_decision_loop import Forcing

CAM = CameraConfig(width=320, height=180)
EPISODE = "45"  # builtin:objectnav:50:100, starts upstairs with the stairwell in view


@functools.cache
def _episode():
    return next(e for e in iter_episodes("objectnav", 50, 100) if e.episode_id == EPISODE)


def _stairs_rect(episode):
    seed = int(re.search(r"_s(\d+)_", episode.scene_id)[1])
    return generate_house(seed, two_floor_share=0.3).plan.stairs.rect


def _down_when_stairs(decisions: set[int]):
    def script(ctx):
        if ctx.decision not in decisions or not ctx.stairs_visible:
            return None
        move = VerticalMove(type="VerticalMove", direction="down", target="the stairs",
                            reason="the target is downstairs")  # fmt: skip
        return SkillReply(action=move)

    return script


MEMORIES: list[EpisodeMemory] = []


@pytest.fixture(autouse=True)
def _keep_memory(monkeypatch):
    """Keep each episode's memory (its graph) for the test to read."""
    MEMORIES.clear()
    create = EpisodeMemory.create

    def keep(*args, **kw):
        MEMORIES.append(create(*args, **kw))
        return MEMORIES[-1]

    monkeypatch.setattr(EpisodeMemory, "create", keep)


def _play(reasoner, tmp_path, env=None, **cfg):
    agent = NavProbeAgent(reasoner, AgentConfig(**{"max_decisions": 2, **cfg}),
                          lambda c: SensorDetector(c, seed=1))  # fmt: skip
    metrics = run_one(env or BuiltinEnv(camera=CAM), _episode(), agent, tmp_path, {})
    return metrics, [s for s in read_trace(tmp_path) if s["decision"] >= 0]


def _edges() -> set[tuple[str, str, str]]:
    return {(e.source, e.target, e.relation) for e in MEMORIES[-1].graph.edges.values()}


def test_a_vertical_move_changes_floor_with_a_node_there_and_a_stairs_edge(tmp_path):
    _, steps = _play(Forcing("skill_policy", _down_when_stairs({0})), tmp_path)
    first, second = steps[0], steps[1]
    assert first["action"]["type"] == "VerticalMove"
    move = first["stair_move"]
    assert move["outcome"] == "climbed" and move["end_height"] < move["start_height"] - 2.0
    assert second["pose"]["position"][1] == pytest.approx(move["end_height"], abs=0.05)
    assert second["floor"] != first["floor"] and second["node"] != first["node"]
    stairs = [e for e in second["working_memory"] if e["kind"] == "stairs"]
    assert stairs and stairs[0]["data"]["changed"] and "reached a new floor" in stairs[0]["text"]
    path = first["action"]["outcome"]["path"]
    assert path[-1][1] == pytest.approx(move["end_height"], abs=0.01)  # approach + climb
    edges = _edges()
    assert (first["node"], second["node"], "stairs_down") in edges
    page = write_episode_site(tmp_path).read_text()
    assert "stair move" in page and "stair moves: climbed" in page


def test_vertical_move_candidates_lie_on_the_stairs(tmp_path):
    _, steps = _play(Forcing("skill_policy", _down_when_stairs({0})), tmp_path, max_decisions=1)
    step = steps[0]
    assert step["stair_candidates"] >= 1
    rect = _stairs_rect(_episode())
    near = [_within(rect, c["position"], 1.5) for c in step["candidates_vertical"]]
    assert all(near), step["candidates_vertical"]  # the flight, or the floor at its end
    assert any(_within(rect, c["position"], 0.3) for c in step["candidates_vertical"])
    assert not all(_within(rect, c["position"], 1.5) for c in step["candidates"])


def _within(rect, p, margin: float) -> bool:
    """World point p (x, y, z) within `margin` metres of a house rectangle."""
    return (
        rect.x0 - margin <= p[0] <= rect.x1 + margin
        and rect.z0 - margin <= p[2] <= rect.z1 + margin
    )


class NoStairsEnv(BuiltinEnv):
    """The built-in world, but every move stays on its floor (a flight that cannot be
    climbed): targets off the start floor are replaced by the agent's own point."""

    def move_to(self, point, max_actions):
        pose = self._live().pose
        if abs(point[1] - pose.position[1]) > 0.02:
            point = pose.position
        return super().move_to(point, max_actions)


def test_a_climb_that_fails_is_reported_to_the_next_decision(tmp_path):
    reasoner = Forcing("skill_policy", _down_when_stairs({0}))
    _, steps = _play(reasoner, tmp_path, env=NoStairsEnv(camera=CAM))
    move = steps[0]["stair_move"]
    assert move["outcome"] in ("not on stairs", "blocked", "no floor change")
    assert steps[1]["floor"] == steps[0]["floor"]
    entry = next(e for e in steps[1]["working_memory"] if e["kind"] == "stairs")
    assert not entry["data"]["changed"] and "failed: " + move["outcome"] in entry["text"]
    seen = [c for c in reasoner.seen if c.decision == 1]
    assert seen and "VerticalMove down failed" in seen[0].working_memory.text()


def _walker(heights: list[float]):
    """A fake environment move: each call walks 0.5 m along +x to the next height."""
    state = {"x": 0.0, "k": 0}

    def walk(target, max_actions):
        state["x"] += 0.5
        y = heights[min(state["k"], len(heights) - 1)]
        state["k"] += 1
        return MoveOutcome([Pose((state["x"], y, 0.0), 0.0)], [], 3, True)

    return walk


@pytest.mark.parametrize(
    ("heights", "outcome"),
    [
        ([0.4, 0.8, 1.2, 1.6, 2.0, 2.4, 2.8, 2.8], "climbed"),
        ([0.0, 0.0, 0.0], "not on stairs"),
        ([0.4, 0.8, 0.8, 0.8], "no floor change"),
    ],
)
def test_the_climb_ends_when_the_base_height_stops_changing(heights, outcome):
    move = climb(_walker(heights), StairMove("up", 0, 0.0), np.zeros(3), None,
                 np.array([1.0, 0.0]), AgentConfig())  # fmt: skip
    assert move.outcome == outcome
    assert move.end_y == pytest.approx(heights[move.moves - 1])


def test_the_climb_is_bounded_by_its_action_budget():
    cfg = AgentConfig(stair_max_actions=7)
    move = climb(_walker([0.3 * k for k in range(1, 30)]), StairMove("up", 0, 0.0),
                 np.zeros(3), None, np.array([1.0, 0.0]), cfg)  # fmt: skip
    assert move.outcome == "budget" and move.actions <= 9


@pytest.fixture
def _key(monkeypatch):
    monkeypatch.setenv("NAVPROBE_API_KEY", "test-key")


def test_the_openai_reasoner_takes_the_stairs_its_categories_omitted(tmp_path, _key):
    def categories(t: Turn):  # a model asked for the target's neighbours lists no stairs
        return {"categories": ["bed", "nightstand"]}

    def skill(t: Turn):
        if t.decision == 0 and "Stairs visible: yes" in t.text:
            down = {"type": "VerticalMove", "direction": "down", "target": "the stairs",
                    "reason": "the target is downstairs"}  # fmt: skip
            return {"action": down}
        return None

    roles = {"landmark_categories": categories, "skill_policy": skill}
    with ModelServer(stop_at=99, roles=roles) as server:
        role = RoleConfig(model="fake-model", max_tokens=800, timeout_s=20)
        config = BackendConfig(roles=dict.fromkeys(ROLES, role), base_url=server.base_url,
                               structured="json_schema", backoff_base_s=0.0)  # fmt: skip
        reasoner = OpenAIReasoner(OpenAIBackend(config, sleep=lambda s: None))
        try:
            _, steps = _play(reasoner, tmp_path)
        finally:
            reasoner.close()
        grounding = [t for t in server.of("grounder") if t.decision in (0, None)]
    initial = read_trace(tmp_path)[0]
    assert initial["landmark_categories"] == ["bed", "nightstand"]
    assert initial["detected_categories"] == ["bed", "nightstand", "stairs"]
    assert "stairs" in steps[0]["detections"]  # the agent detects them for its own skill
    assert steps[0]["action"]["type"] == "VerticalMove"
    assert steps[0]["stair_move"]["outcome"] == "climbed"
    assert steps[1]["floor"] != steps[0]["floor"]
    assert grounding and "VerticalMove" in grounding[0].text
    assert (steps[0]["node"], steps[1]["node"], "stairs_down") in _edges()
