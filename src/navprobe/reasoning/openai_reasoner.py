"""The `Reasoner` on an OpenAI-compatible vision model: prompt files plus contexts.

Each role renders its prompt file (`prompts.py`) with fields from the typed context,
sends one system and one user message (the user text, then each image directly after
a text part with its caption, "image k: ...", in the order its "Images" list names
them, as the authors place each image after the caption that names it), and returns
the backend's `CallResult`. Images:
place_memory the 4 views; executive the previous round's evidence (or the full_graph
preload) first, so the numbering of the evidence listing holds, then the 4 current
views and, once something was inspected, the workspace's cumulative BEV; skill_policy
and grounder the 4 drawn views and the BEV. initial_agenda, landmark_categories and
ekm are text only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navprobe.core.geometry import Pose
from navprobe.core.observation import DIRECTIONS, Detection
from navprobe.mapping.fss import Candidate
from navprobe.mapping.overlays import BEV_LONG_SIDE_MAX_PX
from navprobe.memory.evidence_records import fmt_deg, fmt_xz, ground_distance
from navprobe.memory.task_state import TaskState
from navprobe.reasoning.backend import OpenAIBackend
from navprobe.reasoning.contexts import (
    AgendaContext,
    CategoriesContext,
    EkmContext,
    ExecutiveContext,
    GroundContext,
    PlaceContext,
    PlaceMark,
    PlaceViews,
    SkillContext,
)
from navprobe.reasoning.messages import Image, Message
from navprobe.reasoning.prompts import load_prompt
from navprobe.reasoning.result import CallResult
from navprobe.reasoning.roles import (
    Conclusion,
    EkmReply,
    ExecutiveReply,
    GrounderReply,
    InitialAgendaReply,
    LandmarkCategoriesReply,
    PlaceMemoryReply,
    SkillReply,
)
from navprobe.reasoning.structured import Check, T

Captioned = list[tuple[str, np.ndarray | Image]]
BEV_MAX_SIZE = (BEV_LONG_SIDE_MAX_PX, BEV_LONG_SIDE_MAX_PX)
INSPECTED_BEV = "BEV of the entities inspected in this decision"


class OpenAIReasoner:
    """Every reasoning role as one call of an `OpenAIBackend`."""

    name = "openai"

    def __init__(self, backend: OpenAIBackend) -> None:
        self.backend = backend
        self._thread: _Thread | None = None  # the executive's conversation in a decision

    def close(self) -> None:
        """Close the backend (its HTTP client and response cache)."""
        self.backend.close()

    def in_use(self) -> dict:
        """What the requests carry now (see `OpenAIBackend.in_use`)."""
        return self.backend.in_use()

    def initial_agenda(self, ctx: AgendaContext) -> CallResult[InitialAgendaReply]:
        """Split the VLN instruction into route-level objectives."""
        return self._ask("initial_agenda", InitialAgendaReply, {"instruction": ctx.instruction})

    def landmark_categories(self, ctx: CategoriesContext) -> CallResult[LandmarkCategoriesReply]:
        """The landmark categories worth detecting for the goal."""
        fields = {"kind": ctx.kind, "goal": ctx.goal, "target": ctx.target or "none"}
        return self._ask("landmark_categories", LandmarkCategoriesReply, fields)

    def place_memory(self, ctx: PlaceContext) -> CallResult[PlaceMemoryReply]:
        """One sentence for a new place and one per view direction."""
        fields = {"node_id": ctx.node_id, "detections": _detections(ctx.detections)}
        return self._ask("place_memory", PlaceMemoryReply, fields, _views(ctx.node_id, ctx.views))

    def executive(
        self, ctx: ExecutiveContext, check: Check[ExecutiveReply]
    ) -> CallResult[ExecutiveReply]:
        """One executive round: conclusion, assessment, task-state ops, retrieval. The
        rounds of one decision at one place continue one conversation: the first opens
        it with what stays the same (views, detections, index), each adds its round
        after the executive's reply to the one before, so each prompt starts with the
        previous one."""
        opening, this_round = _opening_images(ctx), _round_images(ctx)
        fields = {
            "kind": ctx.kind,
            "goal": ctx.goal,
            "decision": str(ctx.decision),
            "round": str(ctx.round),
            "place": _place(ctx.node_id, ctx.floor, ctx.pose, ctx.stored),
            "images": _captions(opening),
            "detections": _landmark_detections(ctx.current),
            "index": ctx.index_text,
            "retrieval": _retrieval(ctx),
            "terminal_check": _terminal(ctx),
            "round_images": _captions(this_round),
            "task_state": _task_state(ctx.task_state),
            "workspace": ctx.workspace.text(),
            "working_memory": ctx.working_memory.text(),
            "evidence": ctx.evidence.text() if ctx.evidence else "none",
        }
        system, user, round_text = load_prompt("executive").render(**fields)
        key = (ctx.goal, ctx.decision, ctx.node_id, ctx.stored)
        new = [round_text, *_captioned_parts(this_round)]
        thread = self._thread if self._thread is not None and self._thread.key == key else None
        if thread is not None:
            messages = [*thread.messages, Message.user(*new)]
        else:
            opened = Message.user(user, *_captioned_parts(opening), *new)
            messages = [Message.system(system), opened]
        result = self.backend.call("executive", messages, ExecutiveReply, check=check)
        reply = [Message.assistant(result.reply.model_dump_json())] if result.ok else None
        self._thread = _Thread(key, [*messages, *reply]) if reply else None
        return result

    def ekm(self, ctx: EkmContext, check: Check[EkmReply]) -> CallResult[EkmReply]:
        """Knowledge operations on the refs retrieved in this decision (text only)."""
        fields = {"node_id": ctx.node_id, "refs": ", ".join(ctx.retrieved), "record": ctx.text}
        return self._ask("ekm", EkmReply, fields, check=check)

    def skill_policy(self, ctx: SkillContext, check: Check[SkillReply]) -> CallResult[SkillReply]:
        """The next parameterised action."""
        fields = {
            "kind": ctx.kind,
            "goal": ctx.goal,
            "decision": str(ctx.decision),
            "place": _place(ctx.node_id, ctx.floor, ctx.pose, ctx.stored),
            "stairs": "yes" if ctx.stairs_visible else "no",
            "task_state": _task_state(ctx.task_state),
            "assessment": ctx.assessment,
            "conclusions": _conclusions(ctx.conclusions),
            "visited": _visited(ctx.places, ctx.node_id, ctx.pose, ctx.stored),
            "candidates": _candidate_counts(ctx.candidates),
            "detections": _detections(ctx.detections),
            "working_memory": ctx.working_memory.text(),
            "viewpoint": _viewpoint(ctx),
            "anchors": ", ".join(ctx.anchors) or "none (Backtrack is not possible now)",
            "inspected": _inspected(ctx.inspected),
        }
        prefix = "stored view " if ctx.stored else "current view "
        images = _views(ctx.node_id, ctx.views, prefix)
        if ctx.bev is not None:
            images.append((INSPECTED_BEV, _legible(ctx.bev)))  # as the executive is shown it
        return self._ask("skill_policy", SkillReply, fields, images, check)

    def grounder(
        self, ctx: GroundContext, check: Check[GrounderReply]
    ) -> CallResult[GrounderReply]:
        """The candidate label that fits the action, or none."""
        fields = {
            "action": ctx.action.model_dump_json(),
            "place": _where(ctx.pose) + _stored_note(ctx.stored_at),
            "candidates": "\n".join(_candidate(c) for c in ctx.candidates) or "none",
            "working_memory": ctx.working_memory.text(),
        }
        images = [
            *_labelled_views(ctx.views, ctx.candidates, ctx.stored_at),
            ("BEV map with labels", _legible(ctx.bev)),
        ]
        return self._ask("grounder", GrounderReply, fields, images, check)

    def _ask(
        self,
        role: str,
        schema: type[T],
        fields: dict[str, str],
        images: Captioned | None = None,
        check: Check[T] | None = None,
    ) -> CallResult[T]:
        """Render `role`'s prompt (with the "images" entry when images are given) and call
        the backend with each image after its caption."""
        if images is not None:
            fields = {**fields, "images": _captions(images)}
        system, user, _ = load_prompt(role).render(**fields)
        messages = [Message.system(system), Message.user(user, *_captioned_parts(images or ()))]
        return self.backend.call(role, messages, schema, check=check)


def _legible(bev: np.ndarray) -> Image:
    """A labelled BEV sent at its own size (drawn legible: `mapping.overlays`), not
    shrunk to the camera views' size."""
    return Image(bev, max_size=BEV_MAX_SIZE)


