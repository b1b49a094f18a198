"""The operations that revise a task state (spec 2), as the executive sends them: JSON
objects discriminated by ``op``, every listed field required.

Each operation's `apply_to` edits a draft state and raises `Rejected` (one message per
problem) when it cannot apply; `TaskState.apply` runs a batch on a copy and commits only
if all apply. `parse_op` validates one raw operation and turns pydantic errors into
readable lines.
"""

from __future__ import annotations

from abc import abstractmethod
from typing import Annotated, ClassVar, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictInt, TypeAdapter, ValidationError
from pydantic_core import ErrorDetails

from navprobe.memory.task_state.records import (
    HistoryRecord,
    Predicate,
    PredicateStatus,
    StateRecord,
    Subgoal,
    SubgoalStatus,
    Text,
    id_list,
    text_key,
)

OpName = Literal[
    "add",
    "rewrite",
    "reorder",
    "complete",
    "abandon",
    "reopen",
    "add_predicate",
    "update_predicate",
    "rewrite_predicate",
    "remove_predicate",
]


class Change(BaseModel):
    """One applied change, for traces and for highlighting what an update did."""

    model_config = ConfigDict(frozen=True)

    op: OpName
    subgoal_id: str
    predicate_id: str | None = None
    detail: str

    def __str__(self) -> str:
        target = "/".join(filter(None, (self.subgoal_id, self.predicate_id)))
        return f"{self.op} {target}: {self.detail}"


class ApplyResult(BaseModel):
    """Outcome of `TaskState.apply`: the changes on success, the problems on failure."""

    model_config = ConfigDict(frozen=True)

    ok: bool
    changes: tuple[Change, ...] = ()
    errors: tuple[str, ...] = ()

    @property
    def error(self) -> str:
        """The problems as model-readable text, one per line ('' on success)."""
        return "\n".join(self.errors)


class Rejected(Exception):
    """An operation that cannot be applied; carries one message per problem."""

    def __init__(self, *problems: str) -> None:
        super().__init__(*problems)
        self.problems = problems


