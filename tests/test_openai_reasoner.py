"""The OpenAI reasoner against a real local OpenAI-compatible server: per role, the
prompt fields and the images of the recorded request and the reply parsed into the
role's schema; faults (invalid task-state op, refused ref, truncation, spent budget)
through the executive. Prompt files: format, rendering errors and the digest.

Contexts come from a real 2-place walk on the built-in simulator: the simulator only
makes the frames, the memory and the map see what the agent sees.
"""

from __future__ import annotations

import base64
import hashlib
import json
from dataclasses import dataclass, replace
from importlib.resources import files

import cv2
import numpy as np
import pytest

from fake_openai_server import FakeOpenAIServer, reply
from navprobe.agent.executive import place_marks, place_views
from navprobe.agent.state import Place
from navprobe.core.camera import CameraConfig
from navprobe.core.geometry import Pose
from navprobe.core.observation import DIRECTIONS, Detection, View
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.fss import Candidate, sample_candidates
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.mapping.overlays import draw_bev_twin, draw_views
from navprobe.memory.ekm import ekm_context
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import MemoryIndex, build_index
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.memory.retrieval import Retriever, Workspace
from navprobe.memory.task_state import TaskState
from navprobe.memory.working_memory import WorkingMemory
from navprobe.perception.detector import SensorDetector
from navprobe.perception.panorama import capture_panorama
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.contexts import (
    AgendaContext,
    CategoriesContext,
    EkmContext,
    ExecutiveContext,
    GroundContext,
    PlaceContext,
    SkillContext,
)
from navprobe.reasoning.messages import fit_size
from navprobe.reasoning.openai_reasoner import BEV_MAX_SIZE, INSPECTED_BEV, OpenAIReasoner
from navprobe.reasoning.prompts import Prompt, PromptError, load_prompt, prompt_digest
from navprobe.reasoning.roles import (
    ROLES,
    Conclusion,
    EkmReply,
    ExecutiveReply,
    GoToWaypoint,
    GrounderReply,
    InitialAgendaReply,
    LandmarkCategoriesReply,
    PlaceMemoryReply,
    SkillReply,
)
from navprobe.sim.episodes import iter_episodes

CAMERA = CameraConfig(width=320, height=180)
CATEGORIES = ("bed", "wardrobe", "dresser", "plant", "lamp", "desk", "sofa", "chair", "table")
INSTRUCTION = "Walk out of the bedroom, pass the desk and stop next to the second lamp."
CLAUSES = ["walk out of the bedroom", "pass the desk", "stop next to the second lamp"]
QUIET = {
    "conclusion": None,
    "assessment": "The bedroom exit is ahead; keep pursuing sg1.",
    "task_ops": [],
    "retrieval": None,
    "terminal": None,
    "missing_constraints": [],
}
GO = {"type": "GoToWaypoint", "direction": "through the door ahead", "subgoal_id": "sg1",
      "reason": "leave the bedroom"}  # fmt: skip
VIEW_SIZE = (CAMERA.width, CAMERA.height)


@dataclass
class Scene:
    graph: EpisodicGraph
    knowledge: EntityKnowledge
    occupancy: OccupancyMap
    index: MemoryIndex
    node: str
    pose: Pose
    views: tuple[View, ...]
    detections: list[Detection]
    candidates: list[Candidate]

    @property
    def rgb(self) -> list[np.ndarray]:
        return [v.rgb for v in self.views]

    def visited(self) -> dict[str, tuple[float, float, float]]:
        return {ref: n.pose.position for ref, n in self.graph.nodes.items()}

    def current(self, visited=None):
        """The twin of the current views (detections with refs, marked places)."""
        return place_views(self.graph, Place(self.node, list(self.views), self.detections),
                           visited)  # fmt: skip