def _own_size(evidence: np.ndarray) -> Image:
    """A memory evidence image sent at its own size: it was scaled before its labels were
    drawn (`memory.evidence_images`), and a movement sheet's tiles must not shrink below
    `MOVEMENT_TILE`."""
    return Image(evidence, max_size=(evidence.shape[1], evidence.shape[0]))


def _captions(images: Captioned) -> str:
    """The prompt's "Images" entry: how many follow; each caption goes with its image."""
    if not images:
        return "none"
    return (f"{len(images)} images follow this text, each directly after its caption line "
            f"(image 1 to image {len(images)})")  # fmt: skip


def _captioned_parts(images: Captioned) -> list:
    """Each image preceded by its caption line: text, image, text, image..."""
    parts: list = []
    for i, (caption, image) in enumerate(images, start=1):
        parts += [f"image {i}: {caption}", image]
    return parts


def _views(node_id: str, views: Sequence[np.ndarray], prefix: str = "") -> Captioned:
    """The 4 views of a place, captioned `<prefix><node> <direction>`."""
    return [(f"{prefix}{node_id} {d}", v) for d, v in zip(DIRECTIONS, views, strict=True)]


def _labelled_views(views: Sequence[np.ndarray], candidates: Sequence[Candidate],
                    stored_at: str | None = None) -> Captioned:  # fmt: skip
    """The views planned from (current, or `stored_at`'s stored ones), each captioned
    with the candidate labels drawn on it."""
    prefix = f"stored view {stored_at} " if stored_at else "current view "
    out = []
    for k, (direction, view) in enumerate(zip(DIRECTIONS, views, strict=True)):
        labels = ", ".join(str(c.label) for c in candidates if k in c.pixels) or "none"
        out.append((f"{prefix}{direction} (labels {labels})", view))
    return out


