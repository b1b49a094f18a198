"""Consolidation: reusable, entity-local facts about the refs a conclusion relied on,
read from the decision's retrieval conclusions (the EKM is shown no raw records or
images, as the authors' EKM: only the rounds, the task-state updates and the knowledge
already held).

The facts are those the scripted executive's conclusions state (`evidence.fact_texts`)
and reads back from the index (`known`): a landmark's position, a move's turn, length
and ends, a place's room guess; so a later decision reuses them instead of retrieving
again. Each fact has a fixed opening per entity (its key): a fact whose key the entity
already holds with other words updates that item (a later conclusion revised it); an
identical fact is skipped.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence

from navprobe.core.geometry import Pose
from navprobe.memory.ekm import AddOp, EkmOperation, UpdateOp
from navprobe.memory.evidence_records import fmt_xz
from navprobe.memory.knowledge import KnowledgeItem
from navprobe.reasoning.contexts import EkmContext
from navprobe.reasoning.roles import EkmReply
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.known import POSITION_KEY
from navprobe.reasoning.scripted.rooms import ROOM_INDICATORS, guess_room, pretty
from navprobe.reasoning.scripted.spatial import side, travel_yaw, turn_deg

Fact = tuple[str, str]  # (key, content)
_NUM = r"(-?\d+(?:\.\d+)?)"
_XZ = rf"\({_NUM}, {_NUM}\)"


def consolidate(ctx: EkmContext, cfg: ScriptedConfig) -> EkmReply:
    """Knowledge operations for the retrieved refs each round's conclusion names."""
    ops: list[EkmOperation] = []
    done: set[str] = set()
    for rnd in ctx.workspace.rounds:
        for ref, _ in rnd.items:
            named = rnd.conclusion and re.search(rf"\b{re.escape(ref)}\b", rnd.conclusion)
            if ref in done or ref not in ctx.retrieved or not named:
                continue
            done.add(ref)
            fact = next(filter(None, (entity_fact(c, ref, cfg) for c in _naming(ctx, ref))), None)
            op = _operation(ctx.known, ref, fact) if fact else None
            ops += [op] if op else []
    return EkmReply(ops=ops)


def _naming(ctx: EkmContext, ref: str) -> list[str]:
    """The conclusions of the decision's rounds that retrieved `ref`, in order."""
    return [r.conclusion for r in ctx.workspace.rounds
            if r.conclusion and any(i == ref for i, _ in r.items)]  # fmt: skip


def entity_fact(conclusion: str, ref: str, cfg: ScriptedConfig) -> Fact | None:
    """The reusable fact a conclusion states about one entity: a landmark's position, a
    move's way, a place's room guess from what it detected nearby."""
    at = rf"(?<![\w]){re.escape(ref)}: "
    if m := re.search(rf"{at}[\w ]+? at {_XZ}", conclusion):
        return POSITION_KEY, f"{POSITION_KEY} ({m[1]}, {m[2]})"
    move = (rf"{at}(n\d+)->(n\d+) (\w+), {_NUM} m, heading {_NUM} -> {_NUM} deg, "
            rf"from {_XZ} to {_XZ}")  # fmt: skip
    if m := re.search(move, conclusion):
        return _edge_fact(m, cfg)
    if m := re.search(rf"{at}detected ([^;(]*)", conclusion):
        seen = re.findall(rf"([a-z][a-z ]*?) {_NUM} m", m[1])
        names = {pretty(c): c for objects in ROOM_INDICATORS.values() for c in objects}
        near = [names[n] for n, d in seen if n in names and float(d) <= cfg.room_radius_m]
        return "room guess:", f"room guess: {guess_room(near).text()}"
    return None


def _edge_fact(m: re.Match, cfg: ScriptedConfig) -> Fact:
    source, target, relation, length = m[1], m[2], m[3], float(m[4])
    start = Pose((float(m[7]), 0.0, float(m[8])), math.radians(float(m[5])))
    end = Pose((float(m[9]), 0.0, float(m[10])), math.radians(float(m[6])))
    deg = turn_deg(start.yaw, travel_yaw((start, end)))
    tol = cfg.turn_tolerance_deg
    if relation != "move":
        how = f"went {relation.removeprefix('stairs_')} the stairs"
    elif abs(deg) <= tol:
        how = "went straight on"
    elif abs(deg) < 180 - tol:
        how = f"turned {side(deg)}"
    else:
        how = "turned back"
    key = f"move {source}->{target}:"
    return key, (f"{key} {how} ({deg:+.0f} deg from {source}'s heading), {length:.1f} m, "
                 f"from {fmt_xz(start.position)} to {fmt_xz(end.position)}")  # fmt: skip


def _operation(known: Mapping[str, Sequence[KnowledgeItem]], ref: str,
               fact: Fact) -> EkmOperation | None:  # fmt: skip
    key, content = fact
    items = known.get(ref, ())
    if any(k.content == content for k in items):
        return None
    old = [k for k in items if k.content.startswith(key)]
    if old:
        return UpdateOp(op="update", ref=ref, knowledge_id=old[0].knowledge_id, content=content)
    return AddOp(op="add", ref=ref, content=content)
