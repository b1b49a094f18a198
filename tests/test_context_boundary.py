"""A reasoner knows only what it is shown (reasoning/contexts.py): every context every
role receives on real built-in episodes, for the scripted, the OpenAI (through the local
model server) and the random reasoners, is walked field by field.

(a) No field anywhere in a context (dataclass fields, recursively, lists, tuples and
dicts included) is an episodic graph, a knowledge store, an occupancy map or a record
store. (b) Each structured field is covered by what is rendered for a model: index
entries by the index text, current detections by the detections text, candidates by
the candidate text and the BEV twin, evidence records by the evidence text, the BEV
twins' places by the visited-places list or the workspace's inspected refs."""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from fake_model import ModelServer
from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.envs.builtin import BuiltinEnv
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RecordStore
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.config import BackendConfig, RoleConfig
from navprobe.reasoning.contexts import (
    EkmContext,
    ExecutiveContext,
    GroundContext,
    SkillContext,
)
from navprobe.reasoning.openai_reasoner import (
    OpenAIReasoner,
    _candidate,
    _detections,
    _inspected,
    _landmark_detections,
)
from navprobe.reasoning.random_policy import RandomReasoner
from navprobe.reasoning.roles import ROLES
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.sim.episodes import iter_episodes

CAM = CameraConfig(width=320, height=180)
FORBIDDEN = (EpisodicGraph, EntityKnowledge, OccupancyMap, RecordStore)
ROLE_METHODS = ("initial_agenda", "landmark_categories", "place_memory", "executive", "ekm",
                "skill_policy", "grounder")  # fmt: skip


class Recording:
    """A reasoner that hands every call to `inner` and keeps every context it got."""

    def __init__(self, inner) -> None:
        self.inner, self.contexts = inner, []
        self.name = inner.name
        for role in ROLE_METHODS:
            setattr(self, role, self._wrap(role))

    def _wrap(self, role: str):
        method = getattr(self.inner, role)

        def call(ctx, *args):
            self.contexts.append((role, ctx))
            return method(ctx, *args)

        return call

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


def _play(reasoner, tmp_path, kind: str, seed: int, **cfg) -> list[tuple[str, Any]]:
    recording = Recording(reasoner)
    agent = NavProbeAgent(recording, AgentConfig(**{"max_decisions": 6, **cfg}),
                          lambda c: SensorDetector(c, seed=1))  # fmt: skip
    episode = next(iter_episodes(kind, 1, seed))
    run_one(BuiltinEnv(camera=CAM), episode, agent, tmp_path, {})
    return recording.contexts


@pytest.fixture(scope="module")
def scripted_contexts(tmp_path_factory) -> list[tuple[str, Any]]:
    out = []
    for kind, seed, cfg in (("vln", 3, {}), ("objectnav", 3, {}), ("vln", 5, {"ablation":
                            "full_graph"})):  # fmt: skip
        folder = tmp_path_factory.mktemp(f"scripted_{kind}")
        out += _play(ScriptedReasoner(), folder, kind, seed, **cfg)
    return out


@pytest.fixture(scope="module")
def openai_contexts(tmp_path_factory) -> list[tuple[str, Any]]:
    mp = pytest.MonkeyPatch()
    mp.setenv("NAVPROBE_API_KEY", "test-key")
    role = RoleConfig(model="fake-model", max_tokens=800, timeout_s=20)
    try:
        with ModelServer(stop_at=3) as server:
            config = BackendConfig(roles=dict.fromkeys(ROLES, role), base_url=server.base_url,
                                   structured="json_schema", backoff_base_s=0.0)  # fmt: skip
            reasoner = OpenAIReasoner(OpenAIBackend(config, sleep=lambda s: None))
            try:
                return _play(reasoner, tmp_path_factory.mktemp("openai"), "objectnav", 3,
                             max_decisions=4)  # fmt: skip
            finally:
                reasoner.close()
    finally:
        mp.undo()


@pytest.fixture(scope="module")
def random_contexts(tmp_path_factory) -> list[tuple[str, Any]]:
    return _play(RandomReasoner(2, stop_rate=0.0), tmp_path_factory.mktemp("random"), "vln", 4,
                 max_decisions=4)  # fmt: skip


