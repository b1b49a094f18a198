"""Executive rounds of one decision: assess, probe memory, conclude, revise the agenda.

Up to `r_max` retrieval rounds per decision, shared by every executive run of the
decision (the terminal check, the first assessment, each reassessment): one workspace,
one cumulative BEV, one budget (`DecisionProbe`). Each batch of evidence is attached to
the next call only, which must state a conclusion first. At the budget limit the last batch is still
interpreted. Task-state operations are validated on a copy (the check) and applied
all-or-nothing; "done" is refused while subgoals remain active after them. Every round
writes what it did (assessment, task operations, retrieval, conclusion) to the
decision's working memory, which the later rounds read.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navprobe.agent.config import AgentConfig
from navprobe.agent.state import EpisodeMemory, PendingStop, Place, StepRecord
from navprobe.mapping.overlays import draw_path, draw_views, marked_nodes
from navprobe.memory.evidence_images import camera_pose
from navprobe.memory.evidence_records import path_points
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import MemoryIndex, build_index
from navprobe.memory.retrieval import FullGraphContext, Retriever, Workspace
from navprobe.memory.task_state import TaskState
from navprobe.memory.working_memory import WorkingMemory
from navprobe.reasoning.contexts import ExecutiveContext, PlaceMark, PlaceViews, SeenObject
from navprobe.reasoning.reasoner import Reasoner
from navprobe.reasoning.roles import Conclusion, ExecutiveReply


@dataclass
class ExecutiveOutcome:
    assessment: str = ""
    conclusions: list[Conclusion] = field(default_factory=list)
    terminal: str | None = None
    missing: list[str] = field(default_factory=list)
    error: str | None = None


@dataclass
class DecisionProbe:
    """One decision's retrieval: the memory index at its place, the retriever, the one
    workspace (rounds, cumulative BEV, budget of `r_max` rounds) every executive run of
    the decision shares, the full_graph preload, and the executive calls made so far."""

    index: MemoryIndex
    retriever: Retriever
    workspace: Workspace
    preload: FullGraphContext | None = None
    calls: int = 0

    @classmethod
    def open(cls, mem: EpisodeMemory, place: Place, cfg: AgentConfig) -> DecisionProbe:
        index = build_index(mem.graph, mem.knowledge, place.node_id, geometry=cfg.index_geometry)
        retriever = Retriever(mem.graph, index, mem.occupancy, max_images=cfg.max_evidence_images)
        preload = retriever.full_graph() if cfg.ablation == "full_graph" else None
        return cls(index, retriever, Workspace(max_rounds=cfg.r_max), preload)


def make_check(ctx: ExecutiveContext, retriever: Retriever):
    """The semantic check of an executive reply against the agent's state."""

    def check(reply: ExecutiveReply) -> str | None:
        problems = []
        if ctx.evidence is not None and reply.conclusion is None:
            problems.append("conclusion is required: interpret the evidence retrieved last round")
        if reply.retrieval is not None:
            if not ctx.can_retrieve:
                problems.append("retrieval is not available now; set retrieval to null")
            elif (p := retriever.problem(reply.retrieval)) is not None:
                problems.append(p)
        if ctx.terminal_check and reply.terminal is None:
            problems.append("terminal must be 'done' or 'continue' in a terminal check")
        if not ctx.terminal_check and reply.terminal is not None:
            problems.append("terminal must be null outside a terminal check")
        problems += _ops_problem(ctx.task_state, reply, ctx.node_id)
        return "; ".join(problems) or None

    return check


def _ops_problem(state: TaskState | None, reply: ExecutiveReply, node_id: str) -> list[str]:
    if state is None:
        return ["task_ops must be empty (no task state)"] if reply.task_ops else []
    trial = state.model_copy(deep=True)
    result = trial.apply(reply.task_ops, node_id)
    if not result.ok:
        return [f"task_ops rejected: {result.error}"]
    active = trial.active_ids()
    if reply.terminal == "done" and active:
        return [f"terminal 'done' is refused while subgoals remain active ({', '.join(active)}): "
                "complete or abandon them in task_ops, or answer 'continue'"]  # fmt: skip
    return []


