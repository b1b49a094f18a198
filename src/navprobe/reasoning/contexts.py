"""What each reasoning role is given: typed, robot-legal contexts.

**Rule: a role's context holds its rendered text and images and, beside them, only the
structured data they were drawn from** (their structured twins):

- the memory index: `MemoryIndex` entries (ref, floor, tied refs, counts, knowledge,
  fields; positions only with `index_geometry`), never the graph it was built from;
- the current views: `PlaceViews` (the robot's own pose, each view's camera pose, each
  detection with its category, score, box, landmark ref and world point, the visited
  places marked on the views, the path of the arriving move drawn on them);
- the task state, the decision's working memory, the candidates;
- retrieved evidence: `EvidenceBatch` records (structured `memory.evidence_records`
  that its text renders) and, per image, what it shows (`EvidenceImage.shows`: the
  camera pose and boxes of a view, a drawn path, the twin of a map);
- a shown BEV: its `BevTwin` (drawn nodes, edges with paths, landmarks, candidates,
  the agent pose and trail), never the occupancy grid.

No `EpisodicGraph`, `EntityKnowledge`, `OccupancyMap` or `RecordStore` reaches a
reasoner (tests/test_context_boundary.py walks every context of real episodes). A
model has no memory across calls, and neither may the scripted reasoner: what it knows
of the past is what the index, the working memory and the evidence it retrieves show.

A detection's world point is kept: it is what the view's depth says of where the seen
object stands (the robot's own perception), the reading a model makes by eye from the
same image. Images are RGB uint8 arrays; positions are world metres (Habitat frame),
yaws radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import Detection
from navprobe.mapping.fss import Candidate
from navprobe.mapping.overlays import BevTwin
from navprobe.memory.index import MemoryIndex
from navprobe.memory.knowledge import KnowledgeItem
from navprobe.memory.retrieval import EvidenceBatch, FullGraphContext, Workspace
from navprobe.memory.task_state import TaskState
from navprobe.memory.working_memory import WorkingMemory
from navprobe.reasoning.roles import Conclusion, SkillAction

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SeenObject:
    """A detection in one of the current views: landmark ref, category, score, pixel box
    (x0, y0, x1, y1), view index (0-3) and its world point from depth (metres)."""

    ref: str
    category: str
    score: float
    box: tuple[int, int, int, int]
    view: int
    position: Vec3


@dataclass(frozen=True)
class PlaceViews:
    """The structured twin of a place's 4 views as shown: the place, its floor, the
    robot's base pose there, each view's camera pose, the detections (with their refs
    as boxed on the views), the visited places marked on the views ((ref, view index,
    world point)) and the drawn path of the move that arrived (world points)."""

    node_id: str
    floor: int
    pose: Pose
    cameras: tuple[Pose, ...]
    objects: tuple[SeenObject, ...] = ()
    marks: tuple[tuple[str, int, Vec3], ...] = ()
    arrived: tuple[Vec3, ...] = ()


@dataclass(frozen=True)
class PlaceMark:
    """A visited place as the visited-places list shows it: ref, floor, base position."""

    ref: str
    floor: int
    position: Vec3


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
    are the fresh panorama at the approach's endpoint, `stop_objective` the stopping
    relation the policy stated, `stop_plan` the preceding Stop action's plan (approach
    and reason), `approach_frames` the frames of the approach move. `stored` marks a
    reassessment after a Backtrack switch: the views and pose are the stored ones of
    `node_id`, where the robot is not.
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
    current: PlaceViews  # the twin of `views`
    task_state: TaskState | None
    index: MemoryIndex
    index_text: str
    workspace: Workspace
    evidence: EvidenceBatch | None
    can_retrieve: bool
    terminal_check: bool = False
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stop_objective: str | None = None
    stop_plan: str | None = None
    stored: bool = False  # after a Backtrack switch: `views` are `node_id`'s stored ones
    approach_frames: list[np.ndarray] = field(default_factory=list)
    inspected_bev: np.ndarray | None = None  # the workspace's cumulative BEV, once inspected
    inspected: BevTwin | None = None  # what it draws
    preload: FullGraphContext | None = None  # full_graph: its text, images and records


@dataclass
class EkmContext:
    """Consolidation at the end of a decision with retrieval: text only, the decision's
    rounds (query, items, conclusion), task-state updates and the retrieved refs'
    knowledge, no raw records or images. Beside it, the refs it may change, the
    workspace its rounds are rendered from and the knowledge items of the retrieved
    refs (all rendered in `text`)."""

    node_id: str
    text: str
    retrieved: list[str]
    workspace: Workspace
    known: dict[str, tuple[KnowledgeItem, ...]] = field(default_factory=dict)


@dataclass
class SkillContext:
    """Action selection: the executive's output and the labelled current views.

    `stored` marks a planning viewpoint switched to by Backtrack: the views are the
    stored panorama of `node_id` and the robot has not moved; `anchors` are the visited
    places a Backtrack may switch to now (empty when no switch is left). The BEV is the
    cumulative BEV of what the executive inspected in this decision (every entity under
    `full_graph`), and there is none when it inspected nothing (NAVPROBE_SPEC section 6).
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
    current: PlaceViews  # their twin
    inspected: list[str]  # the refs on the BEV (inspected, and inspected edges' ends)
    bev: np.ndarray | None  # their cumulative BEV; None when nothing was inspected
    bev_twin: BevTwin | None  # what the BEV draws
    candidates: list[Candidate]
    detections: list[Detection]
    places: tuple[PlaceMark, ...]  # the visited-places list
    stairs_visible: bool = False
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stored: bool = False
    anchors: list[str] = field(default_factory=list)


@dataclass
class GroundContext:
    """Grounding an action onto one labelled waypoint, or none.

    `pose` is the robot's real pose. `stored_at` names the planning viewpoint after a
    Backtrack switch: the views are that place's stored panorama, where the robot is not.
    Earlier grounding feedback of the decision is in `working_memory`.
    """

    action: SkillAction
    candidates: list[Candidate]
    views: list[np.ndarray]  # with numbered candidate circles
    bev: np.ndarray
    bev_twin: BevTwin  # what the BEV draws
    pose: Pose
    working_memory: WorkingMemory = field(default_factory=WorkingMemory)
    stored_at: str | None = None
