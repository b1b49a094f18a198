"""The scripted reasoner retrieves what the past must show (issue 14): on the episodes
written for it (sim/scenarios.py: a landmark passed on one side, a turn after a room,
an ObjectNav target seen early and left behind) it asks memory for the records that
answer its predicates, its conclusions cite the refs it retrieved, and on the route
episodes, without retrieval (`no_retrieval_no_ekm`), the same episode is decided
differently. On `seen_early` both decide alike in the first decisions: the target is in
view at the start and the skill policy's BEV draws every landmark, so the way back to
it does not depend on the executive's retrieval (a finding, kept visible below)."""

from __future__ import annotations

import pytest

from navprobe.agent.config import AgentConfig
from navprobe.agent.loop import NavProbeAgent
from navprobe.agent.runner import run_one
from navprobe.core.camera import CameraConfig
from navprobe.core.trace_file import read_trace
from navprobe.envs.builtin import BuiltinEnv
from navprobe.perception.detector import SensorDetector
from navprobe.reasoning.scripted.reasoner import ScriptedReasoner
from navprobe.sim.scenarios import scenario

CAM = CameraConfig(width=320, height=180)
DECISIONS = 8


def _play(name: str, ablation: str, folder) -> list[dict]:
    agent = NavProbeAgent(ScriptedReasoner(),
                          AgentConfig(ablation=ablation, max_decisions=DECISIONS),
                          lambda c: SensorDetector(c, seed=1))  # fmt: skip
    run_one(BuiltinEnv(camera=CAM), scenario(name), agent, folder, {})
    return [s for s in read_trace(folder) if s["decision"] >= 0]


def _decided(steps: list[dict]) -> list[tuple]:
    """What each decision changed in the task state and the action it took (not its
    assessment text, which names the retrieval it makes)."""
    return [(tuple(s.get("task_changes", [])), s["action"].get("type"),
             str(s["action"].get("arguments"))) for s in steps]  # fmt: skip


@pytest.fixture(scope="module",
                params=["pass_left", "pass_right", "turn_after_room", "seen_early"])  # fmt: skip
def played(request, tmp_path_factory):
    name = request.param
    full = _play(name, "full", tmp_path_factory.mktemp(f"{name}_full"))
    blind = _play(name, "no_retrieval_no_ekm", tmp_path_factory.mktemp(f"{name}_blind"))
    return name, full, blind


def test_the_scripted_reasoner_retrieves_and_cites_what_it_retrieved(played):
    name, full, _ = played
    rounds = [r for s in full for r in s.get("retrieval_rounds", [])]
    assert rounds, f"{name}: no retrieval"
    cited = 0
    for r in rounds:
        refs = {ref for ref, _ in r["items"]}
        if r["conclusion"] is not None:
            supporting = set(r["conclusion"]["supporting_refs"])
            assert supporting and supporting <= refs, (name, r)
            assert any(ref in r["conclusion"]["answer"] for ref in supporting)
            cited += 1
    assert cited >= 1
    # the past is asked for: a move's path or a landmark seen at an earlier place
    fields = {f for r in rounds for _, fs in r["items"] for f in fs}
    assert fields & {"trajectory", "movement_rgb", "rgb", "landmarks"}


def test_without_retrieval_the_same_episode_is_decided_differently(played):
    name, full, blind = played
    assert all(not s.get("retrieval_rounds") for s in blind)
    if name == "seen_early":  # see the module notes
        assert [s["action"].get("type") for s in full] == [s["action"].get("type") for s in blind]
        return
    assert _decided(full) != _decided(blind), name


def test_consolidated_knowledge_is_written_from_what_was_retrieved(played):
    name, full, blind = played
    ops = [op for s in full for op in s.get("ekm_ops", []) if "op" in op]
    assert any("added" in op["op"] for op in ops), name
    assert not any(s.get("ekm_ops") for s in blind)
