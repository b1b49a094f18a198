"""The task state T_t = (agenda A_t, history H_t): created for a VLN instruction or an
ObjectNav category, revised by batches of operations (all or nothing), rendered for the
prompts and stored as JSON."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from navprobe.memory.task_state.operations import (
    ApplyResult,
    Change,
    OpBase,
    Rejected,
    op_label,
    parse_op,
)
from navprobe.memory.task_state.records import (
    StateRecord,
    Subgoal,
    clean_text,
    render_predicate,
    render_record,
)


class TaskState(StateRecord):
    """Goal, agenda (active subgoals, priority = position, 0 first) and history."""

    @classmethod
    def for_vln(cls, instruction: str, clauses: list[str], node_id: str) -> TaskState:
        """VLN start: the route-level objectives, in instruction order, form the agenda."""
        if not clauses:
            raise ValueError("clauses must not be empty")
        agenda = [
            Subgoal(subgoal_id=f"sg{n}", content=clause, start_node_id=node_id)
            for n, clause in enumerate(clauses, start=1)
        ]
        return cls(goal=instruction, agenda=agenda, next_subgoal=len(agenda) + 1)

    @classmethod
    def for_objectnav(cls, category: str) -> TaskState:
        """ObjectNav start: empty agenda, search objectives are added online."""
        return cls(goal=f"find a {clean_text(category)} and stop close to it")

    def apply(self, ops: Sequence[dict[str, Any] | OpBase], node_id: str) -> ApplyResult:
        """Apply `ops` in order, all-or-nothing; on failure the state is unchanged."""
        if not node_id.strip():
            raise ValueError("node_id must not be empty")
        draft = self.model_copy(deep=True)
        changes: list[Change] = []
        for number, raw in enumerate(ops, start=1):
            try:
                changes += parse_op(raw).apply_to(draft, node_id)
            except Rejected as rejected:
                prefix = f"op {number} ({op_label(raw)}): "
                return ApplyResult(ok=False, errors=tuple(prefix + p for p in rejected.problems))
        for name in type(self).model_fields:
            setattr(self, name, getattr(draft, name))
        return ApplyResult(ok=True, changes=tuple(changes))

    def is_complete(self) -> bool:
        """True when the agenda is empty."""
        return not self.agenda

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict; `from_dict` restores an equal state."""
        return self.model_dump(mode="json")

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TaskState:
        """Validated inverse of `to_dict`."""
        return cls.model_validate(data)

    def render(self) -> str:
        """Compact prompt text: goal, agenda in priority order, then history."""
        lines = [f"Goal: {self.goal}"]
        lines.append("Agenda (priority order, 0 first):" if self.agenda else "Agenda: empty")
        for index, subgoal in enumerate(self.agenda):
            lines.append(
                f"{index}. {subgoal.subgoal_id} [{subgoal.status}, attempt {subgoal.attempt},"
                f" since {subgoal.start_node_id}] {subgoal.content}"
            )
            lines += [f"   {render_predicate(p)}" for p in subgoal.predicates]
        lines.append("History (oldest first):" if self.history else "History: none")
        lines += [f"- {render_record(r)}" for r in self.history]
        return "\n".join(lines)
