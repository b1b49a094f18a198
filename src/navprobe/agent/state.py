"""Everything the agent remembers during one episode, and the per-decision step record."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from navprobe.agent.stairs import StairMove
from navprobe.core.observation import Detection, MoveOutcome, View
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.records import RECORDS, RecordStore
from navprobe.memory.task_state import TaskState
from navprobe.perception.detector import Detector
from navprobe.reasoning.result import CallResult

APPROACH_FRAMES = 4  # movement frames of an approach shown to the terminal check


@dataclass(frozen=True)
class PendingStop:
    """A Stop that the next decision's terminal check judges: the stop objective the
    policy stated (the task's stopping relation), the plan of the Stop action that
    preceded (its approach and reason), up to `APPROACH_FRAMES` frames of the approach
    move (record ids, spread over the move; none for "stay"), and for "stay" the place
    to reuse (no move, so no new panorama). Only an approach that reached its waypoint
    is checked; a failed one is reported as a failed move."""

    objective: str
    plan: str = ""
    frame_ids: tuple[str, ...] = ()
    stay_place: Place | None = None

    @classmethod
    def after(cls, objective: str, plan: str, frame_ids: tuple[str, ...]) -> PendingStop:
        n = len(frame_ids)
        if n <= APPROACH_FRAMES:
            return cls(objective, plan, frame_ids)
        picks = sorted({round(i * (n - 1) / (APPROACH_FRAMES - 1)) for i in range(APPROACH_FRAMES)})
        return cls(objective, plan, tuple(frame_ids[i] for i in picks))


@dataclass
class EpisodeMemory:
    """Task state, episodic graph, knowledge, map and the detector of one episode."""

    goal: str
    kind: str
    store: RecordStore
    graph: EpisodicGraph
    knowledge: EntityKnowledge
    occupancy: OccupancyMap
    task_state: TaskState | None
    detector: Detector | None = None
    last_outcome: MoveOutcome | None = None
    last_frame_ids: tuple[str, ...] = ()  # the record ids of `last_outcome.frames`
    last_node: str | None = None
    last_skill: str = ""  # the skill whose move `last_outcome` is, as the trace names it
    last_vertical: StairMove | None = None  # the VerticalMove made, judged at arrival
    pending_stop: PendingStop | None = None  # a Stop whose terminal check opens the next decision
    assessments: list[str] = field(default_factory=list)
    # the refs the latest executive rounds inspected (every ref under full_graph, whose
    # preload shows them all): what the skill policy's and the grounder's BEVs draw
    inspected: list[str] = field(default_factory=list)

    @classmethod
    def create(cls, goal: str, kind: str, folder: Path) -> EpisodeMemory:
        store = RecordStore(folder / RECORDS)
        return cls(goal, kind, store, EpisodicGraph(store), EntityKnowledge(), OccupancyMap(),
                   None)  # fmt: skip


CONNECTION_KINDS = ("connection", "timeout")


@dataclass(frozen=True)
class CallFailure:
    """A model call that ended without a valid reply: its error, and `connection` when
    its last attempt could not reach the model (connection refused or time-out)."""

    error: str
    connection: bool

    @classmethod
    def of(cls, result: CallResult) -> CallFailure:
        last = result.records[-1].error_kind if result.records else None
        return cls(result.error or "no reply", last in CONNECTION_KINDS)


@dataclass
class StepRecord:
    """The trace line of one decision, filled as the decision runs."""

    decision: int
    data: dict[str, Any] = field(default_factory=dict)
    retrieval_rounds: list[dict[str, Any]] = field(default_factory=list)
    ekm_ops: list[dict[str, Any]] = field(default_factory=list)
    model_calls: list[dict[str, Any]] = field(default_factory=list)
    action: dict[str, Any] = field(default_factory=dict)
    failed_call: CallFailure | None = None  # the first call of this decision that failed

    def calls(self, result: CallResult) -> CallResult:
        """Record a call's attempts (and its failure); returns the result for chaining."""
        self.model_calls += [r.to_dict() for r in result.records]
        if not result.ok and self.failed_call is None:
            self.failed_call = CallFailure.of(result)
        return result

    def to_dict(self) -> dict[str, Any]:
        return {
            "decision": self.decision,
            **self.data,
            "retrieval_rounds": self.retrieval_rounds,
            "ekm_ops": self.ekm_ops,
            "model_calls": self.model_calls,
            "action": self.action,
        }


@dataclass
class Place:
    """The place a decision reasons about: its node, views and detections."""

    node_id: str
    views: list[View]
    detections: list[Detection]