def _stored_note(stored_at: str | None) -> str:
    if stored_at is None:
        return ""
    return (f"; the views are the stored views of {stored_at}, switched to by Backtrack: "
            f"the robot is not there; a chosen waypoint is reached from its pose")  # fmt: skip


@dataclass(frozen=True)
class _Thread:
    """The executive's conversation in one decision at one place: its key (goal,
    decision, place, stored views or not) and its messages, the last reply included."""

    key: tuple
    messages: list[Message]


def _opening_images(ctx: ExecutiveContext) -> Captioned:
    """What stays the same in a decision: the full_graph preload, the 4 views."""
    preloaded = [im.image for im in ctx.preload.images] if ctx.preload else []
    images = [
        (f"preloaded memory image {k}", _own_size(image))
        for k, image in enumerate(preloaded, start=1)
    ]
    images += _views(ctx.node_id, ctx.views, "stored view " if ctx.stored else "current view ")
    return images


def _round_images(ctx: ExecutiveContext) -> Captioned:
    """One round's images: the previous round's evidence first (so the numbering of the
    evidence listing holds), the approach frames of a terminal check, and the
    cumulative BEV once something was inspected."""
    evidence = ctx.evidence.images if ctx.evidence else ()
    images = [(f"retrieved {im.label} ({im.ref}.{im.field})", _own_size(im.image))
              for im in evidence]  # fmt: skip
    images += [(f"approach move frame {k}", f) for k, f in enumerate(ctx.approach_frames, 1)]
    if ctx.inspected_bev is not None:
        images.append((INSPECTED_BEV, _legible(ctx.inspected_bev)))
    return images


def _terminal(ctx: ExecutiveContext) -> str:
    if not ctx.terminal_check:
        return "no"
    frames = (
        f", {len(ctx.approach_frames)} frames of the approach attached"
        if ctx.approach_frames
        else ""
    )
    return (f"yes: the stop objective is '{ctx.stop_objective}'; the preceding action's "
            f"plan: {ctx.stop_plan}{frames}")  # fmt: skip


