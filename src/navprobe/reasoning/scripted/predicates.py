"""Verification predicates of one route step, judged on the agent's own perception.

Each finding is a predicate (stable text), whether perception confirms it, the evidence
in words, the refs it rests on, and the memory fields that would verify it by retrieval
(per ref, in order of preference). Geometry the context does not show (a landmark's
position, a move's path) is not guessed: the finding is judged on what is shown and the
look-up notes the retrieval that would show the rest (`Known.needs`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from navprobe.reasoning.scripted.instruction import Clause, detectable
from navprobe.reasoning.scripted.known import KnownEdge, KnownLandmark
from navprobe.reasoning.scripted.rooms import indicators, pretty
from navprobe.reasoning.scripted.scene import Scene
from navprobe.reasoning.scripted.spatial import Trail, bearing_deg, side, travel_yaw, turn_deg

Probe = tuple[str, tuple[str, ...]]
HEADING = re.compile(r"to reach (landmark_\d+), go (straight|left|right|back(?: to n\d+)?)")
EDGE_FIELDS = ("trajectory", "movement_rgb", "rgb")
STAIRS_FIELDS = ("movement_rgb", "trajectory", "rgb")
TURNS = {"left": 90.0, "right": -90.0, "around": 180.0}
ORDINAL_WORDS = {2: "second ", 3: "third ", 4: "fourth "}


@dataclass(frozen=True)
class Finding:
    """One verification predicate as judged now (see the module notes)."""

    content: str
    confirmed: bool
    detail: str
    refs: tuple[str, ...] = ()
    probes: tuple[Probe, ...] = ()

    def text(self) -> str:
        """`<predicate>: yes|no (<evidence>)`."""
        return f"{self.content}: {'yes' if self.confirmed else 'no'} ({self.detail})"


def assess(clause: Clause, scene: Scene, start: str) -> list[Finding]:
    """The findings of a route step pursued since place `start`."""
    t = scene.trail(start)
    if clause.action == "stop":
        return _stop(clause, scene)
    if clause.action in ("pass", "go") and detectable(clause):
        verb = "passed" if clause.action == "pass" else "reached"
        return [passed(name, clause, scene, t, verb) for name in detectable(clause)]
    if clause.action == "turn":
        return [_turned(clause.direction or "around", scene, t)]
    if clause.action == "stairs":
        return [_stairs(clause.direction, scene, t)]
    if clause.rooms:
        leave = (clause.action == "exit") != clause.negated
        return [_out_of(clause, scene, t)] if leave else [in_room(clause.rooms[-1], scene)]
    if clause.direction == "straight":
        return [_straight(scene, t)]
    return [_moved(scene, t)]


def pass_content(name: str, clause: Clause, verb: str, radius: float) -> str:
    """The predicate text of passing (or reaching) a landmark class."""
    if clause.negated:
        return f"no {pretty(name)} {verb}"
    nth = ORDINAL_WORDS.get(clause.ordinal or 1, "")
    return f"{nth}{pretty(name)} {verb} within {radius:.1f} m of the path"


def passed(name: str, clause: Clause, scene: Scene, t: Trail, verb: str) -> Finding:
    """A landmark of class `name` within the pass radius of the trail (the n-th such for
    an ordinal; none for a negated step, after a move)."""
    r = scene.config.pass_radius_m
    content = pass_content(name, clause, verb, r)
    ranked = sorted(
        ((t.nearest(scene.position(lm.landmark_id))[0], lm)
         for lm in scene.landmarks(name, ask=True)),
        key=lambda dl: dl[0],
    )  # fmt: skip
    hits = [(d, lm) for d, lm in ranked if d <= r]
    if clause.negated:
        ok = bool(t.moves(scene.config.min_move_m)) and not hits
        return Finding(content, ok, _pass_detail(scene, t, hits or ranked, name, r))
    need = max(clause.ordinal or 1, 1)
    if len(hits) >= need:
        d, lm = hits[need - 1]
        ref = lm.landmark_id
        return Finding(content, True, _where(scene, t, d, lm), (ref,), ((ref, ("rgb",)),))
    refs = tuple(lm.landmark_id for _, lm in ranked[:1])
    return Finding(content, False, _pass_detail(scene, t, ranked, name, r), refs)


def _where(scene: Scene, t: Trail, d: float, lm: KnownLandmark) -> str:
    position = scene.position(lm.landmark_id)
    _, pose = t.nearest(position)
    b = bearing_deg(pose, position)
    label, near = scene.label(lm.landmark_id), t.place_near(pose)
    return f"{label} {d:.1f} m {side(b)} of the path near {near}"


def _pass_detail(scene: Scene, t: Trail, ranked, name: str, r: float) -> str:
    """Where the nearest landmark of the class is against the path; when it is not
    passed yet, the way to it from the agent (`HEADING`: what the skill policy reads)."""
    if not ranked:
        return f"no {pretty(name)} detected yet"
    d, lm = ranked[0]
    where = "within" if d <= r else "beyond"
    label = scene.label(lm.landmark_id)
    detail = f"nearest {label} {d:.1f} m from the path since {t.start.node_id}, {where} {r:.1f} m"
    return detail if d <= r else detail + way_to(scene, lm.landmark_id)


def way_to(scene: Scene, ref: str) -> str:
    """`; to reach <ref>, go <way>` (`HEADING`) from where the agent stands: by the
    landmark's bearing, or, when it is farther than a waypoint can lead
    (`relaxed_landmark_m`), back to the latest other place it was seen from; '' as of an
    earlier place or when its position is not shown."""
    p = scene.position(ref, ask=False)
    if p is None or not scene.asks:
        return ""
    seen_from = [n for n in scene.known.landmarks[ref].nodes if n != scene.node_id]
    if scene.distance(ref, ask=False) > scene.config.relaxed_landmark_m and seen_from:
        return f"; to reach {ref}, go back to {seen_from[-1]}"
    b = bearing_deg(scene.pose, p)
    way = "straight" if abs(b) <= 45 else "back" if abs(b) >= 135 else side(b)
    return f"; to reach {ref}, go {way}"


def heading_changes(scene: Scene, t: Trail,
                    moves: list[KnownEdge]) -> list[tuple[KnownEdge, float | None]]:  # fmt: skip
    """Each move's heading change from the heading at the trail's start (degrees, +
    left): from its path when shown, else from a consolidated fact about a move out of
    the start place; None when neither is shown."""
    start = t.start
    yaw = start.heading
    if yaw is None:  # a shown move out of the start place starts with its heading
        out = [e.start_yaw for e in t.edges if e.source == start.node_id]
        yaw = next((y for y in out if y is not None), None)
    out = []
    for e in moves:
        path = scene.known.path(e.edge_id, scene.asks)
        if path is not None and yaw is not None:
            out.append((e, turn_deg(yaw, travel_yaw(path))))
        elif e.turn_deg is not None and e.source == start.node_id:
            out.append((e, e.turn_deg))
        else:
            out.append((e, None))
    return out


def _turned(direction: str, scene: Scene, t: Trail) -> Finding:
    content, tol = f"turned {direction}", scene.config.turn_tolerance_deg
    moves = t.moves(scene.config.min_move_m)
    if not moves:
        return Finding(content, False, f"no move since {t.start.node_id}")
    changes = heading_changes(scene, t, moves)
    turns = [(e, deg) for e, deg in changes if deg is not None]
    if not turns:
        refs = ", ".join(e.edge_id for e in moves)
        return Finding(content, False, f"the headings of {refs} are not shown")
    for e, deg in turns:
        if abs((deg - TURNS[direction] + 180.0) % 360.0 - 180.0) <= tol:
            detail = f"{e.edge_id} headed {deg:+.0f} deg from the heading at {t.start.node_id}"
            return Finding(content, True, detail, (e.edge_id,), ((e.edge_id, EDGE_FIELDS),))
    seen = ", ".join(f"{e.edge_id} {deg:+.0f} deg" for e, deg in turns)
    return Finding(content, False, f"moves since {t.start.node_id}: {seen}")


def _stairs(direction: str | None, scene: Scene, t: Trail) -> Finding:
    content = f"went {direction} the stairs" if direction else "took the stairs"
    wanted = ("stairs_up", "stairs_down") if direction is None else (f"stairs_{direction}",)
    for e in t.edges:
        if e.relation in wanted:
            detail = f"{e.edge_id} {e.source}->{e.target} {e.relation}"
            return Finding(content, True, detail, (e.edge_id,), ((e.edge_id, STAIRS_FIELDS),))
    here, start = scene.known.nodes[scene.node_id].floor, t.start.floor
    change = here - start
    ok = change != 0 if direction is None else change * (1 if direction == "up" else -1) > 0
    return Finding(content, ok, f"floor {start} at {t.start.node_id}, floor {here} now")


def in_room(room: str, scene: Scene) -> Finding:
    """The current place's indicators name `room`. When they do not, the indicators of
    `room` seen elsewhere are looked up (whose positions are not shown: a need), so that
    the way there can be taken towards them."""
    guess = scene.room()
    detail = f"room guess at {scene.node_id}: {guess.text()}"
    if not guess.names(room):
        elsewhere = [lm for name in indicators((room,)) for lm in scene.landmarks(name, ask=True)]
        if elsewhere:
            seen = ", ".join(scene.label(lm.landmark_id) for lm in elsewhere[:2])
            detail += f"; {pretty(room)} indicators seen elsewhere: {seen}"
            detail += way_to(scene, elsewhere[0].landmark_id)
    probes = ((scene.node_id, ("landmarks",)),)
    return Finding(f"in the {pretty(room)}", guess.names(room), detail, (scene.node_id,), probes)


def _out_of(clause: Clause, scene: Scene, t: Trail) -> Finding:
    """After a move, the current place's indicators name another room than the step's
    (the room left, or the room not to enter)."""
    room = clause.rooms[0] if clause.action == "exit" else clause.rooms[-1]
    phrase = "out of" if clause.action == "exit" else "not in"
    guess, moved = scene.room(), bool(t.moves(scene.config.min_move_m))
    detail = f"room guess at {scene.node_id}: {guess.text()}" + ("" if moved else ", no move yet")
    probes = ((scene.node_id, ("landmarks",)),)
    ok = moved and not guess.names(room)
    return Finding(f"{phrase} the {pretty(room)}", ok, detail, (scene.node_id,), probes)


def _straight(scene: Scene, t: Trail) -> Finding:
    tol = scene.config.turn_tolerance_deg
    for e, deg in heading_changes(scene, t, t.moves(scene.config.straight_move_m)):
        if deg is not None and abs(deg) <= tol:
            detail = f"{e.edge_id} headed {deg:+.0f} deg from the heading at {t.start.node_id}"
            return Finding("moved forward", True, detail, (e.edge_id,), ((e.edge_id, EDGE_FIELDS),))
    return Finding("moved forward", False, f"no straight move since {t.start.node_id}")


def _moved(scene: Scene, t: Trail) -> Finding:
    moves = t.moves(scene.config.min_move_m)
    if not moves:
        return Finding("moved on", False, f"no move since {t.start.node_id}")
    e = moves[-1]
    return Finding(
        "moved on",
        True,
        f"{e.edge_id} {e.source}->{e.target}",
        (e.edge_id,),
        ((e.edge_id, EDGE_FIELDS),),
    )


def _stop(clause: Clause, scene: Scene) -> list[Finding]:
    names = detectable(clause)
    if names:
        return stop_near(names[0], scene)
    if clause.rooms:
        return [in_room(clause.rooms[-1], scene)]
    return [Finding("stop here", True, "the step names no stop constraint")]


def stop_near(name: str, scene: Scene) -> list[Finding]:
    """The stop landmark located within the approach range, and the agent close to it."""
    cfg = scene.config
    located = f"{pretty(name)} located within {cfg.approach_range_m:.1f} m"
    close = f"agent within {cfg.stop_near_m:.1f} m of the {pretty(name)}"
    found = scene.landmarks(name)
    if not found:
        detail = f"no {pretty(name)} detected yet"
        return [Finding(located, False, detail), Finding(close, False, detail)]
    ref = found[0].landmark_id
    d = scene.distance(ref)
    detail = f"{scene.label(ref)} {d:.1f} m from the agent"
    return [
        Finding(located, d <= cfg.approach_range_m, detail, (ref,), ((ref, ("rgb",)),)),
        Finding(close, d <= cfg.stop_near_m, detail, (ref,)),
    ]
