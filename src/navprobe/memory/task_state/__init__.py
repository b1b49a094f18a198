"""Task state T_t = (agenda A_t, history H_t) and the operations that revise it (spec 2).

Modules: `records` (predicates, subgoals, history records, the validated state data),
`operations` (the operations, their validation and error text) and `state` (`TaskState`:
creation, all-or-nothing apply, render). Import from here.

The executive sends operations as JSON objects discriminated by ``op``; every field an
operation lists is required. `TaskState.apply` runs a batch in order on a copy and commits
only if every operation is valid. Otherwise the state is untouched and the error has one
line per problem, ops numbered from 1, e.g.
``op 2 (complete): unknown subgoal_id 'sg9'; active: sg1, sg3``.

Conventions:
- ``position`` indexes the agenda (0 = pursued first) and must lie in ``0..len(agenda)``
  (``len`` appends); out-of-range positions are errors, never clamped.
- Text is stripped and whitespace-collapsed to one line and must not be empty. Predicate
  contents are unique within their subgoal, compared case-insensitively.
- Ids count up from 1 and are never reused. ``reopen`` keeps the subgoal id and its
  predicates with attempt + 1; the earlier resolution stays in the (append-only) history.
- A change that changes nothing (same content, status or order) is accepted, not stamped
  and not reported.
"""

from __future__ import annotations

from navprobe.memory.task_state.operations import (
    OP_ADAPTER,
    AbandonOp,
    AddOp,
    AddPredicateOp,
    ApplyResult,
    Change,
    CompleteOp,
    Op,
    OpBase,
    OpName,
    RemovePredicateOp,
    ReopenOp,
    ReorderOp,
    RewriteOp,
    RewritePredicateOp,
    UpdatePredicateOp,
)
from navprobe.memory.task_state.records import (
    HistoryRecord,
    Predicate,
    PredicateStatus,
    Subgoal,
    SubgoalStatus,
    Text,
)
from navprobe.memory.task_state.state import TaskState

__all__ = [
    "OP_ADAPTER",
    "AbandonOp",
    "AddOp",
    "AddPredicateOp",
    "ApplyResult",
    "Change",
    "CompleteOp",
    "HistoryRecord",
    "Op",
    "OpBase",
    "OpName",
    "Predicate",
    "PredicateStatus",
    "RemovePredicateOp",
    "ReopenOp",
    "ReorderOp",
    "RewriteOp",
    "RewritePredicateOp",
    "Subgoal",
    "SubgoalStatus",
    "TaskState",
    "Text",
    "UpdatePredicateOp",
]
