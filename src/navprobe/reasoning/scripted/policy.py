"""The scripted skill policy: one action for the current subgoal.

Every GoToWaypoint it proposes is checked against the candidates with the grounder's
own rule; when it fits none, another direction that fits is taken. When the agent is
stuck (its two latest places coincide) or no candidate fits, it switches the planning
viewpoint to the latest anchor far enough away (a Backtrack within the decision);
stuck again, it tries another direction. A landmark the executive says is too far for
a waypoint is reached by a Backtrack to the place it was seen from. After grounding
feedback in the decision's working memory it does not repeat the choice that failed: a
Stop whose approach found no waypoint becomes a move towards the objective, and a
direction that fit nothing is not proposed again. A VerticalMove goes to the decision
when stairs are in the current views (it grounds it on stair candidates). ObjectNav
takes the stairs in view when the start floor looks searched out (no frontier
candidate, or `floor_patience` places); up or down by the detected stairs' height
against the agent's base.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from itertools import pairwise

from navprobe.memory.evidence_records import ground_distance
from navprobe.memory.task_state import Subgoal
from navprobe.reasoning.contexts import SkillContext
from navprobe.reasoning.roles import (
    Backtrack,
    GoToWaypoint,
    SkillAction,
    SkillReply,
    Stop,
    VerticalMove,
)
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.grounding import choose
from navprobe.reasoning.scripted.instruction import (
    Clause,
    detectable,
    parse_clause,
    route_objectives,
    target_category,
)
from navprobe.reasoning.scripted.known import from_shown
from navprobe.reasoning.scripted.objectnav import kind_of, verify
from navprobe.reasoning.scripted.predicates import HEADING, assess
from navprobe.reasoning.scripted.rooms import indicators
from navprobe.reasoning.scripted.scene import Scene
from navprobe.reasoning.scripted.vln import STEP

TURN_WORDS = {"left": "left", "right": "right", "around": "back"}
FALLBACKS = ("frontier", "straight", "left", "right", "back")


@dataclass(frozen=True)
class Step:
    """The route step pursued: its id, clause, subgoal (None without task state) and
    how many steps remain including it."""

    subgoal_id: str
    clause: Clause
    subgoal: Subgoal | None
    remaining: int


def skill_policy(ctx: SkillContext, cfg: ScriptedConfig) -> SkillReply:
    scene = Scene(from_shown(ctx.places, ctx.bev_twin, ctx.current), ctx.node_id, ctx.pose, cfg)
    intent = _objectnav(ctx, scene) if ctx.kind == "objectnav" else _vln(ctx, scene)
    return SkillReply(action=settle(intent, ctx, scene))


def settle(action: SkillAction, ctx: SkillContext, scene: Scene) -> SkillAction:
    """The intended action, or a backtrack / another direction when stuck or ungroundable."""
    if isinstance(action, Backtrack):  # to a place the executive named: the switch is allowed
        return action
    stuck, anchor = _stuck(ctx, scene), _anchor(ctx, scene)
    failed = _failed(ctx)
    if isinstance(action, Stop) and action.approach != "stay" and "Stop" in failed:
        target = action.approach.removeprefix("to ")
        action = _go(f"towards {target}", subgoal_id(ctx),
                     f"{action.reason}; no waypoint for the approach to {target}")  # fmt: skip
    if isinstance(action, Stop):
        if not stuck or action.approach == "stay":
            return action
        action = _go(
            f"towards {action.approach.removeprefix('to ')}",
            subgoal_id(ctx),
            f"{action.reason}; the approach did not get closer",
        )
    if stuck == 1 and anchor is not None:
        return Backtrack(type="Backtrack", anchor_node_id=anchor, reason="stuck at the same place")
    if isinstance(action, VerticalMove):
        if ctx.stairs_visible and "VerticalMove" not in failed:
            return action  # grounded on the stair candidates, which the decision samples
        towards = "towards stairs" if scene.landmarks("stairs") else "frontier"
        action = _go(towards, subgoal_id(ctx), f"no stair move from here to {action.target}")
    if not stuck and action.direction not in failed and _fits(action.direction, ctx, scene):
        return action
    for direction in FALLBACKS:
        if direction not in (action.direction, *failed) and _fits(direction, ctx, scene):
            why = f"{action.reason}; not '{action.direction}' (stuck or no waypoint fits)"
            return action.model_copy(update={"direction": direction, "reason": why})
    if anchor is not None:
        return Backtrack(type="Backtrack", anchor_node_id=anchor, reason="no waypoint fits")
    return action


def subgoal_id(ctx: SkillContext) -> str:
    """agenda[0]'s id, or the route step's without a task state ("search" for none)."""
    if ctx.task_state is not None:
        return ctx.task_state.agenda[0].subgoal_id if ctx.task_state.agenda else "search"
    step = current_step(ctx) if ctx.kind != "objectnav" else None
    return step.subgoal_id if step is not None else "search"


def _fits(direction: str, ctx: SkillContext, scene: Scene) -> bool:
    pick = choose(direction, ctx.candidates, ctx.pose, scene.known, scene.config, relaxed=True)
    return pick.label is not None


def _stuck(ctx: SkillContext, scene: Scene) -> int:
    """How many moves in a row left the agent in place (0 when this place is not the
    latest, e.g. a re-assessment after a backtrack)."""
    nodes = [n for n in scene.known.nodes.values() if n.position is not None]
    if not nodes or nodes[-1].node_id != ctx.node_id:
        return 0
    count = 0
    for a, b in pairwise(reversed(nodes)):
        if ground_distance(a.position, b.position) >= scene.config.stuck_m:
            break
        count += 1
    return count


def _anchor(ctx: SkillContext, scene: Scene) -> str | None:
    """The latest anchor (a place a Backtrack may switch to now) at least
    `backtrack_min_m` away."""
    for node in reversed(scene.known.nodes.values()):
        if node.position is None:
            continue
        far = ground_distance(node.position, ctx.pose.position) >= scene.config.backtrack_min_m
        if node.node_id in ctx.anchors and far:
            return node.node_id
    return None


def _failed(ctx: SkillContext) -> set[str]:
    """Choices that failed to ground earlier in this decision (every earlier choice but a
    Backtrack did: a decision goes on only after grounding feedback): "Stop" for an
    approach, "VerticalMove", and each GoToWaypoint direction."""
    out = set()
    for skill in ctx.working_memory.data_of("skill"):
        if skill["type"] in ("Stop", "VerticalMove"):
            out.add(skill["type"])
        elif skill["type"] == "GoToWaypoint":
            out.add(skill["direction"])
    return out


def _go(direction: str, subgoal_id: str, reason: str) -> GoToWaypoint:
    return GoToWaypoint(
        type="GoToWaypoint", direction=direction, subgoal_id=subgoal_id, reason=reason
    )


def stopping_relation(ctx: SkillContext) -> str:
    """The task's stopping relation, as the Stop states it: next to the ObjectNav
    target, or the instruction's last route step."""
    if ctx.kind == "objectnav":
        return f"next to a {ctx.goal} (within about 1 m)"
    steps = route_objectives(ctx.goal)
    return steps[-1] if steps else ctx.goal


