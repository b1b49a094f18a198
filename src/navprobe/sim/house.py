"""Procedural houses: floor plan + structure geometry + furniture, from one seed.

`generate_house(seed)` is deterministic: the same seed (and floor count) gives the same
house byte for byte. World frame: Habitat's (y up, metres); floor 0 is at y = 0 and
floor 1 at y = FLOOR_HEIGHT. The house is privileged: only the simulator reads it.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from navprobe.sim.furnish import PlacedObject, furnish
from navprobe.sim.layout import Door, FloorPlan, Rect, Room
from navprobe.sim.plan import WALL_T, enclosure, generate_plan
from navprobe.sim.scene import (
    PATTERN_CARPET,
    PATTERN_PLAIN,
    PATTERN_PLANKS,
    PATTERN_STRIPES,
    PATTERN_TILES,
    BoxScene,
    SceneBuilder,
)

CEILING = 2.7  # room height, metres
DOOR_HEIGHT = 2.1
SLAB = 0.05  # thickness of a floor box below y = floor height

# Floor (colour, pattern) and wall colour by room type.
FLOOR_LOOK = {
    "living_room": ((0.55, 0.38, 0.24), PATTERN_PLANKS),
    "kitchen": ((0.80, 0.78, 0.72), PATTERN_TILES),
    "dining_room": ((0.50, 0.33, 0.20), PATTERN_PLANKS),
    "bedroom": ((0.62, 0.52, 0.60), PATTERN_CARPET),
    "bathroom": ((0.70, 0.82, 0.86), PATTERN_TILES),
    "office": ((0.45, 0.47, 0.52), PATTERN_CARPET),
    "hallway": ((0.60, 0.44, 0.30), PATTERN_PLANKS),
    "laundry_room": ((0.72, 0.72, 0.70), PATTERN_TILES),
}
WALL_LOOK = {
    "living_room": ((0.90, 0.86, 0.76), PATTERN_PLAIN),
    "kitchen": ((0.93, 0.93, 0.88), PATTERN_TILES),
    "dining_room": ((0.80, 0.72, 0.60), PATTERN_STRIPES),
    "bedroom": ((0.72, 0.80, 0.88), PATTERN_PLAIN),
    "bathroom": ((0.88, 0.94, 0.96), PATTERN_TILES),
    "office": ((0.82, 0.86, 0.78), PATTERN_PLAIN),
    "hallway": ((0.88, 0.84, 0.80), PATTERN_STRIPES),
    "laundry_room": ((0.86, 0.86, 0.90), PATTERN_PLAIN),
}
CEILING_COLOR = (0.95, 0.95, 0.93)
STAIR_COLOR = (0.45, 0.30, 0.18)
RAIL_COLOR = (0.25, 0.20, 0.16)
WINDOW_COLOR = (0.62, 0.80, 0.95)


@dataclass(frozen=True)
class HouseSpec:
    """What identifies a built-in house: its seed and its number of floors."""

    seed: int
    floors: int

    @property
    def name(self) -> str:
        return f"house_s{self.seed}_f{self.floors}"

    @property
    def scene_id(self) -> str:
        return f"builtin/{self.name}"

    @property
    def scene_file(self) -> str:
        """The house's exported Habitat scene, relative to a data root's scenes folder
        (`data/scene_datasets`), as Matterport3D's `mp3d/<id>/<id>.glb`."""
        return f"{self.scene_id}/{self.name}.glb"

    @staticmethod
    def parse(scene_id: str) -> HouseSpec:
        """The house named by a built-in scene id, or by its exported scene file."""
        m = re.fullmatch(r"builtin/house_s(\d+)_f([12])(?:/house_s\1_f\2\.glb)?", scene_id)
        if not m:
            raise ValueError(
                f"not a built-in scene id: {scene_id!r} (expected builtin/house_s<seed>_f<1|2>"
                " or its exported scene file builtin/house_s<seed>_f<1|2>/house_s<seed>_f<1|2>.glb)"
            )
        return HouseSpec(int(m.group(1)), int(m.group(2)))


@dataclass
class House:
    spec: HouseSpec
    plan: FloorPlan
    scene: BoxScene
    objects: list[PlacedObject] = field(default_factory=list)

    @property
    def rooms(self) -> list[Room]:
        return self.plan.rooms

    def floor_y(self, floor: int) -> float:
        return floor * self.plan.floor_height

    def room_at(self, x: float, z: float, floor: int) -> Room | None:
        for r in self.plan.rooms_on(floor):
            if r.rect.contains(x, z):
                return r
        return None


