"""What each reasoning role is given: typed, robot-legal contexts.

A context carries both what a vision model reads (rendered text and images) and the
structured state it was rendered from (detections, the map, memory), so that the
scripted reasoner can reason on the same information without parsing text. Images are
RGB uint8 arrays; positions are world metres (Habitat frame).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import Detection
from navprobe.mapping.fss import Candidate
from navprobe.mapping.occupancy import OccupancyMap
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import MemoryIndex
from navprobe.memory.knowledge import EntityKnowledge
from navprobe.memory.retrieval import EvidenceBatch, Workspace
from navprobe.memory.task_state import TaskState
from navprobe.memory.working_memory import WorkingMemory
from navprobe.reasoning.roles import Conclusion, SkillAction


@dataclass
class AgendaContext:
    """Step 0 of a VLN episode: the instruction to split into route-level objectives."""

    instruction: str


@dataclass
class CategoriesContext:
    """Step 0: which landmark categories are worth detecting for this goal."""

    goal: str
    kind: str  # "vln" | "objectnav"
    target: str | None = None  # the ObjectNav category


@dataclass
class PlaceContext:
    """A new place: its 4 views (front, left, back, right) and their detections."""

    node_id: str
    views: list[np.ndarray]
    detections: list[Detection]


@dataclass
class ExecutiveContext:
    """One executive round of a decision.

    `task_state` is None in the `no_task_state` ablation. `evidence` is the batch the
    previous round retrieved (its images are attached to this call only); `can_retrieve`
    says whether a new request is allowed (after step 0, rounds left, fields left).
    `terminal_check` marks the check that opens the decision after a Stop: the views
    are the fresh panorama at the approach's endpoint, `stop_objective` is what the
    policy said it stopped at, `approach_frames` the frames of the approach move.
    `working_memory` is what happened earlier in this decision.
    """

    goal: str
    kind: str
    decision: int
    round: int
    node_id: str
    pose: Pose
    floor: int
    views: list[np.ndarray]
    detections: list[Detection]
    task_state: TaskState | None
    index: MemoryIndex
    index_text: str
    graph: EpisodicGraph
    knowledge: EntityKnowledge
    occupancy: OccupancyMap
    workspace: Workspace
    evidence: EvidenceBatch | None
    can_retrieve: bool
    terminal_check: bool = False
    preloaded_images: list[np.ndarray] = field(default_factory=list)  # full_graph ablation
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stop_objective: str | None = None
    approach_frames: list[np.ndarray] = field(default_factory=list)


@dataclass
class EkmContext:
    """Consolidation after a decision with retrieval: text only."""

    node_id: str
    text: str
    retrieved: list[str]
    workspace: Workspace
    knowledge: EntityKnowledge
    graph: EpisodicGraph


@dataclass
class SkillContext:
    """Action selection: the executive's output and the labelled current views.

    `stored` marks a planning viewpoint switched to by Backtrack: the views are the
    stored panorama of `node_id` and the robot has not moved; `anchors` are the visited
    places a Backtrack may switch to now (empty when no switch is left).
    """

    goal: str
    kind: str
    decision: int
    node_id: str
    pose: Pose
    floor: int
    task_state: TaskState | None
    assessment: str
    conclusions: list[Conclusion]
    views: list[np.ndarray]  # with visited nodes and landmark boxes drawn
    bev: np.ndarray
    candidates: list[Candidate]
    detections: list[Detection]
    graph: EpisodicGraph
    occupancy: OccupancyMap
    stairs_visible: bool = False
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stored: bool = False
    anchors: list[str] = field(default_factory=list)


@dataclass
class GroundContext:
    """Grounding an action onto one labelled waypoint, or none.

    `pose` is the robot's real pose. `stored_at` names the planning viewpoint after a
    Backtrack switch: the views are that place's stored panorama, where the robot is not.
    """

    action: SkillAction
    candidates: list[Candidate]
    views: list[np.ndarray]  # with numbered candidate circles
    bev: np.ndarray
    pose: Pose
    graph: EpisodicGraph
    attempt: int
    previous_failure: str | None = None
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stored_at: str | None = None