class OpBase(BaseModel):
    """Base of the task-state operations; `apply_to` mutates a draft state."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    op: OpName

    @abstractmethod
    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        """Apply to `state` (a draft), raising `Rejected` if invalid; return the changes."""

    def _change(self, subgoal_id: str, detail: str, predicate_id: str | None = None) -> Change:
        return Change(op=self.op, subgoal_id=subgoal_id, predicate_id=predicate_id, detail=detail)


class AddOp(OpBase):
    """Insert a new active subgoal at `position`."""

    op: Literal["add"] = "add"
    content: Text
    position: StrictInt

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        index = _insert_index(self.position, state)
        subgoal = Subgoal(
            subgoal_id=_new_id(state, "sg"), content=self.content, start_node_id=node_id
        )
        state.agenda.insert(index, subgoal)
        return [self._change(subgoal.subgoal_id, f"{self.content} (at {index})")]


class RewriteOp(OpBase):
    """Replace the content of an active subgoal."""

    op: Literal["rewrite"] = "rewrite"
    subgoal_id: str
    content: Text

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        if subgoal.content == self.content:
            return []
        subgoal.content = self.content
        return [self._change(subgoal.subgoal_id, self.content)]


class ReorderOp(OpBase):
    """Set the agenda order; `subgoal_ids` lists every active id exactly once."""

    op: Literal["reorder"] = "reorder"
    subgoal_ids: list[str]

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        old = state.active_ids()
        _check_permutation(self.subgoal_ids, old)
        by_id = {s.subgoal_id: s for s in state.agenda}
        state.agenda = [by_id[i] for i in self.subgoal_ids]
        return [
            self._change(i, f"position {old.index(i)} -> {new}")
            for new, i in enumerate(self.subgoal_ids)
            if old.index(i) != new
        ]


class _ResolveOp(OpBase):
    """Move an active subgoal to the history with a result."""

    outcome: ClassVar[SubgoalStatus]
    subgoal_id: str
    result: Text

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        state.agenda.remove(subgoal)
        subgoal.status = self.outcome
        subgoal.result = self.result
        subgoal.completion_node_id = node_id
        state.history.append(HistoryRecord(subgoal=subgoal))
        return [self._change(subgoal.subgoal_id, self.result)]


class CompleteOp(_ResolveOp):
    """Resolve an active subgoal as done."""

    op: Literal["complete"] = "complete"
    outcome: ClassVar[SubgoalStatus] = "done"


class AbandonOp(_ResolveOp):
    """Resolve an active subgoal as abandoned."""

    op: Literal["abandon"] = "abandon"
    outcome: ClassVar[SubgoalStatus] = "abandoned"


class ReopenOp(OpBase):
    """Put the latest resolution of a subgoal back on the agenda as attempt + 1."""

    op: Literal["reopen"] = "reopen"
    subgoal_id: str
    position: StrictInt

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        previous = _latest_resolved(state, self.subgoal_id)
        index = _insert_index(self.position, state)
        subgoal = previous.model_copy(
            deep=True,
            update={
                "status": "active",
                "result": None,
                "attempt": previous.attempt + 1,
                "start_node_id": node_id,
                "completion_node_id": None,
            },
        )
        state.agenda.insert(index, subgoal)
        return [self._change(subgoal.subgoal_id, f"attempt {subgoal.attempt} (at {index})")]


class AddPredicateOp(OpBase):
    """Attach a new verification predicate to an active subgoal."""

    op: Literal["add_predicate"] = "add_predicate"
    subgoal_id: str
    content: Text
    status: PredicateStatus

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        _check_unique_content(subgoal, self.content)
        predicate = Predicate(
            predicate_id=_new_id(state, "pc"),
            content=self.content,
            status=self.status,
            update_node_id=node_id,
        )
        subgoal.predicates.append(predicate)
        detail = f"{self.content} ({self.status})"
        return [self._change(subgoal.subgoal_id, detail, predicate.predicate_id)]


class UpdatePredicateOp(OpBase):
    """Set the status of a predicate."""

    op: Literal["update_predicate"] = "update_predicate"
    subgoal_id: str
    predicate_id: str
    status: PredicateStatus

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        predicate = _predicate(subgoal, self.predicate_id)
        if predicate.status == self.status:
            return []
        detail = f"{predicate.status} -> {self.status}"
        predicate.status = self.status
        predicate.update_node_id = node_id
        return [self._change(subgoal.subgoal_id, detail, predicate.predicate_id)]


class RewritePredicateOp(OpBase):
    """Replace the content of a predicate (its status is kept)."""

    op: Literal["rewrite_predicate"] = "rewrite_predicate"
    subgoal_id: str
    predicate_id: str
    content: Text

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        predicate = _predicate(subgoal, self.predicate_id)
        if predicate.content == self.content:
            return []
        _check_unique_content(subgoal, self.content, skip=predicate.predicate_id)
        predicate.content = self.content
        predicate.update_node_id = node_id
        return [self._change(subgoal.subgoal_id, self.content, predicate.predicate_id)]


class RemovePredicateOp(OpBase):
    """Delete a predicate from an active subgoal."""

    op: Literal["remove_predicate"] = "remove_predicate"
    subgoal_id: str
    predicate_id: str

    def apply_to(self, state: StateRecord, node_id: str) -> list[Change]:
        subgoal = _active(state, self.subgoal_id)
        predicate = _predicate(subgoal, self.predicate_id)
        subgoal.predicates.remove(predicate)
        return [self._change(subgoal.subgoal_id, predicate.content, predicate.predicate_id)]


_OP_CLASSES: tuple[type[OpBase], ...] = (
    AddOp,
    RewriteOp,
    ReorderOp,
    CompleteOp,
    AbandonOp,
    ReopenOp,
    AddPredicateOp,
    UpdatePredicateOp,
    RewritePredicateOp,
    RemovePredicateOp,
)
_OPS_BY_NAME: dict[str, type[OpBase]] = {cls.model_fields["op"].default: cls for cls in _OP_CLASSES}

Op = Annotated[
    AddOp
    | RewriteOp
    | ReorderOp
    | CompleteOp
    | AbandonOp
    | ReopenOp
    | AddPredicateOp
    | UpdatePredicateOp
    | RewritePredicateOp
    | RemovePredicateOp,
    Field(discriminator="op"),
]
OP_ADAPTER: TypeAdapter[Op] = TypeAdapter(Op)


def parse_op(raw: object) -> OpBase:
    try:
        return OP_ADAPTER.validate_python(raw)
    except ValidationError as exc:
        raise Rejected(*(_describe(e, raw) for e in exc.errors())) from None


def op_label(raw: object) -> str:
    name = raw.get("op") if isinstance(raw, dict) else getattr(raw, "op", None)
    return name if isinstance(name, str) else "?"


def _describe(error: ErrorDetails, raw: object) -> str:
    """One readable line for one pydantic error."""
    loc = list(error["loc"])
    name = op_label(raw)
    if loc and loc[0] == name:
        loc = loc[1:]
    path = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc).lstrip(".")
    kind = error["type"]
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        shown = "missing field 'op'" if kind == "union_tag_not_found" else f"unknown op {name!r}"
        return f"{shown}; expected one of: {', '.join(_OPS_BY_NAME)}"
    if kind == "missing":
        return f"missing field '{path}'"
    if kind == "extra_forbidden":
        return f"unknown field '{path}'; fields: {', '.join(_OPS_BY_NAME[name].model_fields)}"
    return f"{path}: {error['msg']}" if path else error["msg"]


def _new_id(state: StateRecord, prefix: Literal["sg", "pc"]) -> str:
    if prefix == "sg":
        state.next_subgoal += 1
        return f"sg{state.next_subgoal - 1}"
    state.next_predicate += 1
    return f"pc{state.next_predicate - 1}"


def _insert_index(position: int, state: StateRecord) -> int:
    size = len(state.agenda)
    if not 0 <= position <= size:
        raise Rejected(f"position {position} out of range 0..{size} ({size} = end of agenda)")
    return position


def _active(state: StateRecord, subgoal_id: str) -> Subgoal:
    for subgoal in state.agenda:
        if subgoal.subgoal_id == subgoal_id:
            return subgoal
    active = id_list(state.active_ids())
    resolved = _latest(state, subgoal_id)
    if resolved is None:
        raise Rejected(f"unknown subgoal_id {subgoal_id!r}; active: {active}")
    raise Rejected(
        f"subgoal_id {subgoal_id!r} is {resolved.status}, not active (reopen it first);"
        f" active: {active}"
    )


def _latest(state: StateRecord, subgoal_id: str) -> Subgoal | None:
    """The most recent resolution of `subgoal_id` in the history, if any."""
    matches = [r.subgoal for r in state.history if r.subgoal.subgoal_id == subgoal_id]
    return matches[-1] if matches else None


def _latest_resolved(state: StateRecord, subgoal_id: str) -> Subgoal:
    active = state.active_ids()
    resolved = dict.fromkeys(r.subgoal.subgoal_id for r in state.history)
    reopenable = id_list([i for i in resolved if i not in active])
    if subgoal_id in active:
        raise Rejected(f"subgoal_id {subgoal_id!r} is already active; resolved: {reopenable}")
    previous = _latest(state, subgoal_id)
    if previous is None:
        raise Rejected(f"unknown subgoal_id {subgoal_id!r}; resolved: {reopenable}")
    return previous


def _check_permutation(ids: list[str], active: list[str]) -> None:
    counts = {i: ids.count(i) for i in ids}
    problems = [
        f"{label}: {', '.join(found)}; list every active id exactly once: {id_list(active)}"
        for label, found in (
            ("not active", [i for i in counts if i not in active]),
            ("duplicated", [i for i, c in counts.items() if c > 1 and i in active]),
            ("missing", [i for i in active if i not in counts]),
        )
        if found
    ]
    if problems:
        raise Rejected(*problems)


def _predicate(subgoal: Subgoal, predicate_id: str) -> Predicate:
    for predicate in subgoal.predicates:
        if predicate.predicate_id == predicate_id:
            return predicate
    known = id_list([p.predicate_id for p in subgoal.predicates])
    raise Rejected(
        f"unknown predicate_id {predicate_id!r} in {subgoal.subgoal_id}; predicates: {known}"
    )


def _check_unique_content(subgoal: Subgoal, content: str, skip: str | None = None) -> None:
    for predicate in subgoal.predicates:
        if predicate.predicate_id != skip and text_key(predicate.content) == text_key(content):
            raise Rejected(
                f"{subgoal.subgoal_id} already has predicate {predicate.predicate_id}"
                f" with content {predicate.content!r}"
            )