def _stop(ctx: SkillContext, approach: str, reason: str) -> Stop:
    return Stop(type="Stop", approach=approach, stop_objective=stopping_relation(ctx),
                reason=reason)  # fmt: skip


def approach(
    ctx: SkillContext, scene: Scene, ref: str | None, limit: float, subgoal_id: str
) -> SkillAction:
    """Stop at a confirmed objective: stay when within `limit` (unless the terminal check
    of this decision found the stop here not confirmed: then approach it), walk to a
    waypoint that is clearly closer to it, else approach it before stopping."""
    if ref is None or ref not in scene.known.landmarks:
        return _stop(ctx, "stay", "the stop objective is here")
    d, label = scene.distance(ref), scene.label(ref)
    refused = ctx.working_memory.of("terminal_check")
    if d <= limit and not refused:
        return _stop(ctx, "stay", f"{label} is {d:.1f} m away")
    if d <= limit:
        why = f"{label} is {d:.1f} m away, but the stop here was not confirmed"
        return _stop(ctx, f"to {ref}", why)
    point, gain = scene.position(ref), scene.config.closer_m
    if any(ground_distance(c.position, point) < d - gain for c in ctx.candidates):
        return _go(f"towards {label}", subgoal_id, f"{label} is {d:.1f} m away; getting closer")
    return _stop(ctx, f"to {ref}", f"{label} is {d:.1f} m away")