def floors_for_seed(seed: int, two_floor_share: float) -> int:
    """Floor count of the house of `seed` when a share of houses has two floors."""
    if not 0.0 <= two_floor_share <= 1.0:
        raise ValueError(f"two_floor_share must be in [0, 1], got {two_floor_share}")
    return 2 if np.random.default_rng([seed, 7]).uniform() < two_floor_share else 1


def generate_house(seed: int, floors: int | None = None, two_floor_share: float = 0.3) -> House:
    """The house of `seed`; `floors` defaults to a draw with `two_floor_share`."""
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    spec = HouseSpec(seed, floors if floors is not None else floors_for_seed(seed, two_floor_share))
    rng = np.random.default_rng(seed)
    for _ in range(20):
        plan = generate_plan(rng, spec.floors)
        sb = SceneBuilder()
        build_structure(sb, plan)
        objects = furnish(sb, plan, rng)
        if objects is not None:
            return House(spec, plan, sb.build(), objects)
    raise RuntimeError(f"house seed {seed}: could not furnish a plan with every target")


# --- structure ----------------------------------------------------------------------


def rect_minus(r: Rect, hole: Rect | None) -> list[Rect]:
    """`r` minus `hole` as up to four rectangles."""
    if hole is None or not r.intersects(hole):
        return [r]
    h = Rect(max(r.x0, hole.x0), max(r.z0, hole.z0), min(r.x1, hole.x1), min(r.z1, hole.z1))
    parts = [
        Rect(r.x0, r.z0, r.x1, h.z0),
        Rect(r.x0, h.z1, r.x1, r.z1),
        Rect(r.x0, h.z0, h.x0, h.z1),
        Rect(h.x1, h.z0, r.x1, h.z1),
    ]
    return [p for p in parts if p.width > 1e-6 and p.depth > 1e-6]


def build_structure(sb: SceneBuilder, plan: FloorPlan) -> None:
    """Floors, ceilings, walls with door openings and windows, stairs and railings."""
    hole = plan.stairs.rect if plan.stairs else None
    for room in plan.rooms:
        y = room.floor * plan.floor_height
        color, pattern = FLOOR_LOOK[room.type]
        fid = sb.new_instance("floor", room.index, room.floor)
        for part in rect_minus(room.rect, hole if room.floor == 1 else None):
            sb.box((part.x0, y - SLAB, part.z0), (part.x1, y, part.z1), color, fid, pattern)
        cid = sb.new_instance("ceiling", room.index, room.floor)
        top = (
            (plan.floor_height - SLAB) if (room.floor == 0 and plan.floors == 2) else CEILING + 0.05
        )
        for part in rect_minus(room.rect, hole if room.floor == 0 else None):
            sb.box((part.x0, y + CEILING, part.z0), (part.x1, y + top, part.z1), CEILING_COLOR, cid)
        _walls(sb, plan, room, y)
    if plan.stairs:
        _stairs(sb, plan)


def _edges(r: Rect):
    """The four edges of a room as (axis, coord, lo, hi, inward sign)."""
    return [
        ("z", r.z0, r.x0, r.x1, 1),
        ("z", r.z1, r.x0, r.x1, -1),
        ("x", r.x0, r.z0, r.z1, 1),
        ("x", r.x1, r.z0, r.z1, -1),
    ]


def _span_box(axis: str, coord: float, sign: int, lo: float, hi: float, y0: float, y1: float,
              thick: float):  # fmt: skip
    """Corners of a wall strip on one side of the line `axis = coord`."""
    c0, c1 = sorted((coord, coord + sign * thick))
    if axis == "z":
        return (lo, y0, c0), (hi, y1, c1)
    return (c0, y0, lo), (c1, y1, hi)


def _walls(sb: SceneBuilder, plan: FloorPlan, room: Room, y: float) -> None:
    color, pattern = WALL_LOOK[room.type]
    wid = sb.new_instance("wall", room.index, room.floor)
    doors = [d for d in plan.doors if room.index in (d.a, d.b)]
    half = WALL_T / 2
    for axis, coord, lo, hi, sign in _edges(room.rect):
        gaps = sorted((d.lo, d.hi) for d in doors if d.axis == axis and abs(d.coord - coord) < 1e-6)
        start = lo
        for g_lo, g_hi in gaps:
            if g_lo > start:
                sb.box(*_span_box(axis, coord, sign, start, g_lo, y, y + CEILING, half), color, wid,
                       pattern)  # fmt: skip
            sb.box(*_span_box(axis, coord, sign, g_lo, g_hi, y + DOOR_HEIGHT, y + CEILING, half),
                   color, wid, pattern)  # fmt: skip
            start = g_hi
        if hi > start:
            sb.box(*_span_box(axis, coord, sign, start, hi, y, y + CEILING, half), color, wid,
                   pattern)  # fmt: skip
        if not gaps and _is_exterior(plan, axis, coord) and hi - lo >= 2.2:
            _window(sb, room, axis, coord, sign, (lo + hi) / 2, y)