@pytest.fixture(scope="module")
def scene() -> Scene:
    """Two places and the move between them, with map, detections and FSS candidates."""
    env = BuiltinEnv(CAMERA, max_actions=10_000)
    env.reset(next(iter_episodes("vln", 1, seed=3)))
    detector = SensorDetector(CATEGORIES)
    graph, knowledge, occupancy = EpisodicGraph(RecordStore()), EntityKnowledge(), OccupancyMap()
    node, outcome = None, None
    for step in range(2):
        pano = capture_panorama(env)
        for view in pano.views:
            occupancy.integrate(view, pano.pose)
        detections = [d for k, v in enumerate(pano.views) for d in detector.detect(v, k)]
        previous, node = node, graph.add_place(pano.views, pano.pose, detections)
        knowledge.seed_place(node, f"a room at {node}", [f"{d} of {node}" for d in DIRECTIONS])
        knowledge.seed_landmarks(graph, node)
        if outcome is not None:
            graph.add_transition(previous, node, outcome)
        visited = {ref: n.pose.position for ref, n in graph.nodes.items()}
        candidates = sample_candidates(occupancy, pano.views, pano.pose, visited)
        if step == 0:
            outcome = env.move_to(candidates[0].position, 100)
    env.close()
    index = build_index(graph, knowledge, node)
    return Scene(
        graph, knowledge, occupancy, index, node, pano.pose, pano.views, detections, candidates
    )


@pytest.fixture
def server():
    with FakeOpenAIServer() as srv:
        yield srv


@pytest.fixture
def reasoner(server) -> OpenAIReasoner:
    roles = {r: RoleConfig(model="fake-model", max_tokens=256, timeout_s=5.0) for r in ROLES}
    config = BackendConfig(base_url=server.base_url, roles=roles, structured="json_schema")
    return OpenAIReasoner(OpenAIBackend(config, sleep=lambda _s: None))


def executive_ctx(scene: Scene, **changes) -> ExecutiveContext:
    ctx = ExecutiveContext(
        goal=INSTRUCTION, kind="vln", decision=1, round=0, node_id=scene.node,
        pose=scene.pose, floor=0, views=scene.rgb, detections=scene.detections,
        current=scene.current(), task_state=TaskState.for_vln(INSTRUCTION, CLAUSES, "n0"),
        index=scene.index, index_text=scene.index.text(), workspace=Workspace(), evidence=None,
        can_retrieve=True,
    )  # fmt: skip
    return replace(ctx, **changes)


def probed(scene: Scene, workspace: Workspace, *items: tuple[str, str]):
    retriever = Retriever(scene.graph, scene.index, scene.occupancy)
    request = {
        "query": "did I pass the desk?",
        "items": [{"ref": r, "fields": [f]} for r, f in items],
    }
    return workspace.probe(retriever, request)


# -- what a request holds -------------------------------------------------------------------
def parts(request, role: str = "user") -> list[dict]:
    """The content parts of the request's first message of `role`."""
    message = next(m for m in request.body["messages"] if m["role"] == role)
    content = message["content"]
    return [{"type": "text", "text": content}] if isinstance(content, str) else content


def text(request, role: str = "user") -> str:
    return "\n".join(p["text"] for p in parts(request, role) if p["type"] == "text")


def image_sizes(request) -> list[tuple[int, int]]:
    """(width, height) of every data-URL image in the request, in order."""
    sizes = []
    for message in request.body["messages"]:
        content = message["content"]
        for part in content if isinstance(content, list) else ():
            if part["type"] == "image_url":
                url = part["image_url"]["url"]
                assert url.startswith("data:image/jpeg;base64,")
                data = np.frombuffer(base64.b64decode(url.split(",", 1)[1]), np.uint8)
                height, width = cv2.imdecode(data, cv2.IMREAD_COLOR).shape[:2]
                sizes.append((width, height))
    return sizes


def sent_size(image: np.ndarray) -> tuple[int, int]:
    return fit_size(image.shape[1], image.shape[0])


def own_size(image: np.ndarray) -> tuple[int, int]:
    """Memory evidence goes out at its own size (`memory.evidence_images` scales, then draws)."""
    return image.shape[1], image.shape[0]


