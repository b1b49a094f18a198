"""The scripted executive for ObjectNav: search online, verify the target, then stop.

Subgoals are created as the search goes: "explore the frontier towards ...", "inspect
the candidate landmark_k (...)" for a doubtful detection, "stop close to landmark_k
(...)" once verified. A candidate is verified by its retrieved sightings: at least
`min_sightings`, or one at `min_score` or more. Without its record, the index's count
of kept sightings and the scores of the current views are all there is. A target seen
earlier is known from the index (a landmark of its class); where it stands comes back
only through retrieval (its record), or through the skill policy's BEV.
"""

from __future__ import annotations

import re

from navprobe.memory.task_state import OpBase, Subgoal, TaskState
from navprobe.reasoning.contexts import ExecutiveContext
from navprobe.reasoning.roles import ExecutiveReply
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.executive import Draft, Log, Prober, assemble, known_of
from navprobe.reasoning.scripted.instruction import target_category
from navprobe.reasoning.scripted.predicates import Finding
from navprobe.reasoning.scripted.rooms import TARGET_ROOMS, indicators, pretty
from navprobe.reasoning.scripted.scene import Scene

SEARCH = "explore the frontier towards {where} to find a {target}"
INSPECT = "inspect the candidate {label}"
STOP = "stop close to {label}"
_REF = re.compile(r"landmark_\d+")


def kind_of(content: str) -> tuple[str | None, str | None]:
    """(explore | inspect | stop | None, the landmark ref it names) of a subgoal text."""
    ref = _REF.search(content)
    name = next((k for k in ("explore", "inspect", "stop") if content.startswith(k)), None)
    return name, ref.group() if ref else None


def verify(scene: Scene, ref: str, target: str) -> Finding:
    """Whether a candidate's sightings (the retrieved record's, else memory's) suffice."""
    cfg, lm = scene.config, scene.known.landmarks[ref]
    if lm.sightings is not None:
        n, best = len(lm.sightings), max((s for _, _, s in lm.sightings), default=0.0)
    else:
        here = scene.known.nodes[scene.node_id].detections
        n = max(lm.frames, 1)
        best = max((d.score for d in here if d.landmark_id == ref), default=0.0)
    ok = n >= cfg.min_sightings or best >= cfg.min_score
    verdict = "enough" if ok else f"doubtful (< {cfg.min_sightings} and < {cfg.min_score:.2f})"
    detail = f"{scene.label(ref)}: {n} sightings, best score {best:.2f}, {verdict}"
    return Finding(f"{ref} verified as a {pretty(target)}", ok, detail, (ref,), ((ref, ("rgb",)),))


def close_to(scene: Scene, ref: str) -> Finding:
    """The agent within the ObjectNav stop distance of a landmark."""
    r, d = scene.config.objectnav_stop_m, scene.distance(ref)
    detail = f"{scene.label(ref)} {d:.1f} m from the agent"
    return Finding(f"agent within {r:.1f} m of {ref}", d <= r, detail, (ref,))


def lead(scene: Scene, target: str) -> str:
    """Where to search: the nearest unvisited indicator of the target's rooms."""
    wanted = indicators(TARGET_ROOMS.get(target, ()))
    walked = scene.trail(next(iter(scene.known.nodes)), ask=False)
    for lm in sorted(
        (lm for c in wanted for lm in scene.landmarks(c)),
        key=lambda lm: scene.distance(lm.landmark_id, ask=False),
    ):
        d, _ = walked.nearest(scene.position(lm.landmark_id, ask=False))
        if d > scene.config.pass_radius_m:
            return scene.label(lm.landmark_id)
    return "unexplored space"


def objectnav_executive(ctx: ExecutiveContext, cfg: ScriptedConfig) -> ExecutiveReply:
    target = target_category(ctx.task_state.goal if ctx.task_state else ctx.goal)
    scene = Scene(known_of(ctx), ctx.node_id, ctx.pose, cfg)
    probe, log = Prober.of(ctx, cfg, scene.known), Log()
    ops: list[OpBase] = []
    if ctx.task_state is None:
        done = _stateless(scene, probe, target, log)
    else:
        draft = Draft.of(ctx.task_state, ctx.node_id)
        ref = _candidate(draft.state, scene, target)
        stopped = False
        if ref is None:
            _search(draft, scene, target, log)
        else:
            stopped = _pursue(draft, scene, probe, ref, target, ctx.terminal_check, log)
        ops, done = draft.ops, stopped and not draft.state.agenda
    return assemble(ctx, log, ops, done, [], f"no verified {pretty(target)} close by")


def _candidate(state: TaskState, scene: Scene, target: str) -> str | None:
    """The landmark pursued: that of a stop, else an inspect subgoal, else the nearest
    detection of the target not given up on."""
    for wanted in ("stop", "inspect"):
        for sg in state.agenda:
            name, ref = kind_of(sg.content)
            if name == wanted and ref in scene.known.landmarks:
                return ref
    given_up = [kind_of(r.subgoal.content) for r in state.history if r.outcome == "abandoned"]
    rejected = {ref for name, ref in given_up if name == "inspect"}
    found = [r for r in candidates(scene, target) if r not in rejected]
    return found[0] if found else None