# -- (a) nothing privileged to memory reaches a reasoner -------------------------------------
def forbidden(value: Any, path: str = "ctx", seen: set[int] | None = None) -> Iterator[str]:
    """The paths of every graph, knowledge store, occupancy map or record store held
    anywhere in `value` (dataclass fields, lists, tuples, sets, dicts, recursively)."""
    seen = set() if seen is None else seen
    if isinstance(value, str | bytes | int | float | bool | np.ndarray) or value is None:
        return
    if id(value) in seen:
        return
    seen.add(id(value))
    if isinstance(value, FORBIDDEN):
        yield f"{path}: {type(value).__name__}"
        return
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from forbidden(getattr(value, f.name), f"{path}.{f.name}", seen)
    elif isinstance(value, dict):
        for k, v in value.items():
            yield from forbidden(k, f"{path}[key]", seen)
            yield from forbidden(v, f"{path}[{k!r}]", seen)
    elif isinstance(value, list | tuple | set | frozenset):
        for i, v in enumerate(value):
            yield from forbidden(v, f"{path}[{i}]", seen)
    elif hasattr(value, "__dict__") and type(value).__module__.startswith("navprobe"):
        for k, v in vars(value).items():  # plain navprobe objects (e.g. pydantic models)
            yield from forbidden(v, f"{path}.{k}", seen)


@pytest.mark.parametrize("which", ["scripted", "openai", "random"])
def test_no_context_holds_a_graph_knowledge_store_map_or_record_store(which, request):
    contexts = request.getfixturevalue(f"{which}_contexts")
    assert len({r for r, _ in contexts}) >= 5  # every role was called (the walk saw them)
    found = [(role, p) for role, ctx in contexts for p in forbidden(ctx)]
    assert found == []


def test_no_context_type_declares_a_field_for_them():
    import navprobe.reasoning.contexts as contexts

    names = ("EpisodicGraph", "EntityKnowledge", "OccupancyMap", "RecordStore")
    mine = [c for c in vars(contexts).values() if getattr(c, "__module__", "") == contexts.__name__]
    declared = [c for c in mine if isinstance(c, type) and dataclasses.is_dataclass(c)]
    assert len(declared) >= 9
    for cls in declared:
        for f in dataclasses.fields(cls):
            assert not any(n in str(f.type) for n in names), f"{cls.__name__}.{f.name}"


def test_the_walk_finds_a_graph_planted_deep_in_a_context(scripted_contexts):
    ctx = next(c for r, c in scripted_contexts if r == "skill_policy")
    graph = EpisodicGraph(RecordStore())
    assert list(forbidden(ctx.candidates)) == []
    planted = dataclasses.replace(ctx, candidates=[*ctx.candidates, {"deep": (graph,)}])
    found = list(forbidden(planted))
    assert any("candidates" in p and "EpisodicGraph" in p for p in found), found
    occupancy = dataclasses.replace(ctx, anchors=[OccupancyMap()])
    assert any("anchors[0]: OccupancyMap" in p for p in forbidden(occupancy))


# -- (b) every structured field is covered by what is rendered -------------------------------
def _has(text: str, ref: str) -> bool:
    return re.search(rf"(?<![\w]){re.escape(str(ref))}(?![\w])", text) is not None


def coverage_problems(role: str, ctx: Any) -> list[str]:
    """What a context holds as data that its rendering (the text a model reads, as the
    OpenAI reasoner renders it) does not show."""
    problems: list[str] = []
    if isinstance(ctx, ExecutiveContext):
        index_text = ctx.index_text
        problems += [f"index entry {r}" for r in ctx.index.entries if not _has(index_text, r)]
        shown = _landmark_detections(ctx.current)
        for o in ctx.current.objects:
            if f"{o.ref} {o.category} {o.score:.2f}" not in shown:
                problems.append(f"current detection {o.ref}")
        problems += [f"mark {r}" for r, _, _ in ctx.current.marks if not _has(index_text, r)]
        if ctx.evidence is not None:
            text = ctx.evidence.text()
            problems += [f"record {f.ref}" for f in ctx.evidence.facts if not _has(text, f.ref)]
            problems += [f"image {im.ref}" for im in ctx.evidence.images if not _has(text, im.ref)]
            for im in ctx.evidence.images:
                for box in im.shows.boxes:
                    if not _has(text, box.ref) and box.ref not in im.label:
                        problems.append(f"box {box.ref} of {im.label}")
        if ctx.inspected is not None:
            text = ctx.workspace.text()
            problems += [f"inspected BEV {r}" for r in ctx.inspected.refs() if not _has(text, r)]
        if ctx.preload is not None:
            problems += [f"preloaded {f.ref}" for f in ctx.preload.facts
                         if not _has(ctx.preload.text, f.ref)]  # fmt: skip
    elif isinstance(ctx, SkillContext):
        shown = _detections(ctx.detections)
        for o in ctx.current.objects:
            if f"{o.category} {o.score:.2f}" not in shown:
                problems.append(f"detection {o.ref}")
        if (ctx.bev is None) != (ctx.bev_twin is None) or (ctx.bev is None) != (not ctx.inspected):
            problems.append("a BEV without its twin, or one without retrieval")
        if ctx.bev_twin is not None:  # the cumulative BEV of what was inspected, listed
            listed = _inspected(ctx.inspected)
            problems += [f"BEV {r}" for r in ctx.bev_twin.refs() if not _has(listed, r)]
            problems += ["BEV candidates"] if ctx.bev_twin.candidates else []
    elif isinstance(ctx, GroundContext):
        listed = "\n".join(_candidate(c) for c in ctx.candidates)
        drawn = {label for label, _ in ctx.bev_twin.candidates}
        for c in ctx.candidates:
            if c.label not in drawn or not re.search(rf"^{c.label}:", listed, re.M):
                problems.append(f"candidate {c.label}")
    elif isinstance(ctx, EkmContext):
        problems += [f"retrieved {r}" for r in ctx.retrieved if not _has(ctx.text, r)]
        for ref, items in ctx.known.items():
            problems += [f"knowledge {k.knowledge_id} of {ref}" for k in items
                         if f"[{k.knowledge_id}] {k.content}" not in ctx.text]  # fmt: skip
    return problems