def legible_size(bev: np.ndarray) -> tuple[int, int]:
    """A labelled BEV goes out at its own size (up to BEV_MAX_SIZE), not the views'."""
    return fit_size(bev.shape[1], bev.shape[0], BEV_MAX_SIZE)


def kinds(result) -> list[str | None]:
    return [r.error_kind for r in result.records]


# -- prompt files ---------------------------------------------------------------------------
def test_every_role_has_a_prompt_with_system_text_and_user_template():
    for role in ROLES:
        prompt = load_prompt(role)
        assert prompt.role == role and "NavProbe" in prompt.system and prompt.fields
        assert "## system" not in prompt.system + prompt.user  # the headings are not sent
    assert "instruction" in load_prompt("initial_agenda").fields
    with pytest.raises(PromptError, match="no prompt for role 'pilot'"):
        load_prompt("pilot")


def test_render_fills_named_fields_once_and_keeps_literal_braces():
    prompt = Prompt.parse("demo", 'note\n## system\nReply {"x": 1} for {goal}.\n## user\n{a}/{b}')
    system, user, _ = prompt.render(goal="g", a="{b}", b="B")
    assert (system, user) == ('Reply {"x": 1} for g.', "{b}/B")
    with pytest.raises(PromptError, match=r"missing fields \['b'\], unused values \['c'\]"):
        prompt.render(goal="g", a="A", c="C")
    for bad in ("## user\nu\n## system\ns", "## system\ns", "## system\n\n## user\nu"):
        with pytest.raises(PromptError, match="prompt 'demo'"):
            Prompt.parse("demo", bad)


def test_prompt_digest_covers_every_prompt_file():
    folder = files("navprobe.reasoning") / "prompts"
    names = sorted(p.name for p in folder.iterdir() if p.name.endswith(".md"))
    assert names == sorted(f"{role}.md" for role in ROLES)
    digest = hashlib.sha256()
    for name in names:
        digest.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    assert prompt_digest() == digest.hexdigest()


# -- text-only roles ------------------------------------------------------------------------
def test_initial_agenda_is_text_only_and_parsed(server, reasoner):
    server.script(reply({"subgoals": CLAUSES}))
    result = reasoner.initial_agenda(AgendaContext(INSTRUCTION))
    assert result.reply == InitialAgendaReply(subgoals=CLAUSES)
    (request,) = server.requests
    assert image_sizes(request) == [] and INSTRUCTION in text(request)
    assert "Add nothing" in text(request, "system")
    assert request.body["response_format"]["json_schema"]["name"] == "InitialAgendaReply"


def test_landmark_categories_name_kind_goal_and_target(server, reasoner):
    server.script(reply({"categories": ["chair", "table"]}))
    ctx = CategoriesContext("find a chair and stop close to it", "objectnav", "chair")
    result = reasoner.landmark_categories(ctx)
    assert result.reply == LandmarkCategoriesReply(categories=["chair", "table"])
    user = text(server.requests[0])
    assert "Task kind: objectnav" in user and "Target category: chair" in user
    assert image_sizes(server.requests[0]) == []


def test_ekm_is_text_only_with_the_consolidation_record(server, reasoner, scene):
    workspace = Workspace()
    probed(scene, workspace, ("n0", "rgb"))
    workspace.conclude("n0 shows the desk by the window")
    record = ekm_context(workspace, scene.knowledge)
    op = {"op": "add", "ref": "n0", "content": "a desk stands by the window"}
    server.script(reply({"ops": [op]}))
    ctx = EkmContext(scene.node, record, ["n0"], workspace)
    result = reasoner.ekm(ctx, check=lambda _r: None)
    assert result.ok and result.reply == EkmReply.model_validate({"ops": [op]})
    user = text(server.requests[0])
    assert record in user and "Refs you may change: n0" in user
    assert image_sizes(server.requests[0]) == []