def run_executive(
    mem: EpisodeMemory, place: Place, decision: int, reasoner: Reasoner, cfg: AgentConfig,
    step: StepRecord, wm: WorkingMemory, probe: DecisionProbe,
    terminal: PendingStop | None = None, view: Place | None = None,
) -> ExecutiveOutcome:  # fmt: skip
    """The executive's rounds at the robot's `place`, on the decision's `probe` (its
    rounds left); task-state changes are applied to `mem`.

    With `terminal`, these rounds are the terminal check of a pending Stop, on the
    fresh views of `place` (the approach's endpoint). With `view`, a visited place
    switched to by Backtrack, they reassess on its stored views (the robot has not
    moved: task operations still name `place`)."""
    workspace, out, evidence = probe.workspace, ExecutiveOutcome(), None
    shown = view or place
    views, twin = executive_views_twin(mem, shown)
    for _ in range(workspace.rounds_left + 1):
        ctx = _context(mem, shown, views, twin, decision, probe, evidence, cfg, terminal, wm,
                       view is not None)  # fmt: skip
        probe.calls += 1
        step.data.setdefault("executive_context", []).append(context_size(ctx))
        result = step.calls(reasoner.executive(ctx, make_check(ctx, probe.retriever)))
        if not result.ok:
            out.error = f"executive: {result.error}"
            break
        reply = result.reply
        _absorb(mem, place, reply, workspace, out, step, wm)
        if reply.retrieval is None or not ctx.can_retrieve:
            break
        evidence = workspace.probe(probe.retriever, reply.retrieval)
        refs = ", ".join(f"{ref}.{'/'.join(fields)}" for ref, fields in evidence.items)
        wm.add("retrieval", f"asked: {evidence.query} ({refs or 'nothing rendered'})")
        step.retrieval_rounds.append({
            "query": evidence.query, "items": evidence.items, "conclusion": None,
            "images": len(evidence.images),
            "image_ids": [list(im.records) for im in evidence.images],
        })  # fmt: skip
    mem.inspected = mem.graph.refs() if probe.preload else list(workspace.inspected)
    return out


def context_size(ctx: ExecutiveContext) -> dict[str, int]:
    """What a vision model reads in this round: characters of memory text (index and
    workspace, task state) and images (views, evidence, cumulative BEV, preloads)."""
    state = ctx.task_state.render() if ctx.task_state is not None else ""
    evidence = ctx.evidence.images if ctx.evidence is not None else ()
    bev = 1 if ctx.inspected_bev is not None else 0
    preloaded = len(ctx.preload.images) if ctx.preload is not None else 0
    return {
        "chars": len(ctx.index_text) + len(ctx.workspace.text()) + len(state),
        "images": len(ctx.views) + len(evidence) + bev + preloaded,
    }


def _context(mem, place, views, twin: PlaceViews, decision, probe: DecisionProbe, evidence,
             cfg, terminal: PendingStop | None, wm: WorkingMemory,
             stored: bool = False) -> ExecutiveContext:  # fmt: skip
    index, workspace, preload = probe.index, probe.workspace, probe.preload
    can = cfg.retrieval and decision > 0 and workspace.rounds_left > 0 and index.retrievable()
    text = preload.text if preload is not None else index.text()
    pose = mem.graph.nodes[place.node_id].pose
    frames = [mem.store.rgb(f) for f in terminal.frame_ids] if terminal else []
    bev, drawn = workspace.bev(mem.graph, mem.occupancy) if workspace.inspected else (None, None)
    return ExecutiveContext(
        goal=mem.goal, kind=mem.kind, decision=decision, round=probe.calls,
        node_id=place.node_id,
        pose=pose, floor=mem.graph.nodes[place.node_id].floor,
        views=views, detections=place.detections, current=twin,
        task_state=mem.task_state, index=index, index_text=text, workspace=workspace,
        evidence=evidence, can_retrieve=can, terminal_check=terminal is not None,
        working_memory=wm, stop_objective=terminal.objective if terminal else None,
        stop_plan=terminal.plan if terminal else None, stored=stored,
        approach_frames=frames, inspected_bev=bev, inspected=drawn, preload=preload,
    )  # fmt: skip


