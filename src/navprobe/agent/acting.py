"""Act: consolidate (EKM), choose a skill, ground it on a labelled waypoint, execute it.

GoToWaypoint and VerticalMove are grounded on FSS candidates (one grounder call; "none
fits" is feedback for the executive) and executed with the environment's `move_to`; Stop moves close
to its objective (grounded on stop candidates) or stays. The decision loop
(`agent/loop.py`) handles Backtrack (a switch of the planning viewpoint), grounding
feedback and the terminal check.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from navprobe.agent.config import AgentConfig
from navprobe.agent.executive import place_marks, place_views
from navprobe.agent.stairs import StairMove, StairRegion, climb, merged
from navprobe.agent.state import EpisodeMemory, Place, StepRecord
from navprobe.agent.trace import pose_row
from navprobe.core.observation import DIRECTIONS
from navprobe.envs.base import Environment
from navprobe.mapping.fss import (
    Candidate,
    CandidateSearch,
    sample_candidates,
    sample_stop_candidates,
)
from navprobe.mapping.overlays import BevEdge, BevTwin, draw_bev_twin, draw_views
from navprobe.memory.bev_overview import bev_overview_twin
from navprobe.memory.ekm import apply_operations, ekm_context
from navprobe.memory.evidence_records import as_xyz_points, path_points
from navprobe.memory.retrieval import Workspace
from navprobe.memory.working_memory import WorkingMemory
from navprobe.reasoning.contexts import EkmContext, GroundContext, SkillContext
from navprobe.reasoning.reasoner import Reasoner
from navprobe.reasoning.roles import Backtrack, EkmReply, GrounderReply, SkillReply, Stop

STAIR_MARGIN_M = 0.3  # a VerticalMove candidate this close to the stair region is on it


class Bev(NamedTuple):
    """A drawn BEV and the twin of what it draws."""

    image: np.ndarray
    twin: BevTwin


def consolidate(mem: EpisodeMemory, node_id: str, reasoner: Reasoner, step: StepRecord,
                ws: Workspace) -> None:  # fmt: skip
    """EKM once at the end of a decision with retrieval: knowledge ops on the refs its
    workspace `ws` retrieved, from the rounds' conclusions (text only)."""
    if not ws.rounds:
        return
    retrieved = list(ws.inspected)
    known = {ref: mem.knowledge.items(ref) for ref in retrieved}
    ctx = EkmContext(node_id, ekm_context(ws, mem.knowledge), retrieved, ws, known)

    def check(reply: EkmReply) -> str | None:
        trial = mem.knowledge.copy()
        result = apply_operations(trial, reply.ops, retrieved, node_id)
        return None if result.ok else result.error

    result = step.calls(reasoner.ekm(ctx, check))
    if result.ok:
        applied = apply_operations(mem.knowledge, result.reply.ops, retrieved, node_id)
        step.ekm_ops += [{"op": line} for line in (*applied.applied, *applied.skipped)]
    else:
        step.ekm_ops.append({"error": result.error})


@dataclass
class SkillChoice:
    reply: SkillReply | None
    candidates: list[Candidate]
    labelled: list[np.ndarray]
    bev: Bev
    error: str | None = None


def choose_skill(mem: EpisodeMemory, place: Place, decision: int, assessment: str,
                 conclusions, reasoner: Reasoner, step: StepRecord, wm: WorkingMemory,
                 stored: bool = False, anchors: Sequence[str] = ()) -> SkillChoice:  # fmt: skip
    """The skill policy's action at `place` (a stored place after a Backtrack switch:
    `stored`), with the candidates sampled there; `anchors` are the places a Backtrack
    may switch to. When every candidate lies near a visited place (an explored
    neighbourhood), they are kept rather than leaving no waypoint at all (the trace
    says `candidates_near_visited`)."""
    node = mem.graph.nodes[place.node_id]
    visited = {n: p.pose.position for n, p in mem.graph.nodes.items() if n != place.node_id}
    search = CandidateSearch(mem.occupancy, place.views, node.pose)
    cands = search.candidates(visited)
    if not cands and visited:
        cands = search.candidates()
        step.data["candidates_near_visited"] = bool(cands)
    boxes: dict[int, list] = {}
    for det in node.detections:
        boxes.setdefault(det.view, []).append((det.landmark_id, det.box))
    labelled = draw_views(place.views, cands, visited, boxes)
    shown = inspected_bev(mem)
    places = place_marks(mem.graph)
    step.data["candidates"] = [{"label": c.label, "source": c.source,
                                "position": c.position} for c in cands]  # fmt: skip
    stairs = any(d.category == "stairs" for d in place.detections)  # in the current views
    ctx = SkillContext(
        goal=mem.goal, kind=mem.kind, decision=decision, node_id=place.node_id, pose=node.pose,
        floor=node.floor, task_state=mem.task_state, assessment=assessment,
        conclusions=list(conclusions), views=draw_views(place.views, [], visited, boxes,
                                                        copy=False),
        current=place_views(mem.graph, place, visited),
        inspected=shown.twin.refs() if shown else [],
        bev=shown.image if shown else None, bev_twin=shown.twin if shown else None,
        candidates=cands, detections=place.detections, places=places, stairs_visible=stairs,
        working_memory=wm, stored=stored, anchors=list(anchors),
    )  # fmt: skip
    result = step.calls(reasoner.skill_policy(ctx, _skill_check(mem, anchors)))
    return SkillChoice(result.reply, cands, labelled, _bev(mem, place, cands), result.error)