# -- route instructions ------------------------------------------------------------------
def current_step(ctx: SkillContext) -> Step | None:
    """agenda[0], or without task state the step the assessment is at; None when done."""
    if ctx.task_state is not None:
        agenda = ctx.task_state.agenda
        if not agenda:
            return None
        return Step(agenda[0].subgoal_id, parse_clause(agenda[0].content), agenda[0], len(agenda))
    texts = route_objectives(ctx.goal)
    m = STEP.search(ctx.assessment)
    k = int(m[1]) - 1 if m else 0
    if k >= len(texts):
        return None
    return Step(f"step{k + 1}", parse_clause(texts[k]), None, len(texts) - k)


def _vln(ctx: SkillContext, scene: Scene) -> SkillAction:
    step = current_step(ctx)
    if step is None:
        return _stop(ctx, "stay", "every route step is resolved")
    clause, why = step.clause, f"{step.subgoal_id} '{step.clause.text}'"
    if clause.action == "stop":
        return _stop_step(ctx, scene, step)
    if clause.action == "stairs" and (scene.landmarks("stairs") or ctx.stairs_visible):
        stairs = scene.landmarks("stairs")
        target = scene.label(stairs[0].landmark_id) if stairs else "stairs"
        up = clause.direction or _stairs_direction(ctx, scene)
        return VerticalMove(type="VerticalMove", direction=up, target=target, reason=why)
    return _toward(_direction(clause, scene, ctx.assessment), ctx, step.subgoal_id, why)


def _toward(direction: str, ctx: SkillContext, subgoal_id: str, why: str) -> SkillAction:
    """Go `direction`; "back to n<k>" (the executive's way to a far landmark) is a
    Backtrack to that place when one may switch to it now, else the way back."""
    back = re.fullmatch(r"back to (n\d+)", direction)
    if back and back[1] in ctx.anchors:
        return Backtrack(type="Backtrack", anchor_node_id=back[1], reason=f"{why}: seen from there")
    return _go("back" if back else direction, subgoal_id, why)


def _direction(clause: Clause, scene: Scene, assessment: str) -> str:
    """Where a route step leads: a named landmark or room indicator shown here, else the
    way to the landmark the executive's assessment gives last, a turn, onwards."""
    if clause.action == "turn":
        return TURN_WORDS[clause.direction or "around"]
    if clause.action in ("exit", "stairs"):
        return "frontier"
    names = list(detectable(clause)) if clause.action in ("pass", "go") else []
    entering = clause.action in ("enter", "go") and not clause.negated
    names += indicators(clause.rooms) if entering else []
    for name in names:
        found = [lm for lm in scene.landmarks(name) if scene.distance(lm.landmark_id) > 1.0]
        if found:
            return f"towards {scene.label(found[0].landmark_id)}"
    told = _told_way(assessment) if names else None
    return told or ("frontier" if clause.action == "enter" else "straight")


def _told_way(assessment: str) -> str | None:
    """The way to a landmark the executive's assessment gives last (`HEADING`)."""
    ways = HEADING.findall(assessment)
    return ways[-1][1] if ways else None


