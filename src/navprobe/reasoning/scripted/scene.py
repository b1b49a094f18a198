"""What the scripted reasoner perceives at one call: memory as its context shows it
(`known.Known`), its pose, with landmark, room and trail look-ups that note what they
would need retrieved when the geometry is not shown."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from navprobe.core.geometry import Pose
from navprobe.memory.evidence_records import ground_distance
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.known import Known, KnownLandmark, Vec3
from navprobe.reasoning.scripted.rooms import RoomGuess, guess_room, pretty
from navprobe.reasoning.scripted.spatial import Trail, trail

ASKED = 3  # landmarks of a class whose records one judgement asks for at most


@dataclass(frozen=True)
class Scene:
    """Memory as shown, seen from the place `node_id` with the agent standing at `pose`;
    or, with `until`, as of the earlier place `until` (the trail ends there, and no
    look-up notes a need: what is not shown then counts as not seen)."""

    known: Known
    node_id: str
    pose: Pose
    config: ScriptedConfig
    until: str | None = None

    def at(self, node_id: str) -> Scene:
        """The scene as of an earlier place, the agent standing at its base when shown."""
        node = self.known.nodes[node_id]
        return replace(self, node_id=node_id, pose=node.pose or self.pose, until=node_id)

    @property
    def asks(self) -> bool:
        return self.until is None

    def position(self, ref: str, ask: bool = True) -> Vec3 | None:
        """A landmark's position, None when not shown (then, with `ask`, a need)."""
        return self.known.position(ref, ask and self.asks)

    def distance(self, ref: str, ask: bool = True) -> float:
        """Ground distance from the agent to a landmark (inf when its position is unknown)."""
        p = self.position(ref, ask)
        return math.inf if p is None else ground_distance(p, self.pose.position)

    def landmarks(self, category: str, ask: bool = False) -> list[KnownLandmark]:
        """Landmarks of a class whose position is shown, nearest to the agent first; with
        `ask`, those whose position is not shown become needs (the `ASKED` latest)."""
        found = [lm for lm in self.known.landmarks.values() if lm.category == category]
        unplaced = [lm for lm in found if lm.where is None]
        for lm in unplaced[-ASKED:] if ask and self.asks else ():
            self.known.need(lm.landmark_id, ("rgb",))
        shown = [lm for lm in found if lm.where is not None]
        return sorted(shown, key=lambda lm: self.distance(lm.landmark_id, ask=False))

    def label(self, ref: str) -> str:
        """`landmark_3 (sofa)`."""
        lm = self.known.landmarks.get(ref)
        return f"{ref} ({pretty(lm.category)})" if lm is not None else ref

    def room(self, node_id: str | None = None, ask: bool = True) -> RoomGuess:
        """The room the indicators detected at a place (default: this one) suggest: those
        within `room_radius_m` where their positions are shown, else (and then, with
        `ask`, a need for the place's landmarks) every class tied to the place."""
        node_id = node_id or self.node_id
        node, radius = self.known.nodes[node_id], self.config.room_radius_m
        if node.detections and node.position is not None:
            seen = []
            for d in node.detections:
                p = self.known.position(d.landmark_id, ask=False)
                lm = self.known.landmarks[d.landmark_id]
                if p is not None and ground_distance(p, node.position) <= radius:
                    seen.append(lm.category)
            return guess_room(seen)
        if ask and self.asks and node.landmarks:
            self.known.need(node_id, ("landmarks",))
        tied = [self.known.landmarks[r].category for r in node.landmarks
                if r in self.known.landmarks]  # fmt: skip
        return guess_room(tied)

    def trail(self, start: str, end: str | None = None, ask: bool = True) -> Trail:
        """The agent's trail from place `start`; up to where it stands now unless `end`
        (or, as of an earlier place, up to that place)."""
        end = end or self.until
        extra = () if end is not None else (self.pose,)
        return trail(self.known, start, end, extra, ask and self.asks)