def executive_views(mem: EpisodeMemory, place: Place) -> list:
    """The place's views as the executive sees them: landmark boxes labelled with their
    refs, markers of the other visited places, and the path of the move that arrived
    here."""
    return executive_views_twin(mem, place)[0]


def executive_views_twin(mem: EpisodeMemory, place: Place) -> tuple[list, PlaceViews]:
    """`executive_views` and their structured twin."""
    node = mem.graph.nodes[place.node_id]
    boxes: dict[int, list] = {}
    for det in node.detections:
        boxes.setdefault(det.view, []).append((det.landmark_id, det.box))
    visited = {n: p.pose.position for n, p in mem.graph.nodes.items() if n != place.node_id}
    images = draw_views(place.views, [], visited, boxes)  # copies: the path goes on them
    arrived = [e for e in mem.graph.edges.values() if e.target == place.node_id]
    path = path_points(arrived[-1]) if arrived else np.zeros((0, 3))
    twin = place_views(mem.graph, place, visited, path)
    return (draw_path(images, place.views, path, copy=False) if arrived else images), twin


def place_views(graph: EpisodicGraph, place: Place, visited: dict | None = None,
                arrived: np.ndarray | None = None) -> PlaceViews:  # fmt: skip
    """The twin of a place's views as drawn: detections with their refs (the boxes), the
    visited places marked (`visited`: id -> position) and the arriving path drawn."""
    node = graph.nodes[place.node_id]
    lms = graph.landmarks
    objects = []
    for k, nd in enumerate(node.detections):
        det = place.detections[k] if k < len(place.detections) else None
        point = det.position if det is not None else lms[nd.landmark_id].position
        where = tuple(float(v) for v in point)
        category = lms[nd.landmark_id].category
        objects.append(SeenObject(nd.landmark_id, category, nd.score, tuple(nd.box), nd.view,
                                  where))  # fmt: skip
    shown = arrived if arrived is not None and len(arrived) >= 2 else ()
    return PlaceViews(
        node_id=node.node_id, floor=node.floor, pose=node.pose,
        cameras=tuple(camera_pose(node, k) for k in range(len(node.obs_ids))),
        objects=tuple(objects), marks=marked_nodes(place.views, visited),
        arrived=tuple(tuple(float(v) for v in p) for p in shown),
    )  # fmt: skip


def _absorb(mem: EpisodeMemory, place: Place, reply: ExecutiveReply, workspace: Workspace,
            out: ExecutiveOutcome, step: StepRecord, wm: WorkingMemory) -> None:  # fmt: skip
    """Apply one reply: conclusion, task-state ops, assessment, terminal answer; each goes
    to the working memory."""
    c = reply.conclusion
    if c is not None and workspace.rounds and workspace.rounds[-1].conclusion is None:
        refs = ", ".join(c.supporting_refs) or "none"
        whole = f"{c.answer} (supporting refs: {refs}; unknown: {c.unknown or 'nothing'})"
        workspace.conclude(whole)  # the EKM and later rounds read all of it
        out.conclusions.append(c)
        step.retrieval_rounds[-1]["conclusion"] = c.model_dump()
        wm.add("conclusion", whole)
    if mem.task_state is not None and reply.task_ops:
        result = mem.task_state.apply(reply.task_ops, place.node_id)
        workspace.updates += [str(ch) for ch in result.changes]
        step.data.setdefault("task_changes", []).extend(str(ch) for ch in result.changes)
        wm.add("task_ops", "; ".join(str(ch) for ch in result.changes))
    out.assessment = reply.assessment
    wm.add("assessment", reply.assessment)
    out.terminal, out.missing = reply.terminal, list(reply.missing_constraints)


def place_marks(graph: EpisodicGraph) -> tuple[PlaceMark, ...]:
    """Every visited place as the visited-places list shows it."""
    return tuple(PlaceMark(n.node_id, n.floor, tuple(float(v) for v in n.pose.position))
                 for n in graph.nodes.values())  # fmt: skip