# -- roles with images ----------------------------------------------------------------------
def test_place_memory_attaches_the_four_views_with_captions(server, reasoner, scene):
    sentences = {"place": "a bedroom", **{d: f"the {d} view" for d in DIRECTIONS}}
    server.script(reply(sentences))
    result = reasoner.place_memory(PlaceContext(scene.node, scene.rgb, scene.detections))
    assert result.reply == PlaceMemoryReply(**sentences)
    request = server.requests[0]
    assert image_sizes(request) == [VIEW_SIZE] * 4
    user = text(request)
    assert f"image 1: {scene.node} front" in user and f"image 4: {scene.node} right" in user
    det = scene.detections[0]
    assert f"{DIRECTIONS[det.view]}: " in user and f"{det.category} {det.score:.2f}" in user


def test_executive_reads_task_state_and_index_with_the_current_views(server, reasoner, scene):
    server.script(reply(QUIET))
    ctx = executive_ctx(scene)
    result = reasoner.executive(ctx, check=lambda _r: None)
    assert result.reply == ExecutiveReply.model_validate(QUIET)
    request = server.requests[0]
    assert image_sizes(request) == [VIEW_SIZE] * 4  # nothing inspected: no BEV
    user = text(request)
    for part in (ctx.task_state.render(), scene.index.text(), ctx.workspace.text()):
        assert part in user
    assert "Retrieval allowed: yes (6 of 6 rounds left)" in user
    assert "Terminal check: no" in user and f"image 1: current view {scene.node} front" in user
    assert "Evidence retrieved in the previous round:\nnone" in user


def test_evidence_is_attached_once_then_only_the_inspected_bev(server, reasoner, scene):
    workspace = Workspace()
    batch = probed(scene, workspace, ("n0", "rgb"), ("e0", "trajectory"))
    bev, drawn = workspace.bev(scene.graph, scene.occupancy)
    ctx = executive_ctx(scene, round=1, workspace=workspace, evidence=batch, inspected_bev=bev,
                        inspected=drawn)  # fmt: skip
    conclusion = {"answer": "the desk is in n0's left view", "supporting_refs": ["n0"],
                  "unknown": ""}  # fmt: skip
    server.script(reply({**QUIET, "conclusion": conclusion}), reply(QUIET))
    result = reasoner.executive(ctx, check=lambda _r: None)
    assert result.reply.conclusion == Conclusion(**conclusion)
    first = server.requests[0]
    evidence = [own_size(im.image) for im in batch.images]  # drawn legible, not shrunk
    assert len(evidence) == 5
    assert image_sizes(first) == [*[VIEW_SIZE] * 4, *evidence, legible_size(bev)]
    user = text(first)
    assert batch.text() in user and workspace.text() in user
    assert f"image 1: current view {scene.node} front" in user  # the decision's opening
    assert f"image 1: retrieved {batch.images[0].label} (n0.rgb)" in user  # this round's
    assert f"image 6: {INSPECTED_BEV}" in user

    workspace.conclude(conclusion["answer"])
    reasoner.executive(replace(ctx, round=2, evidence=None), check=lambda _r: None)
    second = server.requests[1]
    earlier = second.body["messages"][: len(first.body["messages"])]
    assert earlier == first.body["messages"]  # the conversation goes on: same prefix
    answer = second.body["messages"][len(earlier)]
    assert answer["role"] == "assistant" and json.loads(answer["content"])["conclusion"]
    new = second.body["messages"][-1]["content"]
    said = "\n".join(p["text"] for p in new if p["type"] == "text")
    assert [p["type"] for p in new].count("image_url") == 1  # the BEV only: no evidence again
    assert conclusion["answer"] in said and batch.text() not in said
    assert said.startswith("Round 2 of decision 1.")


def test_a_new_decision_opens_a_new_conversation(server, reasoner, scene):
    server.script(reply(QUIET), reply(QUIET))
    reasoner.executive(executive_ctx(scene), check=lambda _r: None)
    reasoner.executive(executive_ctx(scene, decision=2), check=lambda _r: None)
    roles = [[m["role"] for m in r.body["messages"]] for r in server.requests]
    assert roles == [["system", "user"], ["system", "user"]]


