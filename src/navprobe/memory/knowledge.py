"""Entity knowledge: short reusable facts about places, transitions and landmarks.

Per entity ref an ordered list of `{knowledge_id, update_node_id, content}`. Ids are
`k<N>`, unique over the episode and never reused; `update_node_id` is the node at
which the item was written or last changed. Initial knowledge comes from the place
memory summary, the reasoning accompanying a transition (`add` on the edge ref) and
landmark detections; consolidation (EKM) revises it.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict

from navprobe.core.observation import DIRECTIONS
from navprobe.memory.graph import EpisodicGraph


class KnowledgeItem(BaseModel):
    """One fact about an entity."""

    model_config = ConfigDict(frozen=True)

    knowledge_id: str
    update_node_id: str
    content: str


class EntityKnowledge:
    """Knowledge items of every entity, keyed by ref."""

    def __init__(self) -> None:
        self._items: dict[str, list[KnowledgeItem]] = {}
        self._next = 0

    def items(self, ref: str) -> tuple[KnowledgeItem, ...]:
        """The knowledge of `ref` in insertion order (empty if none)."""
        return tuple(self._items.get(ref, ()))

    def get(self, ref: str, knowledge_id: str) -> KnowledgeItem:
        """Item `knowledge_id` of `ref`; KeyError naming the valid ids otherwise."""
        for item in self._items.get(ref, ()):
            if item.knowledge_id == knowledge_id:
                return item
        valid = ", ".join(i.knowledge_id for i in self.items(ref)) or "none"
        raise KeyError(f"{knowledge_id!r} is not a knowledge id of {ref} (its ids: {valid})")

    def has_content(self, ref: str, content: str) -> bool:
        """Whether `ref` already holds exactly `content`."""
        return any(i.content == content for i in self._items.get(ref, ()))

    def add(self, ref: str, content: str, node_id: str) -> KnowledgeItem | None:
        """Append `content` to `ref`; None (nothing added) for empty text or an exact duplicate."""
        content = content.strip()
        if not content or self.has_content(ref, content):
            return None
        self._next += 1
        item = KnowledgeItem(knowledge_id=f"k{self._next}", update_node_id=node_id, content=content)
        self._items.setdefault(ref, []).append(item)
        return item

    def update(self, ref: str, knowledge_id: str, content: str, node_id: str) -> KnowledgeItem:
        """Rewrite an item in place (same id and position), stamped with `node_id`."""
        old = self.get(ref, knowledge_id)
        new = old.model_copy(update={"content": content.strip(), "update_node_id": node_id})
        items = self._items[ref]
        items[items.index(old)] = new
        return new

    def remove(self, ref: str, knowledge_id: str) -> None:
        """Delete an item; its id is not reused."""
        self._items[ref].remove(self.get(ref, knowledge_id))

    def copy(self) -> EntityKnowledge:
        """An independent copy (items are immutable, lists are not shared)."""
        other = copy.copy(self)
        other._items = {ref: list(items) for ref, items in self._items.items()}
        return other

    def assign(self, other: EntityKnowledge) -> None:
        """Take over the items and id counter of `other` (a draft made with `copy`)."""
        self._items, self._next = other._items, other._next

    def seed_place(self, node_id: str, place: str, directions: Sequence[str]) -> None:
        """Initial node knowledge from the place memory: one sentence for the place and
        one per view direction (front, left, back, right)."""
        if len(directions) != len(DIRECTIONS):
            raise ValueError(
                f"expected {len(DIRECTIONS)} direction sentences, got {len(directions)}"
            )
        self.add(node_id, place, node_id)
        for name, text in zip(DIRECTIONS, directions, strict=True):
            if text.strip():
                self.add(node_id, f"{name}: {text.strip()}", node_id)

    def seed_landmarks(self, graph: EpisodicGraph, node_id: str, geometry: bool = False) -> None:
        """Initial knowledge of the landmarks first detected at `node_id`: class and the
        views that saw it; with `geometry` (the index_geometry option) also the
        horizontal distance (metres) from the node."""
        node = graph.nodes[node_id]
        for lm in graph.landmarks.values():
            if lm.nodes[0] != node_id:
                continue
            views = sorted({d.view for d in node.detections if d.landmark_id == lm.landmark_id})
            names = ", ".join(DIRECTIONS[v] for v in views)
            text = f"{lm.category} detected from {node_id} ({names})"
            if geometry:
                offset = np.subtract(lm.position, node.pose.position)[[0, 2]]
                text += f", {float(np.linalg.norm(offset)):.1f} m away"
            self.add(lm.landmark_id, text, node_id)