def _skill_check(mem: EpisodeMemory, anchors: Sequence[str]):
    """Refuse a Backtrack to a place that is not an anchor now, and unknown subgoals."""

    def check(reply: SkillReply) -> str | None:
        a = reply.action
        if isinstance(a, Backtrack) and a.anchor_node_id not in anchors:
            allowed = ", ".join(anchors) or "none (no switch is left in this decision)"
            return (f"Backtrack to {a.anchor_node_id!r} is not possible now; anchors: "
                    f"{allowed}")  # fmt: skip
        sg = getattr(a, "subgoal_id", None)
        active = mem.task_state.active_ids() if mem.task_state is not None else []
        if sg is not None and active and sg not in active:
            return f"unknown subgoal_id {sg!r}; active: {', '.join(active)}"
        return None

    return check


@dataclass
class Grounded:
    """The grounder's pick, or why no candidate fits (the feedback for the executive)."""

    candidate: Candidate | None
    feedback: str = ""


def ground(mem: EpisodeMemory, place: Place, action, candidates: list[Candidate],
           labelled, bev, reasoner: Reasoner, cfg: AgentConfig, step: StepRecord,
           wm: WorkingMemory, stored: bool = False) -> Grounded:  # fmt: skip
    """The candidate the grounder picks for `action` among those sampled at `place` (a
    stored place after a Backtrack switch: `stored`), or the feedback why none fits."""
    if not candidates:
        step.data.setdefault("grounding", []).append({"error": "no candidates"})
        return Grounded(None, "no reachable waypoint is visible from this place")
    labels = {c.label: c for c in candidates}
    ctx = GroundContext(action, candidates, labelled, bev.image, bev.twin, mem.occupancy.pose,
                        wm, place.node_id if stored else None)  # fmt: skip

    def check(reply: GrounderReply) -> str | None:
        return label_problem(reply, labels)

    result = step.calls(reasoner.grounder(ctx, check))
    if result.ok and result.reply.label is not None:
        r = result.reply
        step.data.setdefault("grounding", []).append(
            {"label": r.label, "view": r.view, "reason": r.reason}
        )
        return Grounded(labels[r.label])
    # "none fits" goes back to the executive at once, as feedback (a failed call ends
    # the episode: the decision loop sees the error)
    failure = result.error or f"no waypoint fits: {result.reply.reason}"
    step.data.setdefault("grounding", []).append({"failure": failure})
    return Grounded(None, failure)


def label_problem(reply: GrounderReply, labels: dict[int, Candidate]) -> str | None:
    """Why a grounder reply is refused: a label not shown, or not seen in the view it
    names (the label must agree with the stated direction)."""
    if reply.label is None:
        return None
    if reply.label not in labels:
        return f"label {reply.label} is not shown; labels: {', '.join(map(str, labels))}"
    if reply.view is None:
        return "view is required with a label: the view the waypoint is seen in, or bev"
    seen = sorted(labels[reply.label].pixels)
    if reply.view != "bev" and DIRECTIONS.index(reply.view) not in seen:
        where = ", ".join(DIRECTIONS[k] for k in seen) or "only the BEV"
        return f"label {reply.label} is not in the {reply.view} view (it is seen in: {where})"
    return None


def stop_candidates(mem: EpisodeMemory, place: Place) -> tuple[list[Candidate], list, Bev]:
    node = mem.graph.nodes[place.node_id]
    cands = sample_stop_candidates(mem.occupancy, place.views, node.pose)
    return cands, draw_views(place.views, cands), _bev(mem, place, cands)