def test_full_graph_preloads_every_field_and_no_task_state_keeps_nothing(server, reasoner, scene):
    full = Retriever(scene.graph, scene.index, scene.occupancy).full_graph()
    preloaded = [im.image for im in full.images]
    ctx = executive_ctx(
        scene, task_state=None, index_text=full.text, can_retrieve=False, preload=full,
    )  # fmt: skip
    server.script(reply(QUIET))
    assert reasoner.executive(ctx, check=lambda _r: None).ok
    request = server.requests[0]
    assert image_sizes(request) == [*(own_size(im) for im in preloaded), *[VIEW_SIZE] * 4]
    user = text(request)
    assert full.text in user and "Retrieval allowed: no" in user
    assert "Task state:\nnot kept" in user


def _skill_ctx(scene, **kw) -> SkillContext:
    views = draw_views(scene.views, [], scene.visited())
    conclusion = Conclusion(answer="the desk was passed", supporting_refs=["e0"], unknown="")
    state = TaskState.for_vln(INSTRUCTION, CLAUSES, "n0")
    fields = dict(
        goal=INSTRUCTION, kind="vln", decision=1, node_id=scene.node, pose=scene.pose,
        floor=0, task_state=state, assessment="Leave the bedroom.", conclusions=[conclusion],
        views=views, current=scene.current(scene.visited()), inspected=[], bev=None,
        bev_twin=None, candidates=scene.candidates, detections=scene.detections,
        places=place_marks(scene.graph),
    )  # fmt: skip
    return SkillContext(**{**fields, **kw})


def test_skill_policy_sees_labelled_views_and_the_executive_output(server, reasoner, scene):
    ctx = _skill_ctx(scene)
    server.script(reply({"action": GO}))
    result = reasoner.skill_policy(ctx, check=lambda _r: None)
    assert result.reply == SkillReply.model_validate({"action": GO})
    request = server.requests[0]
    assert image_sizes(request) == [VIEW_SIZE] * 4  # nothing retrieved: no BEV
    user = text(request)
    assert ctx.task_state.render() in user and "Leave the bedroom." in user
    assert "- the desk was passed (refs: e0; unknown: nothing)" in user
    assert f"image 1: current view {scene.node} front" in user and "image 5" not in user
    assert "Inspected in this decision: none (memory was not retrieved" in user
    assert "Visited places: n0 (floor 0, " in user and f"{scene.node} (floor 0, current)" in user
    assert f"Reachable waypoints: {len(scene.candidates)} (visible per view: front " in user


def test_skill_policy_sees_the_inspected_bev_once_the_decision_retrieved(server, reasoner, scene):
    workspace = Workspace()
    probed(scene, workspace, ("n0", "rgb"), ("e0", "trajectory"))
    bev, drawn = workspace.bev(scene.graph, scene.occupancy)
    ctx = _skill_ctx(scene, inspected=list(workspace.inspected), bev=bev, bev_twin=drawn)
    server.script(reply({"action": GO}))
    assert reasoner.skill_policy(ctx, check=lambda _r: None).ok
    request = server.requests[0]
    assert image_sizes(request) == [*[VIEW_SIZE] * 4, legible_size(bev)]  # as the executive's
    user = text(request)
    assert f"image 5: {INSPECTED_BEV}" in user
    assert "Inspected in this decision: n0, e0 (on the attached BEV:" in user


