"""`ScriptedReasoner`: every reasoning role from what the agent perceives, no model.

An honest, rule-based baseline for running and testing the whole agent offline (it
exercises retrieval, task-state revision and consolidation for real); it makes no
claim about what a vision-language model would do. It reads only the structured twins
of what each context renders (reasoning/contexts.py, docs/contexts.md): what the past
must show and the context does not, it retrieves.
"""

from __future__ import annotations

from dataclasses import replace

from navprobe.reasoning.contexts import (
    AgendaContext,
    CategoriesContext,
    EkmContext,
    ExecutiveContext,
    GroundContext,
    PlaceContext,
    SkillContext,
)
from navprobe.reasoning.local import respond
from navprobe.reasoning.reasoner import Check
from navprobe.reasoning.result import CallResult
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
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.ekm import consolidate
from navprobe.reasoning.scripted.goal import categories, initial_agenda
from navprobe.reasoning.scripted.grounding import aim, choose
from navprobe.reasoning.scripted.known import from_shown
from navprobe.reasoning.scripted.objectnav import objectnav_executive
from navprobe.reasoning.scripted.place import place_memory
from navprobe.reasoning.scripted.policy import skill_policy, subgoal_id
from navprobe.reasoning.scripted.vln import vln_executive


class ScriptedReasoner:
    """The scripted baseline reasoner (see the module notes); `config` holds its rules'
    thresholds."""

    name = "scripted"

    def __init__(self, config: ScriptedConfig | None = None):
        self.config = config or ScriptedConfig()

    def initial_agenda(self, ctx: AgendaContext) -> CallResult[InitialAgendaReply]:
        return respond("initial_agenda", lambda: initial_agenda(ctx))

    def landmark_categories(self, ctx: CategoriesContext) -> CallResult[LandmarkCategoriesReply]:
        return respond("landmark_categories", lambda: categories(ctx))

    def place_memory(self, ctx: PlaceContext) -> CallResult[PlaceMemoryReply]:
        return respond("place_memory", lambda: place_memory(ctx))

    def executive(
        self, ctx: ExecutiveContext, check: Check[ExecutiveReply]
    ) -> CallResult[ExecutiveReply]:
        """Refused replies are redone without retrieval, then also without task ops."""
        offline = replace(ctx, can_retrieve=False)
        return respond(
            "executive",
            lambda: self._assess(ctx),
            check,
            (
                lambda: self._assess(offline),
                lambda: self._assess(offline).model_copy(update={"task_ops": []}),
            ),
        )

    def ekm(self, ctx: EkmContext, check: Check[EkmReply]) -> CallResult[EkmReply]:
        return respond(
            "ekm", lambda: consolidate(ctx, self.config), check, (lambda: EkmReply(ops=[]),)
        )

    def skill_policy(self, ctx: SkillContext, check: Check[SkillReply]) -> CallResult[SkillReply]:
        """A refused action is replaced by exploring the frontier for agenda[0]."""
        return respond(
            "skill_policy", lambda: skill_policy(ctx, self.config), check, (lambda: _explore(ctx),)
        )

    def grounder(
        self, ctx: GroundContext, check: Check[GrounderReply]
    ) -> CallResult[GrounderReply]:
        """A refused label becomes an explicit "none fits"."""
        none = GrounderReply(reason="the chosen label was refused", view=None, label=None)
        return respond("grounder", lambda: self._ground(ctx), check, (lambda: none,))

    def _assess(self, ctx: ExecutiveContext) -> ExecutiveReply:
        run = objectnav_executive if ctx.kind == "objectnav" else vln_executive
        return run(ctx, self.config)

    def _ground(self, ctx: GroundContext) -> GrounderReply:
        if isinstance(ctx.action, Stop) and ctx.action.approach.strip().lower() == "stay":
            return GrounderReply(reason="stay: no waypoint is needed", view=None, label=None)
        known = from_shown(bev=ctx.bev_twin)
        pick = choose(aim(ctx.action), ctx.candidates, ctx.pose, known, self.config, False)
        if pick.label is None:  # nothing within the tolerances: the nearest fit beyond them
            pick = choose(aim(ctx.action), ctx.candidates, ctx.pose, known, self.config, True)
        chosen = next((c for c in ctx.candidates if c.label == pick.label), None)
        view = view_of(chosen) if chosen is not None else None
        return GrounderReply(reason=pick.reason, view=view, label=pick.label)


def _explore(ctx: SkillContext) -> SkillReply:
    action = GoToWaypoint(
        type="GoToWaypoint",
        direction="frontier",
        subgoal_id=subgoal_id(ctx),
        reason="the chosen action was refused; exploring",
    )
    return SkillReply(action=action)