def _stop_step(ctx: SkillContext, scene: Scene, step: Step) -> SkillAction:
    """Stop when the stop step is the last one and its objective is confirmed (by the
    executive's predicate, when there is a task state); else seek the objective."""
    first = assess(step.clause, scene, ctx.node_id)[0]
    ref = next((r for r in first.refs if r in scene.known.landmarks), None)
    held = step.subgoal is not None and not any(
        p.content.casefold() == first.content.casefold() and p.status == "confirmed"
        for p in step.subgoal.predicates
    )
    why = f"{step.subgoal_id} '{step.clause.text}'"
    if step.remaining == 1 and first.confirmed and not held:
        return approach(ctx, scene, ref, scene.config.stop_near_m, step.subgoal_id)
    if ref is not None:
        return _go(f"towards {scene.label(ref)}", step.subgoal_id, f"{why}: {first.detail}")
    return _toward(_told_way(ctx.assessment) or "frontier", ctx, step.subgoal_id,
                   f"{why}: {first.detail}")  # fmt: skip


def _stairs_direction(ctx: SkillContext, scene: Scene) -> str:
    """up when the stairs detected in the current views have their estimated centre
    above the agent's base, else down."""
    ys = [d.position[1] for d in ctx.detections if d.category == "stairs"]
    return "up" if ys and max(ys) > ctx.pose.position[1] + scene.config.stairs_above_m else "down"


# -- object goals --------------------------------------------------------------------------
def _other_floor(ctx: SkillContext, scene: Scene, target: str) -> VerticalMove | None:
    """Take the stairs in the current views when this floor looks searched out for the
    target: no frontier candidate is left, or `floor_patience` places were visited on
    it. Only from the floor the episode started on (once on another floor the search
    stays there), and not right after a stair move that failed."""
    floors = {n.floor for n in scene.known.nodes.values()}
    failed = any(not e.get("changed") for e in ctx.working_memory.data_of("stairs"))
    if not ctx.stairs_visible or ctx.stored or len(floors) > 1 or failed:
        return None
    here = sum(n.floor == ctx.floor for n in scene.known.nodes.values())
    frontier = any(c.source == "frontier" for c in ctx.candidates)
    if frontier and here < scene.config.floor_patience:
        return None
    why = "no frontier is left here" if not frontier else f"{here} places searched here"
    reason = f"no {target} on this floor yet; {why}"
    return VerticalMove(type="VerticalMove", direction=_stairs_direction(ctx, scene),
                        target="the stairs", reason=reason)  # fmt: skip


def _objectnav(ctx: SkillContext, scene: Scene) -> SkillAction:
    target = target_category(ctx.task_state.goal if ctx.task_state else ctx.goal)
    if ctx.task_state is None:
        found = scene.landmarks(target)
        ref = found[0].landmark_id if found else None
        if ref is not None and verify(scene, ref, target).confirmed:
            return approach(ctx, scene, ref, scene.config.objectnav_stop_m, "search")
        if ref is None and (climb := _other_floor(ctx, scene, target)) is not None:
            return climb
        where = f"towards {scene.label(ref)}" if ref else "frontier"
        return _go(where, "search", f"looking for a {target}")
    agenda = ctx.task_state.agenda
    if not agenda:
        return _go("frontier", "search", f"looking for a {target}")
    sg = agenda[0]
    name, ref = kind_of(sg.content)
    ref = ref if ref in scene.known.landmarks else None
    verified = any(
        p.status == "confirmed" and p.content.startswith(f"{ref} verified") for p in sg.predicates
    )
    if name == "stop" and len(agenda) == 1 and verified:
        return approach(ctx, scene, ref, scene.config.objectnav_stop_m, sg.subgoal_id)
    far = ref is not None and scene.distance(ref) > scene.config.pass_radius_m
    if ref is not None and (name in ("stop", "inspect") or far):
        return _go(f"towards {scene.label(ref)}", sg.subgoal_id, sg.content)
    if name == "explore" and (climb := _other_floor(ctx, scene, target)) is not None:
        return climb
    return _go("frontier", sg.subgoal_id, sg.content)