def _viewpoint(ctx: SkillContext) -> str:
    if not ctx.stored:
        return "the current place (the robot is here)"
    return (f"the stored views of {ctx.node_id}, switched to by Backtrack; the robot has not "
            "moved: a waypoint chosen here is reached from the robot's real pose")  # fmt: skip


def _place(node_id: str, floor: int, pose: Pose, stored: bool = False) -> str:
    """Where the reasoning happens; after a Backtrack switch (`stored`), a place the
    robot is not at."""
    where = f"{node_id} (its stored views; the robot is not here)" if stored else node_id
    return f"{where}, floor {floor}, {_where(pose)}"


def _where(pose: Pose) -> str:
    return f"(x, z) {fmt_xz(pose.position)} m, heading {fmt_deg(pose.yaw)} deg"


def _retrieval(ctx: ExecutiveContext) -> str:
    if not ctx.can_retrieve:
        return "no"
    space = ctx.workspace
    return f"yes ({space.rounds_left} of {space.max_rounds} rounds left)"


def _task_state(state: TaskState | None) -> str:
    """The task state text; "not kept" in the no_task_state ablation (no agenda, no
    predicates, no history: each decision works from the goal and memory)."""
    return state.render() if state is not None else "not kept"


def _detections(detections: Sequence[Detection]) -> str:
    lines = []
    for k, direction in enumerate(DIRECTIONS):
        found = [f"{d.category} {d.score:.2f}" for d in detections if d.view == k]
        lines.append(f"{direction}: {', '.join(found) or 'none'}")
    return "\n".join(lines)


def _landmark_detections(current: PlaceViews) -> str:
    """A place's detections per view as `landmark_3 chair 0.72`: the refs the index and
    the boxes on the views use."""
    lines = []
    for k, direction in enumerate(DIRECTIONS):
        found = [f"{o.ref} {o.category} {o.score:.2f}" for o in current.objects if o.view == k]
        lines.append(f"{direction}: {', '.join(found) or 'none'}")
    return "\n".join(lines)


def _conclusions(conclusions: Sequence[Conclusion]) -> str:
    lines = [
        f"- {c.answer} (refs: {', '.join(c.supporting_refs) or 'none'};"
        f" unknown: {c.unknown or 'nothing'})"
        for c in conclusions
    ]
    return "\n".join(lines) or "none (no retrieval in this decision)"


def _inspected(refs: Sequence[str]) -> str:
    """The refs on the skill policy's BEV, or why it has none."""
    if not refs:
        return "none (memory was not retrieved in this decision: no BEV is attached)"
    return (f"{', '.join(refs)} (on the attached BEV: nodes as numbered circles, landmarks "
            "as squares, edges as highlighted paths)")  # fmt: skip


def _visited(marks: Sequence[PlaceMark], here: str, pose: Pose, stored: bool = False) -> str:
    """Visited places with their floor and distance from the current pose, or after a
    Backtrack switch (`stored`) from the planning viewpoint `here`, where the robot is not."""
    places, suffix = [], f" from {here}" if stored else ""
    for n in marks:
        if n.ref == here:
            where = "planning viewpoint, the robot is not here" if stored else "current"
        else:
            where = f"{ground_distance(n.position, pose.position):.1f} m{suffix}"
        places.append(f"{n.ref} (floor {n.floor}, {where})")
    return ", ".join(places) or "none"


def _candidate_counts(candidates: Sequence[Candidate]) -> str:
    counts = [sum(k in c.pixels for c in candidates) for k in range(len(DIRECTIONS))]
    per_view = ", ".join(f"{d} {n}" for d, n in zip(DIRECTIONS, counts, strict=True))
    return f"{len(candidates)} (visible per view: {per_view})"


def _candidate(c: Candidate) -> str:
    views = ", ".join(DIRECTIONS[k] for k in sorted(c.pixels)) or "BEV only"
    return f"{c.label}: {views}; {c.path_length:.1f} m; {c.source}"
