"""The scripted executive for route instructions (VLN).

With a task state it pursues agenda[0], mirrors its findings as predicates, verifies a
confirmed step by retrieval before completing it, abandons a step after `patience`
places, and reopens a completed pass whose landmark is re-estimated off the path.
Without one (`no_task_state`) nothing of its earlier decisions is kept: every decision
it re-establishes its place in the route from memory as shown (`replay`), retrieving
what that needs, and opens its assessment with the tag `[step k/N since n<i>]` that the
skill policy reads.
"""

from __future__ import annotations

import re

from navprobe.memory.task_state import HistoryRecord, OpBase, Subgoal, TaskState
from navprobe.reasoning.contexts import ExecutiveContext
from navprobe.reasoning.roles import ExecutiveReply
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.executive import (
    Draft,
    Log,
    Prober,
    Verdict,
    assemble,
    confirmed_predicates,
    effective_start,
    judge,
    known_of,
)
from navprobe.reasoning.scripted.instruction import (
    Clause,
    detectable,
    parse_clause,
    route_objectives,
)
from navprobe.reasoning.scripted.predicates import EDGE_FIELDS, Finding, assess, pass_content
from navprobe.reasoning.scripted.scene import Scene

STEP = re.compile(r"\[step (\d+)/\d+ since (n\d+)\]")
_LANDMARK = re.compile(r"landmark_\d+")


def vln_executive(ctx: ExecutiveContext, cfg: ScriptedConfig) -> ExecutiveReply:
    scene = Scene(known_of(ctx), ctx.node_id, ctx.pose, cfg)
    probe, log = Prober.of(ctx, cfg, scene.known), Log()
    ops: list[OpBase] = []
    rest: list[Subgoal] = []
    if ctx.task_state is None:
        done = _stateless(ctx, scene, probe, log)
    else:
        draft = Draft.of(ctx.task_state, ctx.node_id)
        _revisit(draft, scene, probe, log)
        if log.request is None:
            _advance(draft, scene, probe, ctx.terminal_check, log)
        ops, rest, done = draft.ops, draft.state.agenda[1:], not draft.state.agenda
    return assemble(ctx, log, ops, done, _active(rest), "the route is not complete")


def outcome(clause: Clause, v: Verdict, terminal: bool, places: int, cfg: ScriptedConfig) -> str:
    """probe (verify first), wait, complete or abandon a step."""
    if v.request is not None:
        return "probe"
    if clause.action == "stop":
        return "complete" if v.ok and terminal else "wait"
    if v.ok:
        return "complete"
    return "abandon" if places >= cfg.patience else "wait"


def _advance(draft: Draft, scene: Scene, probe: Prober, terminal: bool, log: Log) -> None:
    """Work down the agenda while steps are confirmed (or given up)."""
    while draft.state.agenda:
        sg = draft.state.agenda[0]
        clause, start = parse_clause(sg.content), effective_start(draft.state, sg, scene.known)
        query = f"verify {sg.subgoal_id} '{sg.content}'"
        scene.known.needs.clear()
        findings, known = assess(clause, scene, start), confirmed_predicates(sg)
        v = judge(findings, probe, query, partial=clause.action == "stop", known=known,
                  needs=scene.known.needs)  # fmt: skip
        log.judged(f"{sg.subgoal_id} '{sg.content}'", v.findings, v.hold)
        draft.sync(sg.subgoal_id, v.findings, v.hold)
        places = scene.trail(start).places
        match outcome(clause, v, terminal, places, scene.config):
            case "probe":
                log.request = v.request
                return
            case "complete":
                draft.complete(sg.subgoal_id, "; ".join(f.detail for f in v.findings))
                log.notes.append(f"completed {sg.subgoal_id}")
            case "abandon":
                reason = "; ".join(f.detail for f in v.findings if not f.confirmed)
                draft.abandon(sg.subgoal_id, f"not confirmed after {places} places: {reason}")
                log.notes.append(f"abandoned {sg.subgoal_id}")
            case _:
                return


def _revisit(draft: Draft, scene: Scene, probe: Prober, log: Log) -> None:
    """Reopen (after re-inspecting it) the latest completed pass that memory now refutes."""
    for record in _recent_done(draft.state, scene.config):
        finding, needs = _refuted(record, scene)
        sg_id = record.subgoal.subgoal_id
        if finding is None and needs:
            query = f"re-inspect the evidence of {sg_id} '{record.subgoal.content}'"
            request = probe.request_needs(needs, [], query)
            if request is not None:
                log.current = f"re-examining {sg_id}: its landmark is seen again"
                log.request = request
                return
        if finding is None:
            continue
        log.findings.append(finding)
        log.current = f"re-examining {sg_id} '{record.subgoal.content}': {finding.text()}"
        log.request = probe.request(
            [finding], f"re-inspect the evidence of {sg_id}: {finding.content}?"
        )
        if log.request is None:
            draft.reopen(sg_id, 0)
            draft.sync(sg_id, [finding], set())
            log.notes.append(f"reopened {sg_id}: {finding.detail}")
        return


