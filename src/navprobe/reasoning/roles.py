"""Reply schemas of the reasoning roles (pydantic), shared by every backend.

Each role's reply is validated strictly: unknown fields are errors. Cross-checks that
need the agent's state (known refs, subgoal ids, candidate labels) are the callers'
`check` functions, fed back to the model within the same attempt budget.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, StringConstraints

from navprobe.core.observation import DIRECTIONS
from navprobe.mapping.fss import Candidate
from navprobe.memory.ekm import EkmOperation
from navprobe.memory.retrieval import RetrievalRequest
from navprobe.memory.task_state import Op

Text = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1)]
ROLES = ("initial_agenda", "landmark_categories", "place_memory", "executive", "ekm",
         "skill_policy", "grounder")  # fmt: skip


class Reply(BaseModel):
    model_config = ConfigDict(extra="forbid")


class InitialAgendaReply(Reply):
    """Route-level objectives in instruction order (VLN), each keeping its landmarks,
    spatial relations, negations, ordinals and stop constraints."""

    subgoals: list[Text] = Field(min_length=1)


class LandmarkCategoriesReply(Reply):
    """Object categories worth detecting for this goal; empty disables detection."""

    categories: list[Text]


class PlaceMemoryReply(Reply):
    """One sentence for the place and one per view direction."""

    place: Text
    front: Text
    left: Text
    back: Text
    right: Text


class Conclusion(Reply):
    """What the last retrieved evidence showed."""

    answer: Text
    supporting_refs: list[str]
    unknown: str


class ExecutiveReply(Reply):
    """One executive round: a conclusion for the previous retrieval (when there was one),
    the assessment, task-state operations, and either a retrieval request or none.

    `terminal` is only answered in a terminal check (after an approach to stop): done
    (no missing constraints, agenda empty after the operations) or continue.
    """

    conclusion: Conclusion | None
    assessment: Text
    task_ops: list[Op]
    retrieval: RetrievalRequest | None
    terminal: Literal["done", "continue"] | None
    missing_constraints: list[str]


class EkmReply(Reply):
    """Knowledge operations on the refs retrieved in this decision."""

    ops: list[EkmOperation]


class GoToWaypoint(Reply):
    type: Literal["GoToWaypoint"]
    direction: Text  # where to go, in words the grounder maps onto a labelled waypoint
    subgoal_id: Text
    reason: Text


class VerticalMove(Reply):
    type: Literal["VerticalMove"]
    direction: Literal["up", "down"]
    target: Text
    reason: Text


class Backtrack(Reply):
    type: Literal["Backtrack"]
    anchor_node_id: Text
    reason: Text


class Stop(Reply):
    type: Literal["Stop"]
    approach: Text  # "stay", or where to move close to before stopping
    stop_objective: Text  # the task's stopping relation, which the terminal check judges
    reason: Text


SkillAction = Annotated[GoToWaypoint | VerticalMove | Backtrack | Stop, Field(discriminator="type")]


class SkillReply(Reply):
    action: SkillAction


GroundView = Literal["front", "left", "back", "right", "bev"]


def view_of(candidate: Candidate) -> GroundView:
    """The first view a candidate is seen in, or "bev" (for replies naming it)."""
    return DIRECTIONS[min(candidate.pixels)] if candidate.pixels else "bev"  # type: ignore[return-value]


class GrounderReply(Reply):
    """Reasoning first (what the action asks for, which candidates lie there), then where
    the chosen waypoint is (the view it is seen in, or "bev" when only the map shows
    it), then its label; view and label null when none fits. A label must be seen in
    the view named."""

    reason: Text
    view: GroundView | None
    label: int | None
