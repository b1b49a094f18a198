"""Consolidation: reusable, entity-local facts about the refs a conclusion relied on,
from the records retrieved in the decision (the EKM's context shows them).

Each fact has a fixed opening per entity (its key): a fact whose key the entity already
holds with other words updates that item (a later conclusion revised it); an identical
fact is skipped. The facts are those the scripted executive reads back from the index
(`known`): a landmark's position, a move's turn, length and ends, a place's room guess;
so a later decision reuses them instead of retrieving again.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

from navprobe.memory.ekm import AddOp, EkmOperation, UpdateOp
from navprobe.memory.evidence_records import (
    EdgeRecord,
    LandmarkRecord,
    NodeDetectionsRecord,
    Record,
    fmt_xz,
)
from navprobe.memory.knowledge import KnowledgeItem
from navprobe.reasoning.contexts import EkmContext
from navprobe.reasoning.roles import EkmReply
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.known import POSITION_KEY, fmt_position
from navprobe.reasoning.scripted.rooms import guess_room
from navprobe.reasoning.scripted.spatial import side, travel_yaw, turn_deg

Fact = tuple[str, str]  # (key, content)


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
            fact = entity_fact(ctx.records, ref, cfg)
            op = _operation(ctx.known, ref, fact) if fact else None
            ops += [op] if op else []
    return EkmReply(ops=ops)


def entity_fact(records: Sequence[Record], ref: str, cfg: ScriptedConfig) -> Fact | None:
    """The reusable fact the retrieved records support about one entity."""
    mine = [r for r in records if r.ref == ref]
    for r in mine:
        if isinstance(r, LandmarkRecord):
            return POSITION_KEY, fmt_position(r.position)
        if isinstance(r, EdgeRecord):
            return _edge_fact(r, cfg)
    for r in mine:
        if isinstance(r, NodeDetectionsRecord):
            near = [d.category for d in r.detections if d.distance <= cfg.room_radius_m]
            return "room guess:", f"room guess: {guess_room(near).text()}"
    return None


def _edge_fact(e: EdgeRecord, cfg: ScriptedConfig) -> Fact:
    deg = turn_deg(e.start.yaw, travel_yaw((e.start, e.end)))
    tol = cfg.turn_tolerance_deg
    if e.relation != "move":
        how = f"went {e.relation.removeprefix('stairs_')} the stairs"
    elif abs(deg) <= tol:
        how = "went straight on"
    elif abs(deg) < 180 - tol:
        how = f"turned {side(deg)}"
    else:
        how = "turned back"
    key = f"move {e.source}->{e.target}:"
    return key, (f"{key} {how} ({deg:+.0f} deg from {e.source}'s heading), {e.length:.1f} m, "
                 f"from {fmt_xz(e.start.position)} to {fmt_xz(e.end.position)}")  # fmt: skip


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