def _recent_done(state: TaskState, cfg: ScriptedConfig) -> list[HistoryRecord]:
    latest: dict[str, HistoryRecord] = {}
    for record in reversed(state.history):
        latest.setdefault(record.subgoal.subgoal_id, record)
    active = set(state.active_ids())
    return [
        r
        for r in latest.values()
        if r.outcome == "done"
        and r.subgoal.subgoal_id not in active
        and r.subgoal.attempt < cfg.max_attempts
    ][: cfg.history_checked]


def _refuted(record: HistoryRecord, scene: Scene) -> tuple[Finding | None, dict]:
    """A finding against a completed pass: its cited landmark is now off the path. A
    cited landmark seen again in the current views (its estimate may have moved) with
    the pass's path or its mean position not shown gives the needs that would show them."""
    s, (start, end) = record.subgoal, record.span
    clause = parse_clause(s.content)
    if clause.action not in ("pass", "go") or clause.negated or end not in scene.known.nodes:
        return None, {}
    r, verb = scene.config.pass_radius_m, "passed" if clause.action == "pass" else "reached"
    t = scene.trail(start, end, ask=False)
    here = {d.landmark_id for d in scene.known.nodes[scene.node_id].detections}
    for ref in _LANDMARK.findall(record.result):
        lm = scene.known.landmarks.get(ref)
        if lm is None or lm.category not in detectable(clause):
            continue
        position = lm.position
        if (position is None or not t.complete) and ref in here:
            needs = {e.edge_id: EDGE_FIELDS for e in t.edges if e.path is None}
            needs |= {ref: ("rgb",)} if position is None else {}
            return None, needs
        if position is None or not t.complete:
            continue
        d, _ = t.nearest(position)
        if d > r + scene.config.reopen_margin_m:
            detail = (
                f"{scene.label(ref)} now {d:.1f} m from the path of {s.subgoal_id} "
                f"({start}->{end}), beyond {r:.1f} m"
            )
            content = pass_content(lm.category, clause, verb, r)
            return Finding(content, False, detail, (ref,), ((ref, ("rgb",)),)), {}
    return None, {}


def _stateless(ctx: ExecutiveContext, scene: Scene, probe: Prober, log: Log) -> bool:
    """Route progress without a task state, tagged `[step k/N since n<i>]` first in the
    notes; whether the route is complete."""
    clauses = [parse_clause(t) for t in route_objectives(ctx.goal)]
    k, start = replay(clauses, scene, probe, log)
    while log.request is None and k < len(clauses):
        clause = clauses[k]
        query = f"verify step {k + 1} '{clause.text}'"
        scene.known.needs.clear()
        findings = assess(clause, scene, start)
        v = judge(findings, probe, query, partial=clause.action == "stop",
                  needs=scene.known.needs)  # fmt: skip
        log.judged(f"step {k + 1} '{clause.text}'", v.findings, v.hold)
        step = outcome(clause, v, ctx.terminal_check, scene.trail(start).places, scene.config)
        if step == "probe":
            log.request = v.request
        if step in ("probe", "wait"):
            break
        log.notes.append(f"step {k + 1} {'done' if step == 'complete' else 'given up'}")
        k, start = k + 1, ctx.node_id
    done = k >= len(clauses)
    log.notes.insert(0, f"[step {k + 1}/{len(clauses)} since {start}]" + " route complete" * done)
    return done


def replay(clauses: list[Clause], scene: Scene, probe: Prober, log: Log) -> tuple[int, str]:
    """The route step (0-based) and its start place, re-established from memory as shown:
    from the first place on, each step is judged as of every later place in the order
    they were made; it was done at the first where it holds (after verification by
    retrieval), or given up at the `patience`-th where it does not (unless records not
    shown could change that: then they are asked for). The first step resolved at no
    earlier place is the current one; a step that asks for records (`log.request`) ends
    the replay there."""
    k, start = 0, next(iter(scene.known.nodes))
    while k < len(clauses) and clauses[k].action != "stop":
        end = _resolved_at(clauses[k], k, scene, start, probe, log)
        if end is None:
            break
        k, start = k + 1, end
    return k, start


def _resolved_at(clause: Clause, k: int, scene: Scene, start: str, probe: Prober,
                 log: Log) -> str | None:  # fmt: skip
    """The earlier place where step `k` (pursued since `start`) was done or given up."""
    order = list(scene.known.nodes)
    later = [n for n in order[order.index(start) + 1 :] if n != scene.node_id]
    label, patience = f"step {k + 1} '{clause.text}'", scene.config.patience
    for places, node in enumerate(later, 1):
        findings = assess(clause, scene.at(node), start)
        held = all(f.confirmed for f in findings)
        if not held and places < patience:
            continue
        query = f"verify {label} as of {node}"
        if held:
            v = judge(findings, probe, query)
        else:  # what was not shown then might change the verdict: ask for it first
            scene.known.needs.clear()
            assess(clause, scene, start)
            v = Verdict(findings, probe.request_needs(scene.known.needs, [], query), set())
        if v.request is not None:
            log.judged(label, findings, v.hold)
            log.request = v.request
            return None
        log.findings += findings
        log.notes.append(f"step {k + 1} {'done' if held else 'given up'} at {node}")
        return node
    return None


def _active(subgoals: list[Subgoal]) -> list[str]:
    return [f"{s.subgoal_id} still active: {s.content}" for s in subgoals]
