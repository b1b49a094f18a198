"""Grounding an action onto a labelled waypoint, numerically.

"towards landmark_k" / "to landmark_k" / a node ref / "stairs": the candidate nearest
that point; left / right / back / straight: the candidate whose bearing from the
agent's heading is closest to +90 / -90 / 180 / 0 deg, longer paths preferred;
"frontier": the frontier candidate farthest from every visited place. None fits
beyond the tolerances; the grounder then tries relaxed ones before saying so.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from navprobe.core.geometry import Pose
from navprobe.mapping.fss import Candidate
from navprobe.memory.evidence_records import ground_distance
from navprobe.reasoning.roles import Backtrack, GoToWaypoint, SkillAction, Stop
from navprobe.reasoning.scripted.config import ScriptedConfig
from navprobe.reasoning.scripted.known import Known
from navprobe.reasoning.scripted.rooms import pretty
from navprobe.reasoning.scripted.spatial import Point, bearing_deg

BEARINGS = {
    "left": 90.0,
    "right": -90.0,
    "back": 180.0,
    "behind": 180.0,
    "around": 180.0,
    "straight": 0.0,
    "forward": 0.0,
    "ahead": 0.0,
}
_FRONTIER = re.compile(r"\b(frontier|explore|unexplored)\b")


@dataclass(frozen=True)
class Pick:
    """The chosen label (None: nothing fits) and why."""

    label: int | None
    reason: str


def aim(action: SkillAction) -> str:
    """The words of an action that say where it goes."""
    if isinstance(action, GoToWaypoint):
        return action.direction
    if isinstance(action, Stop):
        return action.approach
    if isinstance(action, Backtrack):
        return action.anchor_node_id
    return action.target


def choose(
    text: str,
    candidates: Sequence[Candidate],
    pose: Pose,
    known: Known,
    cfg: ScriptedConfig,
    relaxed: bool,
) -> Pick:
    """The candidate that fits the direction `text` (landmarks and places: where the
    context shows them)."""
    if not candidates:
        return Pick(None, "there are no waypoint candidates")
    low = text.lower()
    tol_m = cfg.relaxed_landmark_m if relaxed else cfg.landmark_tolerance_m
    point = _named_point(low, known)
    if point is not None:
        return _near(point[0], point[1], candidates, tol_m)
    if _FRONTIER.search(low):
        return _frontier(candidates, known, relaxed)
    for word, target in BEARINGS.items():
        if re.search(rf"\b{word}\b", low):
            tol = cfg.relaxed_bearing_deg if relaxed else cfg.bearing_tolerance_deg
            return _bearing(target, candidates, pose, tol, cfg.path_preference)
    return Pick(None, f"{text!r} names no landmark, place, bearing or frontier")


def _named_point(low: str, known: Known) -> tuple[Point, str] | None:
    """The world point a direction names: a landmark, a place, or the stairs."""
    for ref in re.findall(r"landmark_\d+", low):
        lm = known.landmarks.get(ref)
        if lm is not None and lm.where is not None:
            return lm.where, f"{ref} ({pretty(lm.category)})"
    for ref in re.findall(r"\bn\d+\b", low):
        if ref in known.nodes and known.nodes[ref].position is not None:
            return known.nodes[ref].position, ref
    stairs = [lm for lm in known.landmarks.values() if lm.category == "stairs" and lm.where]
    if "stairs" in low and stairs:
        return stairs[-1].where, f"{stairs[-1].landmark_id} (stairs)"
    return None


def _near(point: Point, name: str, candidates: Sequence[Candidate], tol: float) -> Pick:
    scored = sorted(
        ((ground_distance(c.position, point), c) for c in candidates),
        key=lambda dc: dc[0] + 0.1 * dc[1].path_length,
    )
    d, c = scored[0]
    if d > tol:
        closest = min(scored, key=lambda dc: dc[0])
        return Pick(
            None,
            f"no waypoint within {tol:.1f} m of {name} (closest: "
            f"{closest[1].label} at {closest[0]:.1f} m)",
        )
    return Pick(c.label, f"waypoint {c.label} is {d:.1f} m from {name}, {c.path_length:.1f} m walk")


def _bearing(
    target: float, candidates: Sequence[Candidate], pose: Pose, tol: float, preference: float
) -> Pick:
    errors = [
        (abs((bearing_deg(pose, c.position) - target + 180.0) % 360.0 - 180.0), c)
        for c in candidates
    ]
    fits = [(e, c) for e, c in errors if e <= tol]
    if not fits:
        e, c = min(errors, key=lambda ec: ec[0])
        return Pick(
            None,
            f"no waypoint within {tol:.0f} deg of {target:+.0f} deg (closest: "
            f"{c.label}, {e:.0f} deg off)",
        )
    longest = max(c.path_length for _, c in fits) or 1.0
    e, c = min(fits, key=lambda ec: ec[0] / tol - preference * ec[1].path_length / longest)
    bearing = bearing_deg(pose, c.position)
    return Pick(
        c.label,
        f"waypoint {c.label} at {bearing:+.0f} deg (wanted {target:+.0f}), "
        f"{c.path_length:.1f} m walk",
    )


def _frontier(candidates: Sequence[Candidate], known: Known, relaxed: bool) -> Pick:
    pool = [c for c in candidates if c.source == "frontier"] or (list(candidates) * relaxed)
    if not pool:
        return Pick(None, "no frontier waypoint")
    places = [n.position for n in known.nodes.values() if n.position is not None]

    def clearance(c: Candidate) -> float:
        return min((ground_distance(c.position, p) for p in places), default=c.path_length)

    best = max(pool, key=clearance)
    return Pick(
        best.label,
        f"{best.source} waypoint {best.label}, {clearance(best):.1f} m from every visited place",
    )