def _is_exterior(plan: FloorPlan, axis: str, coord: float) -> bool:
    fp = plan.footprint
    edges = (fp.x0, fp.x1) if axis == "x" else (fp.z0, fp.z1)
    return any(abs(coord - e) < 1e-6 for e in edges)


def _window(sb: SceneBuilder, room: Room, axis: str, coord: float, sign: int, mid: float,
            y: float) -> None:  # fmt: skip
    """A pane set 1 cm proud of the wall's inner face, 0.9-2.0 m above the floor."""
    iid = sb.new_instance("window", room.index, room.floor)
    inner = coord + sign * WALL_T / 2
    lo, hi = _span_box(axis, inner, sign, mid - 0.6, mid + 0.6, y + 0.9, y + 2.0, 0.01)
    sb.box(lo, hi, WINDOW_COLOR, iid)
    frame_lo, frame_hi = _span_box(axis, inner, sign, mid - 0.65, mid + 0.65, y + 0.85, y + 0.9,
                                   0.04)  # fmt: skip
    sb.box(frame_lo, frame_hi, (0.95, 0.95, 0.95), iid)


def _stairs(sb: SceneBuilder, plan: FloorPlan) -> None:
    st = plan.stairs
    assert st is not None
    sid = sb.new_instance("stairs", st.room, 0)
    tread = st.run / st.steps
    for i in range(st.steps):
        a, b = run_interval(st, i * tread, (i + 1) * tread)
        sb.box((a[0], 0.0, a[1]), (b[0], (i + 1) * st.rise / st.steps, b[1]), STAIR_COLOR, sid,
               PATTERN_PLANKS)  # fmt: skip
    # Enclosure walls on floor 0: every side of `enclosure` outside the stair rect.
    wid = sb.new_instance("wall", st.room, 0)
    wall_color = WALL_LOOK["hallway"][0]
    for part in rect_minus(enclosure(st.rect, st.direction), st.rect):
        if not _touches_room_wall(plan, part):
            sb.box((part.x0, 0.0, part.z0), (part.x1, plan.floor_height - SLAB, part.z1),
                   wall_color, wid)  # fmt: skip
    _railing(sb, plan)


def run_interval(st, s0: float, s1: float):
    """Corners (x, z) of the slice of the stairs between run distances s0 and s1."""
    r, (dx, dz) = st.rect, st.direction
    if dx > 0:
        return (r.x0 + s0, r.z0), (r.x0 + s1, r.z1)
    if dx < 0:
        return (r.x1 - s1, r.z0), (r.x1 - s0, r.z1)
    if dz > 0:
        return (r.x0, r.z0 + s0), (r.x1, r.z0 + s1)
    return (r.x0, r.z1 - s1), (r.x1, r.z1 - s0)


def _touches_room_wall(plan: FloorPlan, part: Rect) -> bool:
    """True for enclosure strips lying inside a room's own wall skin (outer wall)."""
    room = plan.rooms[plan.stairs.room]
    inner = room.rect.inset(WALL_T / 2)
    return not inner.intersects(part, gap=-1e-6)


def _railing(sb: SceneBuilder, plan: FloorPlan) -> None:
    """Posts and a handrail around the stair opening on floor 1, open at the top edge."""
    st = plan.stairs
    y = plan.floor_height
    rid = sb.new_instance("railing", -1, 1)
    r = st.rect
    top_edge = {(1, 0): "x1", (-1, 0): "x0", (0, 1): "z1", (0, -1): "z0"}[st.direction]
    sides = {
        "z0": ((r.x0, r.z0 - 0.05), (r.x1, r.z0)),
        "z1": ((r.x0, r.z1), (r.x1, r.z1 + 0.05)),
        "x0": ((r.x0 - 0.05, r.z0), (r.x0, r.z1)),
        "x1": ((r.x1, r.z0), (r.x1 + 0.05, r.z1)),
    }
    for name, (a, b) in sides.items():
        if name == top_edge:
            continue
        sb.box((a[0], y + 0.85, a[1]), (b[0], y + 0.92, b[1]), RAIL_COLOR, rid)
        length = max(b[0] - a[0], b[1] - a[1])
        for t in np.linspace(0.0, 1.0, max(2, int(length / 0.45) + 1)):
            px = a[0] + t * (b[0] - a[0] - 0.05)
            pz = a[1] + t * (b[1] - a[1] - 0.05)
            sb.box((px, y, pz), (px + 0.05, y + 0.85, pz + 0.05), RAIL_COLOR, rid)


def doors_of(plan: FloorPlan, room: Room) -> list[Door]:
    return [d for d in plan.doors if room.index in (d.a, d.b)]