def _check(contexts: list[tuple[str, Any]], roles: set[str]) -> None:
    assert {r for r, _ in contexts} >= roles, {r for r, _ in contexts}
    for role, ctx in contexts:
        problems = coverage_problems(role, ctx)
        assert problems == [], f"{role}: {problems}"


def test_scripted_contexts_show_all_they_hold(scripted_contexts):
    _check(scripted_contexts, {"executive", "skill_policy", "grounder", "ekm", "place_memory"})
    executive = [c for r, c in scripted_contexts if r == "executive"]
    assert any(c.evidence is not None and c.evidence.facts for c in executive)
    assert any(c.preload is not None and c.preload.facts for c in executive)


def test_openai_contexts_show_all_they_hold(openai_contexts):
    _check(openai_contexts, {"executive", "skill_policy", "grounder", "ekm"})


def test_random_contexts_show_all_they_hold(random_contexts):
    _check(random_contexts, {"executive", "skill_policy", "grounder"})


def test_the_coverage_check_sees_what_is_held_but_not_rendered(scripted_contexts):
    ctx = next(c for r, c in scripted_contexts if r == "executive" and c.evidence is not None
               and c.evidence.facts)  # fmt: skip
    assert coverage_problems("executive", ctx) == []
    entry = next(iter(ctx.index.entries.values()))
    planted = dataclasses.replace(entry, ref="landmark_999")
    index = dataclasses.replace(ctx.index, entries={**ctx.index.entries, "landmark_999": planted})
    held = dataclasses.replace(ctx, index=index)  # the text is still the old index's
    assert "index entry landmark_999" in coverage_problems("executive", held)
    inspected = dataclasses.replace(ctx.inspected, nodes=(*ctx.inspected.nodes,
                                                          ("n99", (0.0, 0.0, 0.0))))  # fmt: skip
    assert "inspected BEV n99" in coverage_problems(
        "executive", dataclasses.replace(ctx, inspected=inspected)
    )


def test_skill_and_grounder_bevs_draw_only_what_the_decision_inspected(scripted_contexts):
    """NAVPROBE_SPEC section 6: the skill policy sees the cumulative BEV of what the
    decision's executive inspected, and no BEV when it inspected nothing; the grounder's
    BEV adds only the candidates, the planning place and the landmarks in its views."""
    inspected: set[str] = set()
    ends: set[str] = set()
    skill, counts = None, {"with BEV": 0, "without": 0}
    for role, ctx in scripted_contexts:
        if role == "executive":
            whole = ctx.preload is not None  # full_graph: everything is shown
            inspected = set(ctx.index.entries) if whole else set(ctx.workspace.inspected)
            edges = [ctx.index.entries[r] for r in inspected if r in ctx.index.entries]
            ends = {n for e in edges if e.kind == "edge" for n in (e.source, e.target)}
        elif role == "skill_policy":
            skill = ctx
            if not inspected:
                assert ctx.bev is None and ctx.bev_twin is None and ctx.inspected == []
                counts["without"] += 1
                continue
            drawn = set(ctx.bev_twin.refs())
            assert inspected <= drawn and drawn - inspected <= ends | inspected, (drawn, inspected)
            counts["with BEV"] += 1
        elif role == "grounder" and skill is not None:
            here = {o.ref for o in skill.current.objects}
            nodes = {r for r, _ in ctx.bev_twin.nodes}
            lms = {r for r, _, _ in ctx.bev_twin.landmarks}
            assert nodes <= inspected | ends | {skill.node_id}, (nodes, inspected)
            assert lms <= inspected | here, (lms, inspected, here)
    assert counts["with BEV"] and counts["without"], counts