def candidates(scene: Scene, target: str) -> list[str]:
    """Landmarks of the target class: those whose position is shown, nearest first, then
    those the index names but does not place (seen earlier: their record tells where)."""
    shown = [lm.landmark_id for lm in scene.landmarks(target)]
    unplaced = [lm.landmark_id for lm in scene.known.landmarks.values()
                if lm.category == target and lm.landmark_id not in shown]  # fmt: skip
    return shown + unplaced[::-1]  # the latest seen first


def _find(draft: Draft, name: str, ref: str | None = None) -> Subgoal | None:
    for sg in draft.state.agenda:
        k, r = kind_of(sg.content)
        if k == name and (ref is None or r == ref):
            return sg
    return None


def _search(draft: Draft, scene: Scene, target: str, log: Log) -> None:
    """Keep one explore subgoal, pointed at the current lead."""
    content = SEARCH.format(where=lead(scene, target), target=pretty(target))
    sg = _find(draft, "explore")
    if sg is None:
        draft.add(content, len(draft.state.agenda))
    elif sg.content != content:
        draft.rewrite(sg.subgoal_id, content)
    log.current = content


def _sighted_here(scene: Scene, ref: str) -> bool:
    return any(d.landmark_id == ref for d in scene.known.nodes[scene.node_id].detections)


def _unplaced(scene: Scene, ref: str) -> bool:
    """Whether the landmark's position is not shown (then its record is asked for)."""
    return scene.position(ref, ask=False) is None


def _pursue(
    draft: Draft, scene: Scene, probe: Prober, ref: str, target: str, terminal: bool, log: Log
) -> bool:
    """Verify the candidate (retrieving its sightings when they are new), then commit
    to it or doubt it; whether the stop subgoal was completed."""
    check = verify(scene, ref, target)
    inspect = _find(draft, "inspect", ref)
    fresh = _find(draft, "stop", ref) is None and (inspect is None or _sighted_here(scene, ref))
    fresh = fresh or _unplaced(scene, ref)
    query = f"is {scene.label(ref)} really a {pretty(target)}? its sightings and scores"
    log.request = probe.request([check], query) if fresh else None
    if log.request is not None:
        log.judged(f"candidate {scene.label(ref)}", [check], {check.content})
        return False
    if check.confirmed:
        return _commit(draft, scene, ref, check, terminal, log)
    _doubt(draft, scene, ref, check, target, log)
    return False


def _commit(draft: Draft, scene: Scene, ref: str, check: Finding, terminal: bool, log: Log) -> bool:
    """Resolve the search, keep one stop subgoal for `ref`; in a terminal check complete
    it when close (then True)."""
    for sg in list(draft.state.agenda):
        name, other = kind_of(sg.content)
        if name == "explore":
            draft.complete(sg.subgoal_id, f"found {scene.label(ref)}")
        elif name == "inspect" and other == ref:
            draft.sync(sg.subgoal_id, [check], set())
            draft.complete(sg.subgoal_id, check.detail)
        elif name == "inspect":
            draft.abandon(sg.subgoal_id, f"the target was found at {ref}")
    stop = _find(draft, "stop", ref)
    stop_id = stop.subgoal_id if stop else draft.add(STOP.format(label=scene.label(ref)), 0)
    close = close_to(scene, ref)
    draft.sync(stop_id, [check, close], set())
    log.judged(f"{stop_id} '{draft.subgoal(stop_id).content}'", [check, close], set())
    if terminal and close.confirmed:
        draft.complete(stop_id, close.detail)
        return True
    return False


def _doubt(draft: Draft, scene: Scene, ref: str, check: Finding, target: str, log: Log) -> None:
    """Keep an inspect subgoal first; give the candidate up after `patience` places."""
    sg = _find(draft, "inspect", ref)
    sg_id = sg.subgoal_id if sg else draft.add(INSPECT.format(label=scene.label(ref)), 0)
    draft.sync(sg_id, [check], set())
    log.judged(f"{sg_id} '{draft.subgoal(sg_id).content}'", [check], set())
    places = scene.trail(draft.subgoal(sg_id).start_node_id).places
    if places >= scene.config.patience:
        draft.abandon(sg_id, f"not verified after {places} places: {check.detail}")
        log.notes.append(f"gave up {ref}")
        _search(draft, scene, target, log)


def _stateless(scene: Scene, probe: Prober, target: str, log: Log) -> bool:
    """ObjectNav from perception alone; whether a verified target is close."""
    found = candidates(scene, target)
    if not found:
        log.current = SEARCH.format(where=lead(scene, target), target=pretty(target))
        return False
    ref = found[0]
    check, close = verify(scene, ref, target), close_to(scene, ref)
    query = f"is {scene.label(ref)} really a {pretty(target)}? its sightings and scores"
    ask = _sighted_here(scene, ref) or _unplaced(scene, ref)
    log.request = probe.request([check], query) if ask else None
    hold = {check.content} if log.request else set()
    log.judged(f"candidate {scene.label(ref)}", [check, close], hold)
    return check.confirmed and close.confirmed and log.request is None
