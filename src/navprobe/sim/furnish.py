"""Furnishing rules: which furniture goes in which room type, and where.

Objects are placed by room-type rules, against walls or free-standing, never
overlapping one another (rugs excepted: they lie under other furniture), never in a
door's swing zone or the stairs' entry, and only where the room stays walkable: every
door of the room remains connected and every object can be walked up to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from navprobe.sim.furniture_mesh import build_furniture
from navprobe.sim.furniture_models import MODELS
from navprobe.sim.furniture_placement import footprint, front_direction
from navprobe.sim.layout import FloorPlan, Rect, Room
from navprobe.sim.plan import WALL_T, enclosure, landing
from navprobe.sim.scene import SceneBuilder

OBJECTNAV_TARGETS = ("chair", "bed", "plant", "toilet", "tv_monitor", "sofa")

# (category, min count, max count) per room type, in placement order.
RULES: dict[str, list[tuple[str, int, int]]] = {
    "living_room": [
        ("sofa", 1, 1), ("tv_monitor", 1, 1), ("rug", 0, 1), ("coffee_table", 1, 1),
        ("armchair", 0, 1), ("plant", 1, 2), ("lamp", 0, 1), ("bookshelf", 0, 1),
        ("fireplace", 0, 1), ("piano", 0, 1),
    ],
    "kitchen": [
        ("refrigerator", 1, 1), ("stove", 1, 1), ("kitchen_counter", 1, 2), ("sink", 1, 1),
        ("table", 0, 1), ("cabinet", 0, 1), ("plant", 0, 1),
    ],
    "dining_room": [("dining_table", 1, 1), ("cabinet", 0, 1), ("plant", 0, 1), ("lamp", 0, 1)],
    "bedroom": [
        ("bed", 1, 1), ("wardrobe", 1, 1), ("dresser", 0, 1), ("desk", 0, 1), ("chair", 0, 1),
        ("plant", 0, 1), ("lamp", 0, 1), ("rug", 0, 1), ("tv_monitor", 0, 1),
    ],
    "bathroom": [("toilet", 1, 1), ("sink", 1, 1), ("bathtub", 0, 1), ("shower", 0, 1),
                 ("cabinet", 0, 1), ("plant", 0, 1)],
    "office": [("desk", 1, 1), ("bookshelf", 1, 2), ("chair", 0, 1), ("cabinet", 0, 1),
               ("plant", 0, 1), ("lamp", 0, 1)],
    "hallway": [("plant", 0, 1), ("cabinet", 0, 1), ("lamp", 0, 1), ("bookshelf", 0, 1)],
    "laundry_room": [("washing_machine", 1, 2), ("cabinet", 0, 1), ("sink", 0, 1)],
}  # fmt: skip

CELL = 0.1  # resolution of the walkability check, metres
BODY = 0.25  # clearance kept around furniture for walking (agent radius + margin), metres
REACH = 0.7  # an object must be walkable to within this distance, metres
TRIES = 40


@dataclass(frozen=True)
class PlacedObject:
    """A furniture instance: footprint rect (world x-z, metres), base height y, facing."""

    instance_id: int
    category: str
    room: int
    floor: int
    rect: Rect
    y: float
    height: float
    facing: int

    @property
    def center(self) -> tuple[float, float, float]:
        cx, cz = self.rect.center
        return (cx, self.y + self.height / 2.0, cz)


class RoomFurnisher:
    """Places objects in one room while keeping it walkable."""

    def __init__(self, plan: FloorPlan, room: Room, rng: np.random.Generator):
        self.room, self.rng = room, rng
        self.y = room.floor * plan.floor_height
        self.inner = room.rect.inset(WALL_T / 2 + 0.02)
        self.keep_clear = _keep_clear_zones(plan, room)
        self.stairs = _stair_block(plan, room)
        # What blocks walking besides furniture: the room's own walls (door openings left
        # open) and the stairs, but not the stairs' entry zone, where one walks onto them.
        self.fixed = _wall_strips(plan, room) + _stair_solid(plan, room)
        self.placed: list[tuple[str, Rect, int]] = []
        self.door_cells = [self._cell(*p) for p in _door_points(plan, room)]

    # -- geometry helpers -------------------------------------------------------
    def _cell(self, x: float, z: float) -> tuple[int, int]:
        return int((z - self.inner.z0) / CELL), int((x - self.inner.x0) / CELL)

    def _grid_shape(self) -> tuple[int, int]:
        return int(np.ceil(self.inner.depth / CELL)), int(np.ceil(self.inner.width / CELL))

    def _mask(self, rects: list[Rect], grow: float) -> np.ndarray:
        m = np.zeros(self._grid_shape(), bool)
        for r in rects:
            g = r.inset(-grow)
            i0, j0 = self._cell(g.x0, g.z0)
            i1, j1 = self._cell(g.x1, g.z1)
            m[max(i0, 0) : max(i1 + 1, 0), max(j0, 0) : max(j1 + 1, 0)] = True
        return m

    def walkable(self, extra: Rect | None = None) -> bool:
        """Doors stay connected and every object stays reachable with `extra` placed."""
        solid = [r for c, r, _ in self.placed if not MODELS[c].walkable_under]
        if extra is not None:
            solid.append(extra)
        free = ~self._mask(solid + self.fixed, BODY)
        labels, _ = ndimage.label(free)
        h, w = free.shape
        ids = {labels[min(max(i, 0), h - 1), min(max(j, 0), w - 1)] for i, j in self.door_cells}
        if 0 in ids or len(ids) != 1:
            return False
        reach = labels == ids.pop()
        return all((reach & self._mask([r], REACH)).any() for r in solid)

    def fits(self, rect: Rect, category: str) -> bool:
        inside = (
            rect.x0 >= self.inner.x0 and rect.z0 >= self.inner.z0
            and rect.x1 <= self.inner.x1 and rect.z1 <= self.inner.z1
        )  # fmt: skip
        if not inside:
            return False
        rug = MODELS[category].walkable_under
        for c, other, _ in self.placed:
            if MODELS[c].walkable_under == rug and rect.intersects(other, gap=0.05):
                return False
        if rug:
            return True
        blocked = self.keep_clear + self.stairs
        return not any(rect.intersects(z) for z in blocked) and self.walkable(rect)

    # -- placement -----------------------------------------------------------------
    def _wall_pose(self, category: str) -> tuple[Rect, int]:
        edge = int(self.rng.integers(4))
        inward = [(0, 1), (0, -1), (1, 0), (-1, 0)][edge]
        facing = next(k for k in range(4) if _dir(front_direction(k)) == inward)
        fx, fz = footprint(category, facing)
        r = self.inner
        if edge < 2:
            x0 = float(self.rng.uniform(r.x0, max(r.x0, r.x1 - fx)))
            z0 = r.z0 if edge == 0 else r.z1 - fz
        else:
            z0 = float(self.rng.uniform(r.z0, max(r.z0, r.z1 - fz)))
            x0 = r.x0 if edge == 2 else r.x1 - fx
        return _rect(x0, z0, fx, fz), facing

    def _free_pose(self, category: str) -> tuple[Rect, int]:
        facing = int(self.rng.integers(4))
        fx, fz = footprint(category, facing)
        r = self.inner
        cx = float(self.rng.uniform(r.x0 + fx / 2, max(r.x0 + fx / 2, r.x1 - fx / 2)))
        cz = float(self.rng.uniform(r.z0 + fz / 2, max(r.z0 + fz / 2, r.z1 - fz / 2)))
        return _rect(cx - fx / 2, cz - fz / 2, fx, fz), facing

    def try_place(self, category: str) -> tuple[Rect, int] | None:
        pose = self._wall_pose if MODELS[category].against_wall else self._free_pose
        for _ in range(TRIES):
            rect, facing = pose(category)
            if self.fits(rect, category):
                self.placed.append((category, rect, facing))
                return rect, facing
        return None

    def place_at(self, category: str, cx: float, cz: float, facing: int) -> bool:
        fx, fz = footprint(category, facing)
        rect = _rect(cx - fx / 2, cz - fz / 2, fx, fz)
        if self.fits(rect, category):
            self.placed.append((category, rect, facing))
            return True
        return False


def _dir(v: tuple[float, float]) -> tuple[int, int]:
    return (round(v[0]), round(v[1]))


def _rect(x0: float, z0: float, fx: float, fz: float) -> Rect:
    x0, z0 = round(x0, 3), round(z0, 3)
    return Rect(x0, z0, round(x0 + fx, 3), round(z0 + fz, 3))


def _door_points(plan: FloorPlan, room: Room) -> list[tuple[float, float]]:
    """Points 0.35 m inside the room in front of each of its doors, in front of the stairs'
    entry (floor 0) and on their landing (floor 1): all must stay connected."""
    pts = []
    cx, cz = room.rect.center
    for d in plan.doors:
        if room.index in (d.a, d.b):
            x, z = d.center
            if d.axis == "x":
                x += 0.35 if cx > d.coord else -0.35
            else:
                z += 0.35 if cz > d.coord else -0.35
            pts.append((x, z))
    if plan.stairs is not None and plan.stairs.room == room.index:
        pts.append(_stair_entry(plan).center)
    if plan.stairs is not None and room.floor == 1:
        top = landing(plan.stairs.rect, plan.stairs.direction).center
        if room.rect.contains(*top):
            pts.append(top)
    return pts


def _keep_clear_zones(plan: FloorPlan, room: Room) -> list[Rect]:
    """Door swing zones (0.9 m deep on each side of every door of the room)."""
    zones = []
    for d in plan.doors:
        if room.index in (d.a, d.b):
            if d.axis == "x":
                zones.append(Rect(d.coord - 0.9, d.lo - 0.1, d.coord + 0.9, d.hi + 0.1))
            else:
                zones.append(Rect(d.lo - 0.1, d.coord - 0.9, d.hi + 0.1, d.coord + 0.9))
    return zones


def _stair_entry(plan: FloorPlan) -> Rect:
    st = plan.stairs
    r, (dx, dz) = st.rect, st.direction
    if dx > 0:
        return Rect(r.x0 - 0.9, r.z0, r.x0, r.z1)
    if dx < 0:
        return Rect(r.x1, r.z0, r.x1 + 0.9, r.z1)
    if dz > 0:
        return Rect(r.x0, r.z0 - 0.9, r.x1, r.z0)
    return Rect(r.x0, r.z1, r.x1, r.z1 + 0.9)


def _wall_strips(plan: FloorPlan, room: Room) -> list[Rect]:
    """The walls around `room` (WALL_T thick, centred on its edges) minus door openings."""
    r, half = room.rect, WALL_T / 2
    edges = [("z", r.z0, r.x0, r.x1), ("z", r.z1, r.x0, r.x1), ("x", r.x0, r.z0, r.z1),
             ("x", r.x1, r.z0, r.z1)]  # fmt: skip
    strips = []
    for axis, coord, lo, hi in edges:
        gaps = sorted(
            (d.lo, d.hi)
            for d in plan.doors
            if room.index in (d.a, d.b) and d.axis == axis and abs(d.coord - coord) < 1e-6
        )
        start = lo
        for g_lo, g_hi in [*gaps, (hi, hi)]:
            if g_lo > start:
                a, b = (start, g_lo)
                strips.append(
                    Rect(a, coord - half, b, coord + half)
                    if axis == "z"
                    else Rect(coord - half, a, coord + half, b)
                )
            start = max(start, g_hi)
    return strips


def _stair_solid(plan: FloorPlan, room: Room) -> list[Rect]:
    """What of the stairs blocks walking: the enclosure (floor 0, not its entry zone) or the
    opening with its railing (floor 1, not the landing)."""
    st = plan.stairs
    if st is None:
        return []
    if room.floor == 0:
        return [enclosure(st.rect, st.direction)] if st.room == room.index else []
    return [st.rect.inset(-0.05)]


def _stair_block(plan: FloorPlan, room: Room) -> list[Rect]:
    """Footprints furniture must avoid: the stairs enclosure and its entry (floor 0), or
    the stair opening and its landing (floor 1)."""
    st = plan.stairs
    if st is None:
        return []
    if room.floor == 0:
        return (
            [enclosure(st.rect, st.direction), _stair_entry(plan)] if st.room == room.index else []
        )
    return [st.rect.inset(-0.3), landing(st.rect, st.direction).inset(-0.1)]


# --- groups ----------------------------------------------------------------------


def _chairs_around(f: RoomFurnisher, table: Rect, per_side: int, chair: str = "chair") -> None:
    """Chairs facing the table along its two long sides."""
    long_x = table.width >= table.depth
    n_side = max(1, per_side)
    for side in (-1, 1):
        for k in range(n_side):
            t = (k + 1) / (n_side + 1)
            if long_x:
                cx = table.x0 + t * table.width
                cz = (table.z0 - 0.3) if side < 0 else (table.z1 + 0.3)
                want = (0, 1) if side < 0 else (0, -1)
            else:
                cz = table.z0 + t * table.depth
                cx = (table.x0 - 0.3) if side < 0 else (table.x1 + 0.3)
                want = (1, 0) if side < 0 else (-1, 0)
            facing = next(q for q in range(4) if _dir(front_direction(q)) == want)
            f.place_at(chair, cx, cz, facing)


def _in_front(f: RoomFurnisher, anchor: Rect, facing: int, category: str, gap: float) -> None:
    """`category` in front of `anchor`, turned to face it (a chair at a desk)."""
    dx, dz = front_direction(facing)
    fx, fz = footprint(category, (facing + 2) % 4)
    cx, cz = anchor.center
    cx += dx * (anchor.width / 2 + gap + fx / 2)
    cz += dz * (anchor.depth / 2 + gap + fz / 2)
    f.place_at(category, cx, cz, (facing + 2) % 4)


def _beside(f: RoomFurnisher, anchor: Rect, facing: int, category: str) -> None:
    """`category` against the same wall on both sides of `anchor` (nightstands by a bed)."""
    dx, dz = front_direction(facing)
    fx, fz = footprint(category, facing)
    cx, cz = anchor.center
    for s in (-1, 1):
        if dx == 0:  # the wall runs along x
            x = cx + s * (anchor.width / 2 + 0.05 + fx / 2)
            z = (anchor.z0 + fz / 2) if dz > 0 else (anchor.z1 - fz / 2)
        else:
            z = cz + s * (anchor.depth / 2 + 0.05 + fz / 2)
            x = (anchor.x0 + fx / 2) if dx > 0 else (anchor.x1 - fx / 2)
        f.place_at(category, x, z, facing)


def _satellites(f: RoomFurnisher, category: str, rect: Rect, facing: int) -> None:
    if category == "dining_table":
        _chairs_around(f, rect, 2 if max(rect.width, rect.depth) > 1.3 else 1)
    elif category == "table":
        _chairs_around(f, rect, 1)
    elif category == "desk":
        _in_front(f, rect, facing, "office_chair" if f.room.type == "office" else "chair", 0.05)
    elif category == "bed":
        _beside(f, rect, facing, "nightstand")


# --- house level ---------------------------------------------------------------


def furnish(
    sb: SceneBuilder, plan: FloorPlan, rng: np.random.Generator
) -> list[PlacedObject] | None:
    """Furnish every room; None when an ObjectNav target category could not be placed."""
    furnishers = {r.index: RoomFurnisher(plan, r, rng) for r in plan.rooms}
    for room in plan.rooms:
        f = furnishers[room.index]
        for category, lo, hi in RULES[room.type]:
            for _ in range(int(rng.integers(lo, hi + 1))):
                got = f.try_place(category)
                if got:
                    _satellites(f, category, *got)
    if not _ensure_targets(furnishers, plan):
        return None
    return _build_objects(sb, plan, furnishers, rng)


TARGET_ROOMS = {
    "chair": ("dining_room", "kitchen", "office", "bedroom", "living_room"),
    "bed": ("bedroom",),
    "plant": ("living_room", "hallway", "bedroom", "office", "dining_room"),
    "toilet": ("bathroom",),
    "tv_monitor": ("living_room", "bedroom", "office"),
    "sofa": ("living_room", "office", "bedroom"),
}


def _ensure_targets(furnishers: dict[int, RoomFurnisher], plan: FloorPlan) -> bool:
    """Place any ObjectNav target still missing in a room where it belongs."""
    for target in OBJECTNAV_TARGETS:
        if any(c == target for f in furnishers.values() for c, _, _ in f.placed):
            continue
        rooms = [r for t in TARGET_ROOMS[target] for r in plan.rooms if r.type == t]
        if not any(furnishers[r.index].try_place(target) for r in rooms):
            return False
    return True


def _build_objects(sb, plan, furnishers, rng) -> list[PlacedObject]:
    objects = []
    for room in plan.rooms:
        f = furnishers[room.index]
        for category, rect, facing in f.placed:
            iid = sb.new_instance(category, room.index, room.floor)
            build_furniture(sb, category, iid, rect.center, f.y, facing, rng)
            height = MODELS[category].height
            objects.append(PlacedObject(iid, category, room.index, room.floor, rect, f.y, height,
                                        facing))  # fmt: skip
    return objects
