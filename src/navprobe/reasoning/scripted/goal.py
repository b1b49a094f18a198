"""Step 0 of an episode: the initial agenda and the landmark categories worth detecting."""

from __future__ import annotations

from navprobe.reasoning.contexts import AgendaContext, CategoriesContext
from navprobe.reasoning.roles import InitialAgendaReply, LandmarkCategoriesReply
from navprobe.reasoning.scripted.instruction import (
    OBJECT_WORDS,
    landmark_categories,
    parse_instruction,
    route_objectives,
    target_category,
)
from navprobe.reasoning.scripted.rooms import TARGET_ROOMS, indicators


def initial_agenda(ctx: AgendaContext) -> InitialAgendaReply:
    """The instruction's route-level objectives, in order, adding nothing."""
    return InitialAgendaReply(subgoals=route_objectives(ctx.instruction))


def categories(ctx: CategoriesContext) -> LandmarkCategoriesReply:
    """VLN: the clauses' landmarks, indicators of the rooms named, the stairs if named.
    ObjectNav: the target, indicators of the rooms where it is usually found, and the
    stairs (the target may be on another floor)."""
    if ctx.kind == "objectnav":
        target = target_category(ctx.target or ctx.goal)
        names = [target, *indicators(TARGET_ROOMS.get(target, ())), "stairs"]
        return LandmarkCategoriesReply(categories=list(dict.fromkeys(names)))
    clauses = parse_instruction(ctx.goal)
    names = landmark_categories(clauses) + indicators(r for c in clauses for r in c.rooms)
    if any(c.action == "stairs" or "stairs" in c.landmarks for c in clauses):
        names.append("stairs")
    kept = [n.lower() for n in names if n in OBJECT_WORDS]
    return LandmarkCategoriesReply(categories=list(dict.fromkeys(kept)))