def test_grounder_lists_candidates_per_view_and_parses_a_label_or_none(server, reasoner, scene):
    views = draw_views(scene.views, scene.candidates)
    bev, twin = draw_bev_twin(scene.occupancy, scene.candidates)
    action = GoToWaypoint(**GO)
    wm = WorkingMemory()
    wm.add("grounding", "GoToWaypoint at n0: no waypoint fits: label 7 is behind a wall")
    ctx = GroundContext(action, scene.candidates, views, bev, twin, scene.pose, wm)
    server.script(reply({"reason": "the door", "view": "front", "label": 1}),
                  reply({"reason": "x", "view": None, "label": None}))  # fmt: skip
    assert reasoner.grounder(ctx, check=lambda _r: None).reply == GrounderReply(
        reason="the door", view="front", label=1
    )
    assert reasoner.grounder(ctx, check=lambda _r: None).reply.label is None
    request = server.requests[0]
    assert image_sizes(request) == [VIEW_SIZE] * 4 + [legible_size(bev)]
    user = text(request)
    first = scene.candidates[0]
    seen = ", ".join(DIRECTIONS[k] for k in sorted(first.pixels))
    assert f"{first.label}: {seen}; {first.path_length:.1f} m; {first.source}" in user
    assert action.model_dump_json() in user and "label 7 is behind a wall" in user
    front = ", ".join(str(c.label) for c in scene.candidates if 0 in c.pixels) or "none"
    assert f"image 1: current view front (labels {front})" in user


# -- faults through the executive -----------------------------------------------------------
def test_an_invalid_task_state_op_gets_validation_feedback_then_the_fix(server, reasoner, scene):
    fly = {**QUIET, "task_ops": [{"op": "fly", "subgoal_id": "sg1"}]}
    done = {**QUIET, "task_ops": [{"op": "complete", "subgoal_id": "sg1", "result": "left"}]}
    server.script(reply(fly), reply(done))
    result = reasoner.executive(executive_ctx(scene), check=lambda _r: None)
    assert kinds(result) == ["validation", None] and result.reply.task_ops[0].op == "complete"
    messages = server.requests[1].body["messages"]
    assert json.loads(messages[-2]["content"]) == fly
    assert "rejected (validation error): task_ops.0" in messages[-1]["content"]
    assert "'fly'" in messages[-1]["content"]
    assert image_sizes(server.requests[1]) == [VIEW_SIZE] * 4  # the images are kept


def test_a_ref_refused_by_the_check_is_fed_back_then_corrected(server, reasoner, scene):
    def check(r: ExecutiveReply) -> str | None:
        refs = {item.ref for item in r.retrieval.items} if r.retrieval else set()
        return "unknown ref n9; valid refs: n0-n1, e0" if "n9" in refs else None

    def asking(ref: str) -> dict:
        items = [{"ref": ref, "fields": ["rgb"]}]
        return {**QUIET, "retrieval": {"query": "where is the desk?", "items": items}}

    server.script(reply(asking("n9")), reply(asking("n0")))
    result = reasoner.executive(executive_ctx(scene), check=check)
    assert kinds(result) == ["check", None] and result.reply.retrieval.items[0].ref == "n0"
    feedback = server.requests[1].body["messages"][-1]["content"]
    assert "rejected (check error): unknown ref n9; valid refs: n0-n1, e0" in feedback


def test_a_truncated_reply_is_retried_with_more_tokens(server, reasoner, scene):
    server.script(reply('{"conclusion": null, "assess', finish_reason="length"), reply(QUIET))
    result = reasoner.executive(executive_ctx(scene), check=lambda _r: None)
    assert kinds(result) == ["truncated", None] and result.ok
    assert [r.body["max_tokens"] for r in server.requests] == [256, 512]


def test_three_invalid_replies_end_in_an_error_not_an_exception(server, reasoner, scene):
    server.script(reply("no json here"), reply({**QUIET, "terminal": "maybe"}), reply(QUIET))
    result = reasoner.executive(executive_ctx(scene), check=lambda _r: "unknown subgoal sg9")
    assert not result.ok and result.reply is None
    assert kinds(result) == ["json", "validation", "check"]
    assert result.error.startswith("executive: no valid reply in 3 attempts; last check: unknown")
    assert len(server.requests) == 3


@pytest.mark.parametrize("role", ["executive", "skill_policy"])
def test_the_objectnav_rules_include_the_authors_glass_and_visibility_rules(role):
    prompt = load_prompt(role)
    text = " ".join((prompt.system + prompt.user).split())
    assert "seen through glass" in text and "a cue for where to search" in text
    assert "Seeing the target" in text and "about 1 m away" in text
