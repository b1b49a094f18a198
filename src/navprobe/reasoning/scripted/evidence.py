"""The facts of a retrieved evidence batch in short words, for the executive's
conclusion (the batch's records are structured data: `memory.evidence_records`)."""

from __future__ import annotations

import math

from navprobe.memory.evidence_records import (
    EdgeRecord,
    LandmarkRecord,
    NodeDetectionsRecord,
    NodeRecord,
    fmt_xz,
)
from navprobe.memory.retrieval import EvidenceBatch
from navprobe.reasoning.scripted.rooms import pretty


def fact_texts(batch: EvidenceBatch | None) -> list[str]:
    """One line per landmark, move, place and place-detections record of the batch."""
    lines = []
    for r in batch.facts if batch is not None else ():
        if isinstance(r, LandmarkRecord):
            best = max((s.score for s in r.sightings), default=0.0)
            lines.append(f"{r.ref}: {r.category} at ({r.position[0]:.1f}, {r.position[2]:.1f}), "
                         f"{r.count} detections, {len(r.sightings)} sightings, best score "
                         f"{best:.2f}")  # fmt: skip
        elif isinstance(r, EdgeRecord):
            a, b = (round(math.degrees(p.yaw)) for p in (r.start, r.end))
            lines.append(f"{r.ref}: {r.source}->{r.target} {r.relation}, {r.length:.1f} m, "
                         f"heading {a} -> {b} deg, from {fmt_xz(r.start.position)} to "
                         f"{fmt_xz(r.end.position)}")  # fmt: skip
        elif isinstance(r, NodeDetectionsRecord):
            seen = ", ".join(f"{pretty(d.category)} {d.distance:.1f} m" for d in r.detections)
            lines.append(f"{r.ref}: detected {seen or 'nothing'}")
        elif isinstance(r, NodeRecord):
            lines.append(f"{r.ref}: floor {r.floor}, at ({r.pose.position[0]:.1f}, "
                         f"{r.pose.position[2]:.1f})")  # fmt: skip
    return lines