def stair_candidates(mem: EpisodeMemory, place: Place, region: StairRegion | None,
                     step: StepRecord) -> tuple[list[Candidate], list, Bev]:  # fmt: skip
    """Candidates for a VerticalMove: sampled with the stair region traversable, and only
    those on it (within `STAIR_MARGIN_M`) when there are any; else the ordinary ones
    (the trace's `stair_candidates` says which). Relabelled 1..N."""
    node = mem.graph.nodes[place.node_id]
    extra = region.mask if region is not None else None
    cands = sample_candidates(mem.occupancy, place.views, node.pose, None, None, extra)
    on = [c for c in cands if region is not None
          and region.contains(mem.occupancy, c.position, STAIR_MARGIN_M)]  # fmt: skip
    step.data["stair_candidates"] = len(on)
    if on:
        cands = [replace(c, label=k) for k, c in enumerate(on, start=1)]
    elif not cands:
        visited = {n: p.pose.position for n, p in mem.graph.nodes.items() if n != place.node_id}
        cands = sample_candidates(mem.occupancy, place.views, node.pose, visited)
    boxes: dict[int, list] = {}
    for det in node.detections:
        boxes.setdefault(det.view, []).append((det.landmark_id, det.box))
    step.data["candidates_vertical"] = [{"label": c.label, "source": c.source,
                                         "position": c.position} for c in cands]  # fmt: skip
    return cands, draw_views(place.views, cands, None, boxes), _bev(mem, place, cands)


def inspected_bev(mem: EpisodeMemory) -> Bev | None:
    """The skill policy's BEV: the cumulative BEV of the entities the decision's executive
    inspected (as the executive saw it), or None when it inspected nothing (NAVPROBE_SPEC
    section 6: no BEV without retrieval)."""
    if not mem.inspected:
        return None
    return Bev(*bev_overview_twin(mem.graph, mem.occupancy, mem.inspected))


def _bev(mem: EpisodeMemory, place: Place, cands: Sequence[Candidate]) -> Bev:
    """The grounder's BEV: the candidates over the planning place, the landmarks in its
    views and the entities the decision inspected (nodes, landmarks, edges' paths with
    their end places). Nothing else of memory is drawn: what was not retrieved stays
    off the map, as for the skill policy."""
    g = mem.graph
    edges = [g.edges[r] for r in mem.inspected if r in g.edges]
    ends = [n for e in edges for n in (e.source, e.target)]
    nodes = [place.node_id, *(r for r in mem.inspected if r in g.nodes), *ends]
    lm_ids = [d.landmark_id for d in g.nodes[place.node_id].detections]
    lm_ids += [r for r in mem.inspected if r in g.landmarks]
    lms = {r: g.landmarks[r] for r in dict.fromkeys(lm_ids) if r in g.landmarks}
    drawn = [BevEdge(e.edge_id, e.source, e.target, as_xyz_points(path_points(e))) for e in edges]
    return Bev(*draw_bev_twin(
        mem.occupancy, cands, {n: g.nodes[n].pose.position for n in dict.fromkeys(nodes)},
        [(r, lm.position) for r, lm in lms.items()], {r: lm.category for r, lm in lms.items()},
        drawn,
    ))  # fmt: skip


def climb_stairs(env: Environment, mem: EpisodeMemory, move: StairMove,
                 region: StairRegion | None, axis: np.ndarray, summary: dict,
                 cfg: AgentConfig) -> StairMove:  # fmt: skip
    """After a VerticalMove's approach (`mem.last_outcome`, its trace `summary`), climb
    on to the next landing; the approach and the climb become one move in memory and in
    `summary` (actions, reached, truncated, frame_ids, path)."""
    approach = mem.last_outcome
    at = approach.path[-1].xyz if approach and approach.path else env_position(mem)
    climb(lambda p, n: env.move_to(p, n), move, at, region, axis, cfg)
    new_ids = tuple(mem.store.add_frame(f) for o in move.outcomes for f in o.frames)
    mem.last_outcome = merged([approach, *move.outcomes], move.climbed)
    mem.last_frame_ids = (*mem.last_frame_ids, *new_ids)
    summary.update(reached=move.climbed, actions=mem.last_outcome.actions,
                   truncated=mem.last_outcome.truncated, frame_ids=list(mem.last_frame_ids),
                   path=[pose_row(p) for p in mem.last_outcome.path])  # fmt: skip
    return move


def env_position(mem: EpisodeMemory) -> np.ndarray:
    """The latest pose the map integrated (the place's), when a move made no action."""
    return mem.occupancy.pose.xyz


def execute_move(env: Environment, mem: EpisodeMemory, target, cfg: AgentConfig) -> dict:
    """Walk to a world point, storing the move's frames at once; the move becomes
    `mem.last_outcome`. Returns its summary for the trace: reached, actions, truncated,
    the stored `frame_ids` and the `path` (pose rows after each action)."""
    outcome = env.move_to(tuple(float(v) for v in target), cfg.move_max_actions)
    mem.last_outcome = outcome
    mem.last_frame_ids = tuple(mem.store.add_frame(f) for f in outcome.frames)
    return {"reached": outcome.reached, "actions": outcome.actions,
            "truncated": outcome.truncated, "frame_ids": list(mem.last_frame_ids),
            "path": [pose_row(p) for p in outcome.path]}  # fmt: skip


def is_stop(reply: SkillReply | None) -> bool:
    return reply is not None and isinstance(reply.action, Stop)
