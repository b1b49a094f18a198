"""The scripted baseline reasoner, role by role, on contexts built from real frames.

Places reuse the 4 real views of a built-in episode's start panorama at chosen poses
with chosen detections (as the memory tests do), so that the geometry each rule
decides by is known; one real panorama (real detections, real FSS candidates) checks
place memory, the policy and the grounder on what the agent would really see.

The graph only builds the contexts: each role is given what the agent would give it
(the index, the twin of the current views, the BEV's twin, the retrieved records), so
that whatever the past must show comes back through retrieval.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
import pytest

from navprobe.agent.executive import place_marks, place_views
from navprobe.agent.state import Place
from navprobe.core.geometry import Pose, heading_to
from navprobe.core.observation import Detection, MoveFrame, MoveOutcome, View
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.fss import Candidate, sample_candidates
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.overlays import BevTwin
from navprobe.memory.ekm import apply_operations
from navprobe.memory.evidence_records import path_points
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import build_index
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.memory.retrieval import Retriever, Workspace
from navprobe.memory.task_state import TaskState
from navprobe.memory.working_memory import WorkingMemory
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.contexts import (
    AgendaContext,
    CategoriesContext,
    EkmContext,
    ExecutiveContext,
    GroundContext,
    PlaceContext,
    SkillContext,
)
from navprobe.reasoning.roles import Backtrack, GoToWaypoint, Stop, VerticalMove
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.instruction import OBJECT_WORDS, route_objectives
from navprobe.reasoning.scripted.known import POSITION_KEY
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.sim.episodes import iter_episodes
from test_memory_graph import CAMERA, start_views
from test_retrieval import GridBev

ROUTE = "Walk past the sofa. Then turn left. Stop next to the bed."
ROLES = (
    "initial_agenda",
    "landmark_categories",
    "place_memory",
    "executive",
    "ekm",
    "skill_policy",
    "grounder",
)
REASONER = ScriptedReasoner()
SCRIPTED = ScriptedConfig()


def permissive(_reply) -> None:
    return None


def ok(result, role: str):
    """The reply of a successful call, after checking its record and its schema."""
    assert result.ok and result.error is None, result.error
    (record,) = result.records
    assert (record.role, record.model, record.attempt, record.structured) == (
        role,
        "scripted",
        1,
        "json_schema",
    )
    assert record.max_tokens == 0 and record.request_key == "" and record.latency_s >= 0
    reply = result.reply
    assert type(reply).model_validate_json(reply.model_dump_json()) == reply
    return reply


# -- building memory from real frames --------------------------------------------------------
@pytest.fixture(scope="module")
def views() -> tuple[View, ...]:
    return start_views()


@dataclass
class World:
    """A synthetic episode: real views at chosen poses, chosen detections."""

    views: Sequence[View]
    graph: EpisodicGraph
    knowledge: EntityKnowledge

    def place(
        self, x: float, z: float, yaw_deg: float = 0.0, dets=(), y: float = 0.0, floor: int = 0
    ) -> str:
        pose = Pose((x, y, z), math.radians(yaw_deg))
        node = self.graph.add_place(self.views, pose, list(dets), floor=floor)
        self.knowledge.seed_landmarks(self.graph, node)
        return node

    def move(self, x: float, z: float, dets=(), steps: int = 8, **kw) -> str:
        """Walk in a straight line from the latest place to (x, z), facing the way."""
        last = list(self.graph.nodes.values())[-1]
        a, b = last.pose.xyz, np.array([x, kw.get("y", 0.0), z])
        yaw = heading_to(a, b)
        path = [Pose(tuple(a + (b - a) * (i + 1) / steps), yaw) for i in range(steps)]
        frames = [MoveFrame(self.views[0].rgb, p) for p in path[1::3]]
        node = self.place(x, z, math.degrees(yaw), dets, **kw)
        relation = "stairs_up" if b[1] - a[1] > 1.0 else "move"
        self.graph.add_transition(
            last.node_id, node, MoveOutcome(path, frames, steps, True), relation
        )
        return node

    def current(self, node: str):
        """The twin of a place's views as the agent would give it (detections with their
        refs and world points, the arriving path); no marks (the views are reused)."""
        n = self.graph.nodes[node]
        lms = self.graph.landmarks
        dets = [Detection(lms[d.landmark_id].category, d.score, d.box, lms[d.landmark_id].position,
                          d.view) for d in n.detections]  # fmt: skip
        arrived = [e for e in self.graph.edges.values() if e.target == node]
        path = path_points(arrived[-1]) if arrived else None
        return place_views(self.graph, Place(node, list(self.views), dets), None, path)

    def bev(self, candidates=()) -> BevTwin:
        """The twin of a BEV of every place and landmark, with `candidates`."""
        return BevTwin(
            nodes=tuple((r, n.pose.position) for r, n in self.graph.nodes.items()),
            landmarks=tuple((r, lm.category, lm.position)
                            for r, lm in self.graph.landmarks.items()),
            candidates=tuple((c.label, c.position) for c in candidates),
        )  # fmt: skip

    def executive(
        self, node: str, state: TaskState | None, goal: str = ROUTE, kind="vln", **kw
    ) -> ExecutiveContext:
        index = build_index(self.graph, self.knowledge, node)
        pose = kw.pop("pose", self.graph.nodes[node].pose)
        return ExecutiveContext(
            goal=goal,
            kind=kind,
            decision=1,
            round=0,
            node_id=node,
            pose=pose,
            floor=self.graph.nodes[node].floor,
            views=[v.rgb for v in self.views],
            detections=[],
            current=self.current(node),
            task_state=state,
            index=index,
            index_text=index.text(),
            workspace=kw.pop("workspace", Workspace()),
            evidence=None,
            can_retrieve=kw.pop("can_retrieve", True),
            **kw,
        )

    def retriever(self, node: str) -> Retriever:
        index = build_index(self.graph, self.knowledge, node)
        return Retriever(self.graph, index, GridBev(self.graph))


def world(views) -> World:
    return World(views, EpisodicGraph(RecordStore()), EntityKnowledge())


def det(category: str, x: float, z: float, score: float = 0.9, view: int = 0) -> Detection:
    return Detection(category, score, (10, 20, 60, 80), (x, 0.5, z), view)


def route_state(text: str = ROUTE) -> TaskState:
    return TaskState.for_vln(text, route_objectives(text), "n0")


def run_rounds(w: World, node: str, state: TaskState | None, **kw):
    """Executive rounds the way the agent runs them: apply each reply's ops, serve its
    retrieval with the real `Retriever`, give the batch and the cumulative BEV of what
    was inspected to the next round."""
    ws, retriever, evidence, replies = Workspace(), w.retriever(node), None, []
    for rnd in range(5):
        inspected = ws.bev(w.graph, retriever.bev)[1] if ws.inspected else None
        ctx = replace(w.executive(node, state, workspace=ws, **kw), round=rnd, evidence=evidence,
                      inspected=inspected)  # fmt: skip
        reply = ok(REASONER.executive(ctx, permissive), "executive")
        replies.append(reply)
        if evidence is not None:
            assert reply.conclusion is not None
            ws.conclude(reply.conclusion.answer)
        if state is not None:
            assert state.apply(reply.task_ops, node).ok
        if reply.retrieval is None:
            return replies, ws
        evidence = ws.probe(retriever, reply.retrieval)
    raise AssertionError("the executive kept retrieving")


def ops_of(replies) -> list[tuple[str, str]]:
    return [(op.op, getattr(op, "status", "")) for r in replies for op in r.task_ops]


# -- step 0 ------------------------------------------------------------------------------
def test_initial_agenda_is_the_instructions_clause_list():
    text = (
        "Leave the bedroom. Next, walk by the dresser on your left, then go down the "
        "stairs. Continue. Turn left. Do not enter the second office. Stop next to "
        "the bookshelf."
    )
    reply = ok(REASONER.initial_agenda(AgendaContext(text)), "initial_agenda")
    assert reply.subgoals == [
        "Leave the bedroom",
        "walk by the dresser on your left",
        "go down the stairs",
        "Continue, Turn left",  # a trivial step merged into the next one
        "Do not enter the second office",
        "Stop next to the bookshelf",
    ]
    for ep in iter_episodes("vln", 3, seed=5):
        subgoals = ok(REASONER.initial_agenda(AgendaContext(ep.instruction)), "initial_agenda")
        assert subgoals.subgoals == route_objectives(ep.instruction)
        assert all(s.lower() in ep.instruction.lower() for s in subgoals.subgoals)


def test_categories_hold_the_clause_landmarks_room_indicators_and_stairs():
    text = "Exit the kitchen, walk past the couch and climb the stairs. Stop in the bedroom."
    reply = ok(REASONER.landmark_categories(CategoriesContext(text, "vln")), "landmark_categories")
    cats = reply.categories
    assert cats[0] == "sofa" and "stairs" in cats
    assert {"stove", "refrigerator", "kitchen_counter", "sink", "bed", "wardrobe"} <= set(cats)
    assert len(cats) == len(set(cats)) and all(c == c.lower() and c in OBJECT_WORDS for c in cats)
    obj = CategoriesContext("find a tv monitor", "objectnav", "tv_monitor")
    cats = ok(REASONER.landmark_categories(obj), "landmark_categories").categories
    assert cats[0] == "tv_monitor" and {"sofa", "coffee_table", "bed"} <= set(cats)


# -- a real panorama: place memory, policy, grounder ---------------------------------------
@dataclass
class Real:
    pose: Pose
    graph: EpisodicGraph
    detections: list[Detection]
    candidates: list[Candidate]
    views: tuple[View, ...]


@pytest.fixture(scope="module")
def real() -> Real:
    env = BuiltinEnv(CAMERA)
    env.reset(next(iter_episodes("objectnav", 1, seed=2)))
    pano = capture_panorama(env)
    env.close()
    occupancy = OccupancyMap()
    for v in pano.views:
        occupancy.integrate(v, pano.pose)
    detector = SensorDetector(["bed", "wardrobe", "nightstand", "chair", "lamp", "sofa"])
    dets = [d for k, v in enumerate(pano.views) for d in detector.detect(v, k)]
    graph = EpisodicGraph(RecordStore())
    graph.add_place(pano.views, pano.pose, dets)
    cands = sample_candidates(occupancy, pano.views, pano.pose)
    assert dets and len(cands) >= 3
    return Real(pano.pose, graph, dets, cands, pano.views)


def test_place_memory_lists_each_views_detections_and_guesses_the_room(real):
    ctx = PlaceContext("n0", [v.rgb for v in real.views], real.detections)
    reply = ok(REASONER.place_memory(ctx), "place_memory")
    for k, name in enumerate(("front", "left", "back", "right")):
        sentence = getattr(reply, name)
        seen = {d.category.replace("_", " ") for d in real.detections if d.view == k}
        assert all(c in sentence for c in seen) and (seen or "No landmark" in sentence)
    assert "bedroom" in reply.place
    empty = ok(REASONER.place_memory(replace(ctx, detections=[])), "place_memory")
    assert empty.place.startswith("Unknown room") and empty.front == "No landmark detected."


def _ground(action, cands, pose, graph):
    """The grounder on the twin of its BEV (places, landmarks, candidates) only."""
    bev = BevTwin(
        nodes=tuple((r, n.pose.position) for r, n in graph.nodes.items()),
        landmarks=tuple((r, lm.category, lm.position) for r, lm in graph.landmarks.items()),
        candidates=tuple((c.label, c.position) for c in cands),
    )  # fmt: skip
    ctx = GroundContext(action, cands, [], np.zeros((2, 2, 3), np.uint8), bev, pose)
    return ok(REASONER.grounder(ctx, permissive), "grounder")


def _go(direction: str) -> GoToWaypoint:
    return GoToWaypoint(type="GoToWaypoint", direction=direction, subgoal_id="sg1", reason="r")


def test_grounder_picks_the_real_candidate_nearest_a_landmark(real):
    lm = next(iter(real.graph.landmarks.values()))
    reply = _ground(_go(f"towards {lm.landmark_id}"), real.candidates, real.pose, real.graph)
    dist = {c.label: math.dist(c.position[::2], lm.position[::2]) for c in real.candidates}
    assert reply.label is not None and dist[reply.label] <= min(dist.values()) + 0.3


def _bearing(pose: Pose, c: Candidate) -> float:
    d = math.degrees(heading_to(pose.xyz, c.position) - pose.yaw)
    return (d + 180) % 360 - 180


def test_grounder_respects_bearings_on_real_candidates(real):
    for word, target in (("left", 90), ("right", -90), ("straight", 0), ("back", 180)):
        reply = _ground(_go(word), real.candidates, real.pose, real.graph)
        errors = [abs((_bearing(real.pose, c) - target + 180) % 360 - 180) for c in real.candidates]
        if reply.label is None:
            assert min(errors) > 60, word
        else:
            chosen = next(c for c in real.candidates if c.label == reply.label)
            assert abs((_bearing(real.pose, chosen) - target + 180) % 360 - 180) <= 60


def _ring(pose: Pose, bearings: dict[int, tuple[float, float]], source="skeleton"):
    """Candidates labelled by key at (bearing deg, distance m) from the agent."""
    out = []
    for label, (deg, dist) in bearings.items():
        yaw = pose.yaw + math.radians(deg)
        x, z = pose.position[0] - dist * math.sin(yaw), pose.position[2] - dist * math.cos(yaw)
        out.append(Candidate(label, (x, 0.0, z), source, dist))
    return out


def test_grounder_bearings_preference_tolerance_and_none(views):
    w = world(views)
    w.place(0, 0, 30, [det("sofa", 3.0, 3.0)])
    pose = w.graph.nodes["n0"].pose
    cands = _ring(pose, {1: (85, 1.0), 2: (100, 4.0), 3: (-90, 2.0), 4: (5, 3.0)})
    assert _ground(_go("left"), cands, pose, w.graph).label == 2  # longer path, still close
    assert _ground(_go("right"), cands, pose, w.graph).label == 3
    assert _ground(_go("straight ahead"), cands, pose, w.graph).label == 4
    assert _ground(_go("back"), cands, pose, w.graph).label == 2  # 80 deg off: relaxed
    none = _ground(_go("back"), _ring(pose, {1: (85, 1.0), 4: (5, 3.0)}), pose, w.graph)
    assert none.label is None and "deg" in none.reason
    assert _ground(_go("left"), _ring(pose, {1: (20, 2.0)}), pose, w.graph).label == 1  # relaxed
    assert _ground(_go("left"), _ring(pose, {1: (-20, 2.0)}), pose, w.graph).label is None
    near_sofa = [*_ring(pose, {1: (0, 2.0)}), Candidate(2, (2.6, 0.0, 2.4), "frontier", 4.0)]
    assert _ground(_go("towards landmark_0 (sofa)"), near_sofa, pose, w.graph).label == 2
    far = _ground(_go("towards landmark_0"), _ring(pose, {1: (0, 2.0)}), pose, w.graph)
    assert far.label is None and "landmark_0" in far.reason
    frontier = _ring(pose, {1: (0, 2.0), 2: (90, 4.0)}, "frontier") + _ring(pose, {3: (180, 4.5)})
    assert _ground(_go("frontier"), frontier, pose, w.graph).label == 2
    stay = Stop(type="Stop", approach="stay", stop_objective="in the kitchen", reason="here")
    assert _ground(stay, cands, pose, w.graph).label is None


# -- executive: predicates, retrieval, conclusions, revision -------------------------------
def test_pass_is_confirmed_only_with_the_landmark_near_the_retrieved_path(views):
    for sofa_x, passed in ((1.2, True), (3.5, False)):
        w = world(views)
        w.place(0, 0)
        node = w.move(0, -4, [det("sofa", sofa_x, -2.0, view=3)])
        state = route_state()
        replies, _ = run_rounds(w, node, state)
        assert state.history[0].outcome == "done" if passed else not state.history
        predicate = (state.history[0].subgoal if passed else state.agenda[0]).predicates[0]
        assert predicate.content == "sofa passed within 2.0 m of the path"
        assert predicate.status == ("confirmed" if passed else "unconfirmed")
        # the path is not in the index: the move's trajectory is asked for first
        assert [(i.ref, i.fields) for i in replies[0].retrieval.items] == [("e0", ["trajectory"])]
        assert replies[0].conclusion is None


def test_without_retrieval_the_pass_is_judged_from_the_current_views_alone(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])  # 2.3 m from where it stands now
    state = route_state()
    replies, _ = run_rounds(w, node, state, can_retrieve=False)
    assert not state.history and state.agenda[0].predicates[0].status == "unconfirmed"
    assert all(r.retrieval is None for r in replies)
    near = world(views)
    near.place(0, 0)
    node = near.move(0, -4, [det("sofa", 1.0, -3.5, view=3)])  # beside it now
    state = route_state()
    run_rounds(near, node, state, can_retrieve=False)
    assert state.history[0].outcome == "done"


def test_executive_verifies_by_retrieval_then_concludes_citing_the_refs(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    state = route_state()
    replies, ws = run_rounds(w, node, state)
    first, second, third = replies[0], replies[1], replies[2]
    assert first.conclusion is None and [i.ref for i in first.retrieval.items] == ["e0"]
    assert ops_of([first]) == [("add_predicate", "unconfirmed")]  # held until shown
    assert second.conclusion.supporting_refs == ["e0"]
    assert "e0: n0->n1 move, 4.0 m" in second.conclusion.answer
    assert [(i.ref, i.fields) for i in second.retrieval.items] == [("landmark_0", ["rgb"])]
    assert third.conclusion.supporting_refs == ["landmark_0"]
    assert "landmark_0: sofa at (1.2, -2.0)" in third.conclusion.answer
    assert ("update_predicate", "confirmed") in ops_of([third])
    assert state.history[0].subgoal.subgoal_id == "sg1" and "landmark_0" in state.history[0].result
    assert state.agenda[0].content == "turn left" and len(ws.rounds) == 2


def test_turn_predicates_read_the_heading_change_of_the_retrieved_moves(views):
    w = world(views)
    w.place(0, 0)
    w.move(0, -3, [det("sofa", 1.0, -1.5)])  # facing -z
    state = route_state()
    run_rounds(w, "n1", state, can_retrieve=False)  # sofa beside n1: passed
    assert state.agenda[0].content == "turn left"
    run_rounds(w, w.move(3, -3), state, can_retrieve=False)  # a right turn: -90 deg
    assert state.agenda[0].predicates[0].status == "unconfirmed"
    replies, _ = run_rounds(w, w.move(-1, -3), state)  # facing -x: +90 deg from n1's heading
    asked = [(i.ref, i.fields) for i in replies[0].retrieval.items]
    assert asked == [("e1", ["trajectory"]), ("e2", ["trajectory"])]
    assert replies[1].conclusion.supporting_refs == ["e1", "e2"]
    assert "e2: n2->n3 move" in replies[1].conclusion.answer
    assert (state.history[-1].subgoal.content, state.history[-1].outcome) == ("turn left", "done")


def test_a_completed_pass_is_reopened_when_re_inspection_contradicts_it(views):
    w = world(views)
    w.place(0, 0)
    w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    state = route_state()
    run_rounds(w, "n1", state)
    assert state.history[0].outcome == "done"
    # Later sightings of the same sofa, each within the 1 m merge radius of its current
    # estimate, move that estimate away from the path.
    drift, mean = [], 1.2
    for n in range(1, 7):
        drift.append(det("sofa", mean + 0.95, -2.0))
        mean = (mean * n + mean + 0.95) / (n + 1)
    node = w.move(7, -4, drift)
    assert math.dist(w.graph.landmarks["landmark_0"].position[::2], (0, -2)) > 2.5
    replies, _ = run_rounds(w, node, state)
    asked = {i.ref for i in replies[0].retrieval.items}
    assert asked == {"e0", "landmark_0"}  # the pass's path and the sofa's record, re-inspected
    assert set(replies[1].conclusion.supporting_refs) == asked
    assert ("reopen", "") in ops_of(replies)
    reopened = state.agenda[0]
    assert (reopened.subgoal_id, reopened.attempt) == ("sg1", 2)
    assert reopened.predicates[0].status == "unconfirmed"


def test_a_step_that_cannot_be_confirmed_is_abandoned_after_patience(views):
    w = world(views)
    w.place(0, 0)
    state = route_state()
    for k in range(REASONER.config.patience):
        node = w.move(0, -(k + 1) * 2.0)
        run_rounds(w, node, state, can_retrieve=False)
    assert state.history[0].outcome == "abandoned" and "6 places" in state.history[0].result


def test_terminal_check_answers_done_only_with_the_stop_constraint_met(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("bed", 0.5, -6.5)])
    state = TaskState.for_vln("Stop next to the bed.", ["Stop next to the bed"], "n0")
    replies, _ = run_rounds(w, node, state, terminal_check=True, can_retrieve=False)
    assert replies[-1].terminal == "continue" and "1.5 m" in replies[-1].missing_constraints[0]
    replies, _ = run_rounds(
        w, node, state, terminal_check=True, can_retrieve=False, pose=Pose((0.3, 0.0, -5.5), 0.0)
    )
    assert (
        replies[-1].terminal == "done" and not state.agenda and not replies[-1].missing_constraints
    )


def test_no_task_state_re_establishes_the_route_step_from_memory_every_decision(views):
    """Nothing is kept between decisions: the second decision replays the route from n0,
    retrieving the moves and the sofa it needs, and finds step 1 done at n1."""
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    replies, _ = run_rounds(w, node, None)
    assert all(r.task_ops == [] for r in replies)
    assert replies[0].retrieval is not None and replies[1].conclusion is not None
    assert replies[-1].assessment.startswith(f"[step 2/3 since {node}]")
    assert not w.knowledge.items("e0")  # nothing written for the next decision
    w.move(-3, -4)  # a left turn
    replies, _ = run_rounds(w, "n2", None)
    assert all(r.task_ops == [] for r in replies)
    assert sorted(i.ref for i in replies[0].retrieval.items) == ["e0", "e1", "landmark_0"]
    assert f"step 1 done at {node}" in replies[-1].assessment
    assert replies[-1].assessment.startswith("[step 3/3 since n2]")


def test_no_task_state_reuses_consolidated_moves_instead_of_retrieving_them(views):
    """What the EKM consolidated after one decision (the move's ends, the sofa's place)
    lets the next replay the route from the index, retrieving only the new move."""
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    _, ws = run_rounds(w, node, None)
    known = {r: w.knowledge.items(r) for r in ws.inspected}
    ctx = EkmContext(node, "", list(ws.inspected), ws, known)
    reply = ok(REASONER.ekm(ctx, permissive), "ekm")
    assert {op.ref for op in reply.ops} == {"e0", "landmark_0"}
    assert apply_operations(w.knowledge, reply.ops, ws.inspected, node).ok
    w.move(-3, -4)  # a left turn
    replies, _ = run_rounds(w, "n2", None)
    asked = {i.ref for r in replies if r.retrieval for i in r.retrieval.items}
    assert asked == {"e1"}
    assert f"step 1 done at {node}" in replies[-1].assessment
    assert replies[-1].assessment.startswith("[step 3/3 since n2]")


def test_no_task_state_gives_up_a_step_at_the_patience_th_place_after_its_start(views):
    w = world(views)
    w.place(0, 0)
    for k in range(1, SCRIPTED.patience + 2):  # no sofa anywhere
        w.move(0, -1.5 * k)
    here = list(w.graph.nodes)[-1]
    replies, _ = run_rounds(w, here, None, can_retrieve=False)
    given_up = f"n{SCRIPTED.patience}"
    assert f"step 1 given up at {given_up}" in replies[-1].assessment
    assert replies[-1].assessment.startswith(f"[step 2/3 since {given_up}]")


# -- ObjectNav -------------------------------------------------------------------------------
def test_objectnav_doubts_a_single_weak_sighting_then_commits_and_stops(views):
    w = world(views)
    bed = {"goal": "find a bed", "kind": "objectnav"}
    state = TaskState.for_objectnav("bed")
    run_rounds(w, w.place(0, 0), state, **bed)
    assert [s.content for s in state.agenda] == [
        "explore the frontier towards unexplored space to find a bed"
    ]
    node = w.move(0, -3, [det("bed", 1.0, -6.0, score=0.65)])
    replies, _ = run_rounds(w, node, state, **bed)
    assert [i.ref for i in replies[0].retrieval.items] == ["landmark_0"]
    assert "1 sightings, best score 0.65" in replies[1].conclusion.answer
    assert state.agenda[0].content == "inspect the candidate landmark_0 (bed)"
    assert state.agenda[0].predicates[0].status == "unconfirmed"
    skill = _skill(w, node, state, **bed)
    assert skill.action.direction == "towards landmark_0 (bed)"
    node = w.move(0.8, -5.4, [det("bed", 1.1, -6.1, score=0.7)])  # seen again
    replies, _ = run_rounds(w, node, state, **bed)
    assert [i.ref for i in replies[0].retrieval.items] == ["landmark_0"]
    assert [s.content for s in state.agenda] == ["stop close to landmark_0 (bed)"]
    assert [(r.subgoal.subgoal_id, r.outcome) for r in state.history] == [
        ("sg2", "done"),
        ("sg1", "done"),
    ]
    replies, _ = run_rounds(w, node, state, terminal_check=True, **bed)
    assert replies[-1].terminal == "done" and not state.agenda


def _committed_to_a_bed(w: World) -> tuple[str, TaskState]:
    """An ObjectNav episode whose agenda is down to stopping at a verified bed."""
    bed = {"goal": "find a bed", "kind": "objectnav"}
    state = TaskState.for_objectnav("bed")
    run_rounds(w, w.place(0, 0), state, **bed)
    for x, z in ((0.0, -3.0), (0.8, -5.4)):
        node = w.move(x, z, [det("bed", 1.1, -6.1, score=0.95)])
        run_rounds(w, node, state, **bed)
    assert [s.content for s in state.agenda] == ["stop close to landmark_0 (bed)"]
    return node, state


def test_objectnav_judges_the_distance_to_the_target_by_what_the_views_show_now(views):
    w = world(views)
    node, state = _committed_to_a_bed(w)
    w.knowledge.add("landmark_0", f"{POSITION_KEY} (3.0, -8.0)", node)  # an old, far estimate
    replies, _ = run_rounds(w, node, state, terminal_check=True, goal="find a bed",
                            kind="objectnav")  # fmt: skip
    assert replies[-1].terminal == "done"  # the bed in view is 0.8 m away


def test_objectnav_does_not_stay_again_where_the_stop_was_not_confirmed(views):
    w = world(views)
    node, state = _committed_to_a_bed(w)
    bed = {"goal": "find a bed", "kind": "objectnav"}
    stay = _skill(w, node, state, **bed).action
    assert isinstance(stay, Stop) and stay.approach == "stay"
    refused = WorkingMemory()
    refused.add("terminal_check", "continue: the stop at 'stay' is not confirmed here")
    closer = _skill(w, node, state, working_memory=refused, **bed).action
    assert isinstance(closer, Stop) and closer.approach == "to landmark_0"


def test_objectnav_explores_towards_an_unvisited_indicator_of_the_targets_room(views):
    w = world(views)
    node = w.place(0, 0, dets=[det("wardrobe", 0.5, -5.0)])
    state = TaskState.for_objectnav("bed")
    run_rounds(w, node, state, goal="find a bed", kind="objectnav")
    assert state.agenda[0].content == (
        "explore the frontier towards landmark_0 (wardrobe) to find a bed"
    )
    skill = _skill(w, node, state, goal="find a bed", kind="objectnav")
    assert skill.action.direction == "towards landmark_0 (wardrobe)"


# -- EKM -------------------------------------------------------------------------------------
def test_ekm_adds_facts_on_retrieved_refs_skips_duplicates_and_updates(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.5, view=3)])
    _, ws = run_rounds(w, node, route_state())

    def consolidate() -> list:
        known = {r: w.knowledge.items(r) for r in ws.inspected}
        ctx = EkmContext(node, "", list(ws.inspected), ws, known)
        reply = ok(REASONER.ekm(ctx, permissive), "ekm")
        assert apply_operations(w.knowledge, reply.ops, ws.inspected, node).ok
        return reply.ops

    ops = consolidate()  # from the conclusions alone: the EKM sees no records
    assert [(op.op, op.ref) for op in ops] == [("add", "e0"), ("add", "landmark_0")]
    assert ops[0].content == ("move n0->n1: went straight on (+0 deg from n0's heading), 4.0 m, "
                              "from (0.0, 0.0) to (0.0, -4.0)")  # fmt: skip
    assert ops[1].content == "position (x, z) m: (1.2, -2.5)"
    assert consolidate() == []  # a duplicate is not added twice
    said = ws.rounds[0].conclusion
    assert "landmark_0: sofa at (1.2, -2.5)" in said
    ws.rounds[0].conclusion = said.replace("at (1.2, -2.5)", "at (1.6, -2.5)")  # re-estimated
    (op,) = consolidate()
    assert op.op == "update" and op.content == "position (x, z) m: (1.6, -2.5)"


def test_consolidated_facts_are_reused_from_the_index_instead_of_retrieving(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    _, ws = run_rounds(w, node, route_state())
    known = {r: w.knowledge.items(r) for r in ws.inspected}
    ctx = EkmContext(node, "", list(ws.inspected), ws, known)
    reply = ok(REASONER.ekm(ctx, permissive), "ekm")
    assert apply_operations(w.knowledge, reply.ops, ws.inspected, node).ok
    later = w.move(0, -6)  # the sofa is out of sight now
    state = route_state()
    replies, _ = run_rounds(w, later, state)
    assert state.history[0].outcome == "done" and "landmark_0" in state.history[0].result
    asked = {i.ref for r in replies if r.retrieval for i in r.retrieval.items}
    assert asked <= {"e1"}  # only the move the index holds nothing about
    assert {"e0", "landmark_0"}.isdisjoint(asked)


# -- skill policy ---------------------------------------------------------------------------
def _skill(w: World, node: str, state, goal=ROUTE, kind="vln", cands=None, **kw):
    pose = w.graph.nodes[node].pose
    cands = (
        cands
        if cands is not None
        else _ring(pose, {1: (0, 3), 2: (90, 3), 3: (-90, 3), 4: (180, 3), 5: (45, 4)}, "frontier")
    )
    ctx = SkillContext(
        goal=goal,
        kind=kind,
        decision=1,
        node_id=node,
        pose=pose,
        floor=0,
        task_state=state,
        assessment=kw.pop("assessment", ""),
        conclusions=[],
        views=[],
        current=w.current(node),
        **_inspected_bev(w, kw.pop("inspected", False)),
        candidates=cands,
        detections=[],
        places=place_marks(w.graph),
        anchors=kw.pop("anchors", [n for n in w.graph.nodes if n != node]),
        **kw,
    )
    return ok(REASONER.skill_policy(ctx, permissive), "skill_policy")


def _inspected_bev(w: World, inspected: bool) -> dict:
    """The skill policy's BEV: none unless the decision retrieved (`inspected`: as if
    it inspected every entity in memory)."""
    if not inspected:
        return {"inspected": [], "bev": None, "bev_twin": None}
    twin = w.bev()
    return {"inspected": twin.refs(), "bev": np.zeros((2, 2, 3)), "bev_twin": twin}


def test_a_room_seen_earlier_is_looked_up_and_headed_for(views):
    """'into the laundry room' from a bedroom: the washing machine seen at n0 is asked
    for, and the policy heads for it, shown it on the inspected BEV or told the way;
    once it is too far for a waypoint, the way is back to where it was seen."""
    w = world(views)
    w.place(0, 0, dets=[det("washing_machine", -1.5, 1.0, view=1)])
    node = w.move(0, -4, [det("bed", 1.0, -5.5)])
    text = "Walk into the laundry room. Stop once you are in the laundry room."
    state = route_state(text)
    replies, _ = run_rounds(w, node, state, goal=text)
    assert "landmark_0" in [i.ref for i in replies[0].retrieval.items]
    assessment = replies[-1].assessment
    assert "laundry room indicators seen elsewhere: landmark_0 (washing machine)" in assessment
    go = _skill(w, node, state, goal=text, inspected=True).action
    assert go.direction == "towards landmark_0 (washing machine)"
    assert "to reach landmark_0, go back)" in assessment
    told = _skill(w, node, state, goal=text, assessment=assessment).action
    assert told.direction == "back"  # no BEV, but the executive said which way
    assert _skill(w, node, state, goal=text).action.direction == "frontier"  # told nothing
    far = w.move(0, -8, [det("bed", 1.0, -9.5)])
    replies, _ = run_rounds(w, far, state, goal=text)
    assert "to reach landmark_0, go back to n0" in replies[-1].assessment
    back = _skill(w, far, state, goal=text, assessment=replies[-1].assessment).action
    assert isinstance(back, Backtrack) and back.anchor_node_id == "n0"


def test_a_hallway_is_a_place_where_nothing_indicates_a_room(views):
    w = world(views)
    w.place(0, 0, dets=[det("bed", 1.0, -1.5)])
    text = "Walk into the hallway. Stop once you are in the hallway."
    state = route_state(text)
    run_rounds(w, "n0", state, goal=text)
    assert [s.subgoal_id for s in state.agenda] == ["sg1", "sg2"]  # a bedroom
    node = w.move(0, -8, [det("plant", 0.5, -9.0)])  # nothing that indicates a room
    run_rounds(w, node, state, goal=text)
    assert [(r.subgoal.subgoal_id, r.outcome) for r in state.history] == [("sg1", "done")]


def test_the_way_to_a_landmark_not_passed_goes_from_the_executive_to_the_policy(views):
    """The sofa seen at n0 lies behind the agent at n1, 2.7 m off the path: the executive
    locates it by retrieval and says which way it is; the policy, shown no BEV, goes so."""
    w = world(views)
    w.place(0, 0, dets=[det("sofa", -2.5, 1.0, view=2)])
    node = w.move(0, -4)
    state = route_state()
    replies, _ = run_rounds(w, node, state)
    assert "to reach landmark_0, go back" in replies[-1].assessment
    go = _skill(w, node, state, assessment=replies[-1].assessment).action
    assert go.direction == "back"
    assert _skill(w, node, state).action.direction == "straight"  # told nothing: onwards


def test_policy_actions_follow_the_current_subgoal(views):
    w = world(views)
    w.place(0, 0, dets=[det("sofa", -2.0, -3.0)])
    state = route_state()
    go = _skill(w, "n0", state).action
    assert isinstance(go, GoToWaypoint) and go.subgoal_id == "sg1"
    assert go.direction == "towards landmark_0 (sofa)"
    stairs = TaskState.for_vln("Climb the stairs.", ["climb the stairs"], "n0")
    assert isinstance(_skill(w, "n0", stairs).action, GoToWaypoint)  # stairs not known yet
    w.graph.add_place(views, Pose((0.5, 0.0, 0.0), 0.0), [det("stairs", 3.0, -3.0)])
    cands = [Candidate(1, (2.5, 0.0, -2.5), "skeleton", 3.6)]
    up = _skill(w, "n1", stairs, cands=cands, stairs_visible=True).action
    assert isinstance(up, VerticalMove) and up.direction == "up" and "landmark_1" in up.target
    seen_before = _skill(w, "n1", stairs, cands=cands).action  # known, not in the views now
    assert isinstance(seen_before, GoToWaypoint) and seen_before.direction == "towards stairs"


def test_policy_stops_only_when_the_stop_step_is_last_and_confirmed(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -3, [det("bed", 0.4, -4.0)])
    state = TaskState.for_vln("Stop next to the bed.", ["Stop next to the bed"], "n0")
    go = _skill(w, node, state).action  # no executive confirmation yet
    assert isinstance(go, GoToWaypoint) and "landmark_0" in go.direction
    run_rounds(w, node, state)
    assert _skill(w, node, state).action == Stop(
        type="Stop",
        approach="stay",
        stop_objective="Stop next to the bed",
        reason="landmark_0 (bed) is 1.1 m away",
    )  # the stopping relation is the instruction's last route step


def test_policy_backtracks_when_stuck_and_when_no_candidate_fits(views):
    w = world(views)
    w.place(0, 0)
    w.move(0, -4)
    w.graph.add_place(views, w.graph.nodes["n1"].pose, [])  # the last move went nowhere
    state = route_state()
    back = _skill(w, "n2", state).action
    assert isinstance(back, Backtrack) and back.anchor_node_id == "n0"
    lost = world(views)
    lost.place(0, 0)
    lost.move(0, -4)
    assert isinstance(_skill(lost, "n1", state, cands=[]).action, Backtrack)


# -- the protocol ---------------------------------------------------------------------------
def test_a_refused_reply_is_repaired_or_reported_never_raised(views):
    w = world(views)
    w.place(0, 0)
    node = w.move(0, -4, [det("sofa", 1.2, -2.0, view=3)])
    ctx = w.executive(node, route_state())
    no_retrieval = REASONER.executive(ctx, lambda r: "no retrieval" if r.retrieval else None)
    assert no_retrieval.ok and no_retrieval.reply.retrieval is None
    assert [r.error_kind for r in no_retrieval.records] == ["check", None]
    refused = REASONER.executive(ctx, lambda r: "always refused")
    assert refused.reply is None and "always refused" in refused.error
    assert len(refused.records) == 3 and all(r.error_kind == "check" for r in refused.records)
    assert {r.role for r in refused.records} == {"executive"}
    assert REASONER.name == "scripted"
    assert set(ROLES) <= {m for m in dir(REASONER) if not m.startswith("_")}


def test_the_scripted_reasoner_imports_no_privileged_module():
    code = (
        "import importlib, json, pkgutil, sys\n"
        "import navprobe.reasoning.scripted as pkg\n"
        "for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "    importlib.import_module(m.name)\n"
        "bad = ('navprobe.sim', 'navprobe.envs.builtin', 'navprobe.episodes', 'navprobe.eval')\n"
        "print(json.dumps(sorted(n for n in sys.modules if n.startswith(bad))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == []
