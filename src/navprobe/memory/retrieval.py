"""The memory retrieval tool, the per-decision workspace and the full-graph context.

A request `{query, items: [{ref, fields}]}` is parsed from the model's reply and
checked against the index; problems come back as one `RequestError` line naming the
valid options. A valid request returns an evidence batch: annotated images and the
geometric records as text (world (x, z) metres, world yaw degrees).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError

from navprobe.mapping.overlays import BevTwin
from navprobe.memory.bev_overview import BevCanvas, bev_overview_twin, edge_trajectory, graph_bev
from navprobe.memory.errors import RequestError, validation_problems
from navprobe.memory.evidence_images import (
    EvidenceImage,
    edge_view,
    landmark_frames,
    movement_sheet,
    node_landmarks,
    node_views,
)
from navprobe.memory.evidence_records import (
    PathViewRecord,
    Record,
    edge_record,
    key_frames_record,
    landmark_record,
    node_landmarks_record,
    node_record,
)
from navprobe.memory.graph import EpisodicGraph
from navprobe.memory.index import (
    FIELDS,
    ContextSize,
    FieldInfo,
    IndexEntry,
    MemoryIndex,
    ref_ranges,
)

Text = Annotated[str, StringConstraints(strip_whitespace=True, min_length=1)]
Plan = list[tuple[IndexEntry, FieldInfo]]


class RetrievalItem(BaseModel):
    """One entity and the fields wanted from it."""

    model_config = ConfigDict(extra="forbid")

    ref: Text
    fields: list[Text] = Field(min_length=1)


class RetrievalRequest(BaseModel):
    """What the executive asks memory for, and why."""

    model_config = ConfigDict(extra="forbid")

    query: Text
    items: list[RetrievalItem] = Field(min_length=1)


@dataclass(frozen=True, eq=False)
class EvidenceBatch:
    """Retrieved evidence: images (each with the twin of what it shows), the geometric
    records (structured data; `records` is their text), the (ref, fields) actually
    rendered and the fields skipped because they were already provided."""

    query: str
    images: tuple[EvidenceImage, ...]
    facts: tuple[Record, ...]
    items: tuple[tuple[str, tuple[str, ...]], ...]
    skipped: tuple[str, ...] = ()
    over_cap: tuple[str, ...] = ()  # fields left out: their images exceed the round's cap

    @property
    def records(self) -> tuple[str, ...]:
        """The records as the text lines the model reads."""
        return tuple(f.text() for f in self.facts)

    def text(self) -> str:
        """The text that accompanies the images in the model's context."""
        lines = [f"Evidence for query: {self.query}"]
        lines += [
            f"image {i + 1}: {im.label} ({im.ref}.{im.field})" for i, im in enumerate(self.images)
        ]
        lines += ["records:", *self.records]
        if self.skipped:
            lines.append(f"skipped (already provided): {', '.join(self.skipped)}")
        if self.over_cap:
            lines.append(f"not attached (this round's image limit is reached): "
                         f"{', '.join(self.over_cap)}; ask for them in a later round")  # fmt: skip
        return "\n".join(lines)


class Retriever:
    """Renders requested fields of the entities of one decision's index.

    `bev` is the current map; move key frames are tiled at
    `evidence_images.MOVEMENT_TILE`. A request's fields are attached in order while their
    images fit `max_images` (the first field always is); the rest are named as not
    attached, still retrievable.
    """

    def __init__(
        self, graph: EpisodicGraph, index: MemoryIndex, bev: BevCanvas,
        max_images: int | None = None,
    ):  # fmt: skip
        self.graph, self.index, self.bev = graph, index, bev
        self.max_images = max_images

    def retrieve(self, request: Mapping[str, Any] | RetrievalRequest) -> EvidenceBatch:
        """The evidence batch of a request; `RequestError` (one line) if it is invalid."""
        req = parse_request(request)
        plan, skipped = self._plan(req)
        return self._render(req.query, plan, skipped, self.max_images)

    def problem(self, request: Mapping[str, Any] | RetrievalRequest) -> str | None:
        """Why a request would be refused (one line), or None if it is valid."""
        try:
            self._plan(parse_request(request))
        except RequestError as exc:
            return str(exc)
        return None

    def full_graph(self) -> FullGraphContext:
        """Every retrievable field of every entity plus the BEV of all entities, preloaded
        (the `full_graph` ablation)."""
        plan = [(e, e.fields[f]) for e in self.index.entries.values() for f in e.retrievable()]
        batch = self._render("everything in memory", plan, [])
        images = (*batch.images, graph_bev(self.graph, self.bev))
        return FullGraphContext(f"{self.index.text()}\n{batch.text()}", images, batch.facts)

    def _plan(self, req: RetrievalRequest) -> tuple[Plan, list[str]]:
        problems, plan, skipped = [], {}, []
        for i, item in enumerate(req.items):
            entry = self.index.entries.get(item.ref)
            if entry is None:
                refs = ref_ranges(self.index.entries)
                problems.append(f"items[{i}].ref {item.ref!r} is unknown; valid refs: {refs}")
                continue
            for name in dict.fromkeys(item.fields):
                problem = _field_problem(entry, name)
                if problem:
                    problems.append(f"items[{i}]: {problem}")
                elif entry.fields[name].provided:
                    skipped.append(f"{entry.ref}.{name}")
                else:
                    plan[entry.ref, name] = (entry, entry.fields[name])
        if problems:
            raise RequestError("retrieval request rejected: " + "; ".join(problems))
        if not plan:
            raise RequestError(self._provided_only(skipped))
        return list(plan.values()), list(dict.fromkeys(skipped))

    def _provided_only(self, skipped: list[str]) -> str:
        here = self.index.entries[self.index.current_node]
        own = ", ".join(f"{here.ref}.{f}" for f in here.retrievable())
        options = f"{own} or a field of another ref" if own else "a field of another ref"
        return (
            f"retrieval request rejected: {', '.join(skipped)} already provided (the "
            f"current views are in your context); request {options}"
        )

    def _render(self, query: str, plan: Plan, skipped: list[str],
                max_images: int | None = None) -> EvidenceBatch:  # fmt: skip
        images, records, items, over = [], [], {}, []
        for entry, info in plan:
            new_images, new_text = self._field(entry, info)
            if max_images is not None and images and len(images) + len(new_images) > max_images:
                over.append(f"{entry.ref}.{info.name}")
                continue
            if entry.ref not in items:
                records.append(self._entity_text(entry))
            items.setdefault(entry.ref, []).append(info.name)
            images += new_images
            records += new_text
        done = tuple((ref, tuple(fields)) for ref, fields in items.items())
        return EvidenceBatch(query, tuple(images), tuple(records), done, tuple(skipped),
                             tuple(over))  # fmt: skip

    def _entity_text(self, entry: IndexEntry) -> Record:
        entity = self.graph.entity(entry.ref)
        make = {"node": node_record, "edge": edge_record, "landmark": landmark_record}
        return make[entry.kind](entity)

    def _field(self, entry: IndexEntry,
               info: FieldInfo) -> tuple[list[EvidenceImage], list[Record]]:  # fmt: skip
        """Images and extra records of one field."""
        g, ref = self.graph, entry.ref
        match entry.kind, info.name:
            case "node", "rgb":
                return node_views(g, g.nodes[ref]), []
            case "node", "landmarks":
                return node_landmarks(g, g.nodes[ref]), [node_landmarks_record(g, g.nodes[ref])]
            case "edge", "rgb":
                edge = g.edges[ref]
                view = g.nodes[edge.source].obs_ids.index(info.records[0])
                return [edge_view(g, edge, view)], [PathViewRecord(ref, info.detail)]
            case "edge", "trajectory":
                return [edge_trajectory(g, g.edges[ref], self.bev)], []
            case "edge", "movement_rgb":
                edge = g.edges[ref]
                sheet = movement_sheet(g, edge, info.records)
                return [sheet], [key_frames_record(g, edge, info.records)]
            case _:
                return landmark_frames(g, g.landmarks[ref]), []


@dataclass(frozen=True, eq=False)
class FullGraphContext:
    """The `full_graph` ablation's context: all text, every image it attaches (each with
    what it shows) and the records the text renders."""

    text: str
    images: tuple[EvidenceImage, ...]
    facts: tuple[Record, ...] = ()

    def size(self) -> ContextSize:
        pixels = sum(im.image.shape[0] * im.image.shape[1] for im in self.images)
        return ContextSize(len(self.text), len(self.images), pixels)


def parse_request(request: Mapping[str, Any] | RetrievalRequest) -> RetrievalRequest:
    """A request model from the model's dict; `RequestError` (one line) if malformed."""
    if isinstance(request, RetrievalRequest):
        return request
    try:
        return RetrievalRequest.model_validate(request)
    except ValidationError as exc:
        problems = "; ".join(validation_problems(exc))
        raise RequestError(f"invalid retrieval request: {problems}") from None


def _field_problem(entry: IndexEntry, name: str) -> str | None:
    """Why `name` cannot be retrieved from `entry`, or None if it can."""
    kind_fields = FIELDS[entry.kind]
    if name not in kind_fields:
        return (
            f"{entry.ref} is a {entry.kind}; {entry.kind} fields are "
            f"{', '.join(kind_fields)}, not {name!r}"
        )
    if name in entry.missing:
        available = ", ".join(entry.retrievable()) or "nothing"
        return (
            f"{entry.ref}.{name} is not available ({entry.missing[name]}); available "
            f"for {entry.ref}: {available}"
        )
    return None


# -- the per-decision workspace ----------------------------------------------------------
@dataclass
class Round:
    """One retrieval round: the query, the (ref, fields) retrieved and the conclusion."""

    query: str
    items: tuple[tuple[str, tuple[str, ...]], ...]
    conclusion: str | None = None

    def text(self, k: int) -> str:
        items = ", ".join(f"{ref}.{f}" for ref, fields in self.items for f in fields)
        return f"round {k}: query: {self.query} | items: {items} | conclusion: {self.conclusion}"


@dataclass
class Workspace:
    """What one decision's retrieval rounds leave behind: queries, references,
    conclusions, task-state updates and failed requests, plus a cumulative BEV of every
    inspected entity. Raw evidence is not kept. `clear` ends the decision."""

    max_rounds: int = 6
    rounds: list[Round] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    updates: list[str] = field(default_factory=list)
    inspected: list[str] = field(default_factory=list)

    @property
    def rounds_left(self) -> int:
        return self.max_rounds - len(self.rounds)

    def probe(
        self,
        retriever: Retriever,
        request: Mapping[str, Any] | RetrievalRequest,
    ) -> EvidenceBatch:
        """Run one retrieval round; a `RequestError` is recorded as a failure and re-raised."""
        try:
            if self.rounds and self.rounds[-1].conclusion is None:
                raise RequestError(f"state the conclusion of round {len(self.rounds)} first")
            if self.rounds_left <= 0:
                raise RequestError(f"the retrieval budget of {self.max_rounds} rounds is spent")
            batch = retriever.retrieve(request)
        except RequestError as exc:
            self.failures.append(str(exc))
            raise
        self.rounds.append(Round(batch.query, batch.items))
        self.inspected += [ref for ref, _ in batch.items if ref not in self.inspected]
        return batch

    def conclude(self, conclusion: str) -> None:
        """The executive's conclusion for the latest round."""
        if not self.rounds:
            raise RequestError("no retrieval round to conclude")
        self.rounds[-1].conclusion = conclusion.strip()

    def bev_image(self, graph: EpisodicGraph, bev: BevCanvas) -> np.ndarray:
        """The current BEV with every entity inspected in this decision."""
        return bev_overview_twin(graph, bev, self.inspected)[0]

    def bev(self, graph: EpisodicGraph, bev: BevCanvas) -> tuple[np.ndarray, BevTwin]:
        """The cumulative BEV of the inspected entities and the twin of what it draws."""
        return bev_overview_twin(graph, bev, self.inspected)

    def text(self) -> str:
        """Rounds, failures, updates and references for the next executive call."""
        lines = [f"Retrieval workspace: {len(self.rounds)} of {self.max_rounds} rounds used"]
        lines += [r.text(k + 1) for k, r in enumerate(self.rounds)]
        lines += [f"failed request: {f}" for f in self.failures]
        lines += [f"task-state update: {u}" for u in self.updates]
        if self.inspected:
            lines.append(
                f"inspected refs: {', '.join(self.inspected)} (on the BEV: nodes as "
                "numbered circles, landmarks as squares L<i>, edges as paths)"
            )
        return "\n".join(lines)

    def clear(self) -> None:
        """End of the decision: forget rounds, failures, updates and references."""
        self.rounds.clear()
        self.failures.clear()
        self.updates.clear()
        self.inspected.clear()
