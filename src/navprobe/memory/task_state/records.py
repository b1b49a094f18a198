"""The records of a task state: predicates, subgoals, resolved subgoals (history) and
the validated data of a whole state (`StateRecord`), with the text conventions they share.

Text is stripped and whitespace-collapsed to one line and must not be empty; predicate
contents are unique within their subgoal, compared case-insensitively (`text_key`).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator
from pydantic_core import PydanticCustomError

SubgoalStatus = Literal["active", "done", "abandoned"]
PredicateStatus = Literal["confirmed", "unconfirmed"]


def clean_text(value: str) -> str:
    text = " ".join(value.split())
    if not text:
        raise PydanticCustomError("empty_text", "must not be empty or whitespace")
    return text


Text = Annotated[str, AfterValidator(clean_text)]


def text_key(text: str) -> str:
    """Comparison key for predicate contents."""
    return text.casefold()


def id_number(item_id: str) -> int:
    return int(item_id[2:])


def id_list(ids: list[str]) -> str:
    return ", ".join(ids) or "none"


class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Predicate(_Record):
    """An evidence-checkable proposition about a subgoal and its verification status."""

    predicate_id: str = Field(pattern=r"^pc[1-9][0-9]*$")
    content: Text
    status: PredicateStatus
    update_node_id: str | None = None


class Subgoal(_Record):
    """One objective; `result` and `completion_node_id` are set exactly when resolved."""

    subgoal_id: str = Field(pattern=r"^sg[1-9][0-9]*$")
    content: Text
    status: SubgoalStatus = "active"
    result: Text | None = None
    attempt: int = Field(default=1, ge=1)
    start_node_id: str
    completion_node_id: str | None = None
    predicates: list[Predicate] = Field(default_factory=list)

    @model_validator(mode="after")
    def _check(self) -> Subgoal:
        resolved = self.status != "active"
        if resolved != (self.result is not None) or resolved != (
            self.completion_node_id is not None
        ):
            raise ValueError("result and completion_node_id must be set exactly when resolved")
        keys = [text_key(p.content) for p in self.predicates]
        ids = [p.predicate_id for p in self.predicates]
        if len(set(keys)) != len(keys) or len(set(ids)) != len(ids):
            raise ValueError("predicate ids and contents must be unique within a subgoal")
        return self


class HistoryRecord(_Record):
    """A resolved subgoal (one attempt) with its outcome, result and node span."""

    subgoal: Subgoal

    @model_validator(mode="after")
    def _check(self) -> HistoryRecord:
        if self.subgoal.status == "active":
            raise ValueError("history holds only resolved subgoals")
        return self

    @property
    def outcome(self) -> SubgoalStatus:
        return self.subgoal.status

    @property
    def result(self) -> str:
        return self.subgoal.result or ""

    @property
    def span(self) -> tuple[str, str]:
        """(start node, completion node)."""
        return self.subgoal.start_node_id, self.subgoal.completion_node_id or ""


class StateRecord(_Record):
    """The data of a task state: goal, agenda (active subgoals, priority = position, 0
    first), history and the id counters, validated together. `TaskState` adds how it is
    created, revised and rendered; operations edit a draft of it."""

    goal: Text
    agenda: list[Subgoal] = Field(default_factory=list)
    history: list[HistoryRecord] = Field(default_factory=list)
    next_subgoal: int = Field(default=1, ge=1)
    next_predicate: int = Field(default=1, ge=1)

    @model_validator(mode="after")
    def _check(self) -> StateRecord:
        ids = self.active_ids()
        if len(set(ids)) != len(ids) or any(s.status != "active" for s in self.agenda):
            raise ValueError("agenda must hold active subgoals with unique ids")
        subgoals = self._all_subgoals()
        used_predicates = [id_number(p.predicate_id) for s in subgoals for p in s.predicates]
        if max((id_number(s.subgoal_id) for s in subgoals), default=0) >= self.next_subgoal:
            raise ValueError("next_subgoal must exceed every used subgoal number")
        if max(used_predicates, default=0) >= self.next_predicate:
            raise ValueError("next_predicate must exceed every used predicate number")
        return self

    def active_ids(self) -> list[str]:
        """Agenda subgoal ids in priority order."""
        return [s.subgoal_id for s in self.agenda]

    def _all_subgoals(self) -> list[Subgoal]:
        return [*self.agenda, *(r.subgoal for r in self.history)]


def render_predicate(predicate: Predicate) -> str:
    stamp = f" @{predicate.update_node_id}" if predicate.update_node_id else ""
    return f"{predicate.predicate_id} [{predicate.status}{stamp}] {predicate.content}"


def render_record(record: HistoryRecord) -> str:
    s = record.subgoal
    start, end = record.span
    return (
        f"{s.subgoal_id} [{record.outcome}, attempt {s.attempt}, {start}->{end}] {s.content}"
        f" => {record.result}"
    )
