"""The decision as the authors run it (DECISION_LOOP.md section 1), through the real
agent on built-in episodes: the terminal check opens the next decision on the views
taken after the approach; "no waypoint fits" goes back to the executive and the skill
policy chooses again; a Backtrack switches the planning viewpoint without moving the
robot; "done" is refused while subgoals are active. The scripted reasoner plays, with
one role's reply replaced where a branch must be forced."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from navprobe.agent.config import AgentConfig
from navprobe.agent.executive import make_check
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.memory.evidence_records import ground_distance
from navprobe.memory.task_state import TaskState
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.local import respond
from navprobe.reasoning.roles import Backtrack, ExecutiveReply, GrounderReply, SkillReply
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)


class Forcing(ScriptedReasoner):
    """The scripted reasoner, with `role`'s replies replaced while `replace(ctx)` returns
    one (None: the scripted reply)."""

    def __init__(self, role: str, replace: Callable):
        super().__init__()
        self.role, self.replace, self.seen = role, replace, []

    def skill_policy(self, ctx, check):
        return self._maybe("skill_policy", ctx, check, super().skill_policy)

    def grounder(self, ctx, check):
        return self._maybe("grounder", ctx, check, super().grounder)

    def executive(self, ctx, check):
        self.seen.append(ctx)
        return self._maybe("executive", ctx, check, super().executive)

    def _maybe(self, role, ctx, check, scripted):
        reply = self.replace(ctx) if role == self.role else None
        return scripted(ctx, check) if reply is None else respond(role, lambda: reply, check)


def _play(reasoner, tmp_path, kind="objectnav", seed=3, **cfg):
    episode = next(iter_episodes(kind, 1, seed))
    agent = NavProbeAgent(reasoner, AgentConfig(**{"max_decisions": 12, **cfg}),
                          lambda c: SensorDetector(c, seed=1))  # fmt: skip
    metrics = run_one(BuiltinEnv(camera=CAM), episode, agent, tmp_path, {})
    return metrics, [s for s in read_trace(tmp_path) if s["decision"] >= 0]


def test_the_terminal_check_judges_the_views_taken_after_the_approach(tmp_path):
    metrics, steps = _play(ScriptedReasoner(), tmp_path)
    checks = [(i, s) for i, s in enumerate(steps) if "terminal_check" in s]
    assert checks and metrics["ended_by"] == "stop", metrics
    for i, s in checks:
        before = steps[i - 1]
        assert before["action"]["type"] == "Stop"
        check = s["terminal_check"]
        if before["action"]["outcome"].get("approach") == "stay":
            assert s.get("reused_place") and check["node"] == before["node"]
            continue
        path = before["action"]["outcome"]["path"]
        assert check["node"] == s["node"] != before["node"]  # a new place at the endpoint
        assert ground_distance(s["pose"]["position"], path[-1][:3]) < 0.01
        assert set(check["obs_ids"]).isdisjoint(before["obs_ids"])
        assert set(check["frame_ids"]) <= set(before["action"]["outcome"]["frame_ids"])
    assert steps[-1]["action"]["type"] == "STOP"


def test_no_waypoint_fits_goes_back_to_the_executive_and_the_policy_chooses_again(tmp_path):
    refused = []

    def none_fits_once(ctx):  # the first grounding only
        if refused:
            return None
        refused.append(ctx.action)
        return GrounderReply(
            reason="no candidate lies where the action wants to go", view=None, label=None
        )

    reasoner = Forcing("grounder", none_fits_once)
    metrics, steps = _play(reasoner, tmp_path)
    step = next(s for s in steps if s.get("preparations"))
    kinds = [e["kind"] for e in step["working_memory"]]
    at = kinds.index("grounding")
    assert "assessment" in kinds[at:] and "skill" in kinds[at:]  # reassessed, chose again
    assert len(step["skills"]) == 2 and "label" in step["action"]["outcome"]
    fed = [c for c in reasoner.seen if c.working_memory.of("grounding")]
    assert fed and "no candidate lies where" in fed[0].working_memory.text()
    assert metrics["ended_by"] != "grounding failure"


def test_two_failed_preparations_end_the_episode_with_both_feedbacks(tmp_path):
    reasoner = Forcing(
        "grounder", lambda ctx: GrounderReply(reason="blocked", view=None, label=None)
    )
    metrics, steps = _play(reasoner, tmp_path, max_preparations=2)
    assert metrics["ended_by"] == "grounding failure" and metrics["error"].count("blocked") == 2
    assert steps[-1]["preparations"] == 2 and len(steps[-1]["skills"]) == 2


def test_a_backtrack_switches_the_viewpoint_and_the_robot_moves_from_where_it_is(tmp_path):
    def back_once(ctx):
        if ctx.decision == 2 and not ctx.stored and ctx.anchors:
            return SkillReply(action=Backtrack(type="Backtrack", anchor_node_id=ctx.anchors[0],
                                               reason="plan from the first place"))  # fmt: skip
        return None

    _, steps = _play(Forcing("skill_policy", back_once), tmp_path, kind="vln", seed=4)
    step = next(s for s in steps if s.get("backtracks"))
    assert step["decision"] == 2 and step["backtracks"] == ["n0"]
    planned = [k["place"] for k in step["skills"]]
    assert planned[0] == step["node"] and planned[1] == "n0"
    outcome = step["action"]["outcome"]  # the move starts at the robot's real pose, not at n0
    assert ground_distance(outcome["path"][0][:3], step["pose"]["position"]) < 0.3
    assert any(e["kind"] == "backtrack" for e in step["working_memory"])


def test_no_backtrack_at_decision_zero_nor_to_the_current_place(tmp_path):
    asked = []

    def record(ctx):
        asked.append((ctx.decision, ctx.node_id, list(ctx.anchors)))
        return None

    _play(Forcing("skill_policy", record), tmp_path, max_decisions=3)
    assert asked[0][2] == []
    assert all(node not in anchors for _, node, anchors in asked)


def test_done_is_refused_while_subgoals_are_active():
    state = TaskState.for_vln("walk to the sofa and stop", ["walk to the sofa", "stop"], "n0")

    class Ctx:  # only what the check reads
        evidence, retrieval, can_retrieve, terminal_check = None, None, False, True
        task_state, node_id = state, "n0"

    def reply(ops):
        return ExecutiveReply(conclusion=None, assessment="here", task_ops=ops, retrieval=None,
                              terminal="done", missing_constraints=[])  # fmt: skip

    check = make_check(Ctx(), retriever=None)
    problem = check(reply([]))
    assert problem and "refused while subgoals remain active (sg1, sg2)" in problem
    done = [{"op": "complete", "subgoal_id": s, "result": "reached"} for s in ("sg1", "sg2")]
    completed = ExecutiveReply.model_validate({**reply([]).model_dump(), "task_ops": done})
    assert check(completed) is None


@pytest.mark.parametrize("kind", ["vln", "objectnav"])
def test_every_call_after_the_first_sees_the_working_memory(tmp_path, kind):
    reasoner = Forcing("executive", lambda ctx: None)
    _play(reasoner, tmp_path, kind=kind, max_decisions=4)
    later = [c for c in reasoner.seen if c.round > 0 or c.terminal_check]
    assert all(c.working_memory.entries for c in later if c.round > 0)


def test_the_ekm_reads_whole_conclusions(tmp_path):
    texts = []

    class Spy(ScriptedReasoner):
        def ekm(self, ctx, check):
            texts.append(ctx.text)
            return super().ekm(ctx, check)

    _play(Spy(), tmp_path, kind="vln", seed=4)
    concluded = [t for t in texts if "| conclusion:" in t]
    assert concluded and all("supporting refs:" in t and "unknown:" in t for t in concluded)


def test_a_grounded_label_must_be_seen_in_the_view_it_names():
    from navprobe.agent.acting import label_problem
    from navprobe.mapping.fss import Candidate

    def cand(label, views):
        return Candidate(label=label, position=(0.0, 0.0, float(label)), source="frontier",
                         path_length=2.0, pixels={k: (10.0, 10.0) for k in views})  # fmt: skip

    labels = {1: cand(1, [0]), 2: cand(2, [1, 2]), 3: cand(3, [])}

    def problem(view, label):
        return label_problem(GrounderReply(reason="r", view=view, label=label), labels)

    assert problem("front", 1) is None and problem("back", 2) is None
    assert problem("bev", 3) is None and problem(None, None) is None
    assert "not in the right view (it is seen in: left, back)" in problem("right", 2)
    assert "it is seen in: only the BEV" in problem("front", 3)
    assert "view is required" in problem(None, 1)
    assert "label 9 is not shown" in problem("front", 9)


def test_a_vertical_move_without_stairs_in_view_is_grounding_feedback(tmp_path):
    from navprobe.reasoning.roles import VerticalMove

    def climb(ctx):
        if any(d.category == "stairs" for d in ctx.detections):
            return None
        up = VerticalMove(type="VerticalMove", direction="up", target="the stairs",
                          reason="the bed is upstairs")  # fmt: skip
        return SkillReply(action=up)

    metrics, steps = _play(Forcing("skill_policy", climb), tmp_path, kind="vln", seed=4,
                           max_decisions=2)  # fmt: skip
    fed = [e["text"] for s in steps for e in s["working_memory"] if e["kind"] == "grounding"]
    assert fed and all("no stairs are detected in the views of" in t for t in fed)
    assert metrics["ended_by"] == "grounding failure"
