"""The random-waypoint baseline: a lower bound that uses no reasoning at all.

Every decision it walks to a uniformly drawn waypoint candidate; from the 5th decision
on it stops with probability `stop_rate` per decision (and always accepts its own
stop). It never retrieves, keeps its agenda as given and adds no knowledge. Seeded: the
same seed gives the same run on the same episode.
"""

from __future__ import annotations

import numpy as np

from navprobe.memory.task_state import CompleteOp
from navprobe.reasoning.local import respond
from navprobe.reasoning.roles import (
    EkmReply,
    ExecutiveReply,
    GoToWaypoint,
    GrounderReply,
    InitialAgendaReply,
    LandmarkCategoriesReply,
    PlaceMemoryReply,
    SkillReply,
    Stop,
    view_of,
)

MODEL = "random"


class RandomReasoner:
    """Random waypoints, then a random stop."""

    name = MODEL

    def __init__(self, seed: int = 0, stop_rate: float = 0.1, min_decisions: int = 4):
        self.rng = np.random.default_rng(seed)
        self.stop_rate, self.min_decisions = stop_rate, min_decisions

    def initial_agenda(self, ctx):
        reply = InitialAgendaReply(subgoals=[ctx.instruction])
        return respond("initial_agenda", lambda: reply, model=MODEL)

    def landmark_categories(self, ctx):
        reply = LandmarkCategoriesReply(categories=[])
        return respond("landmark_categories", lambda: reply, model=MODEL)

    def place_memory(self, ctx):
        text = "not described (random baseline)"
        reply = PlaceMemoryReply(place=text, front=text, left=text, back=text, right=text)
        return respond("place_memory", lambda: reply, model=MODEL)

    def executive(self, ctx, check):
        """No assessment; a terminal check answers done, completing what is still active
        (the loop refuses "done" while subgoals remain)."""
        ops = []
        if ctx.terminal_check and ctx.task_state is not None:
            ops = [CompleteOp(op="complete", subgoal_id=s, result="random stop")
                   for s in ctx.task_state.active_ids()]  # fmt: skip
        reply = ExecutiveReply(
            conclusion=None, assessment="random baseline: no assessment", task_ops=ops,
            retrieval=None, terminal="done" if ctx.terminal_check else None, missing_constraints=[],
        )  # fmt: skip
        return respond("executive", lambda: reply, check, model=MODEL)

    def ekm(self, ctx, check):
        return respond("ekm", lambda: EkmReply(ops=[]), check, model=MODEL)

    def skill_policy(self, ctx, check):
        return respond("skill_policy", lambda: self._action(ctx), check, model=MODEL)

    def grounder(self, ctx, check):
        cands = ctx.candidates
        pick = cands[int(self.rng.choice(len(cands)))] if cands else None
        view = view_of(pick) if pick is not None else None
        reply = GrounderReply(reason="random", view=view, label=pick.label if pick else None)
        return respond("grounder", lambda: reply, check, model=MODEL)

    def _action(self, ctx) -> SkillReply:
        tired = ctx.decision >= self.min_decisions and self.rng.uniform() < self.stop_rate
        if not ctx.candidates or tired:
            return SkillReply(
                action=Stop(
                    type="Stop", approach="stay", stop_objective=ctx.goal, reason="random stop"
                )
            )
        agenda = ctx.task_state.active_ids() if ctx.task_state is not None else []
        return SkillReply(action=GoToWaypoint(
            type="GoToWaypoint", direction="random", subgoal_id=agenda[0] if agenda else "goal",
            reason="random waypoint"))  # fmt: skip
