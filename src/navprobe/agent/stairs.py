"""VerticalMove over stairs, from the agent's own pose, depth and detections.

Stair region: the pixels of the stairs detections' boxes in the planning views with a
valid depth, back-projected, on the flight's side of the base height (up: from the
floor to `MAX_RISE_M` above it; down: the floor and below it), kept when they lie on
the floor or on the flight's plane (a RANSAC fit of the sloped plane most of them lie
near: walls and railings in the box are dropped), painted on the base's level of the
occupancy map and closed over small gaps. The box's bottom rows reach the
floor at the foot of an up flight (or at the top edge of a down one), so the region
joins the floor the agent stands on. FSS treats it as traversable (`extra_traversable`)
so that the VerticalMove's candidates lie on and beyond the stairs.

Climb: after the approach, when the flight's first steps were seen, a move to the floor
in line with the flight before its edge and one onto those steps (a flight is entered
at its end, not over a railing); then short moves (`stair_step_m`) along its axis, each
aimed at the height the flight's slope predicts (so a navmesh snaps the target onto
the stair surface, not onto the floor under it), until a move leaves the base height
unchanged. The axis and slope are first the flight plane's gradient (without a plane:
towards the grounded point, and `stair_slope`), then follow the agent's own motion
and the rise per run it measured on the flight.
Outcomes: "climbed" (off the flight more than `CLIMB_M` higher / lower), "not on
stairs" (no rise in the first flat moves), "no floor change" (the rise stopped short),
"wrong way", "blocked" (no progress), "budget" (the climb's or the episode's actions).
World frame: Habitat's (y up, metres).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from navprobe.agent.config import AgentConfig
from navprobe.core.camera import backproject
from navprobe.core.geometry import Pose
from navprobe.core.observation import Detection, MoveOutcome, View
from navprobe.mapping.occupancy import OccupancyMap

STAIRS = "stairs"
FLOOR_BAND_M = 0.2  # points within this of the base height count as floor
MAX_RISE_M = 3.5  # stair points above this (up) are walls or ceiling
CLIMB_M = 1.0  # a base height change beyond this is a floor change (loop `_relation`)
ON_FLIGHT_M = 0.05  # a move that changes the base height by more is on the flight
NO_PROGRESS_M = 0.1  # a move shorter than this (horizontal) made no progress
FLAT_MOVES = 2  # flat moves in a row that end a climb that never (or no longer) rises
CLOSE_CELLS = 2  # closing of the region's cells over gaps between back-projected pixels
PLANE_TOL_M = 0.2  # stair points this close to the flight's plane lie on it (a step's
# tread and riser deviate from their mean plane by up to half a rise)
SLOPE_RANGE = (0.3, 1.5)  # rise per run of a flight's plane
MIN_PLANE_POINTS = 50
PLANE_SAMPLE = 3000  # points the plane is fitted to at most
PLANE_TRIALS = 200
ENTRY_BAND_M = (0.2, 0.7)  # heights along the climb of a flight's first steps
LINE_UP_M = 0.5  # the floor point lined up with a flight lies this far before its edge


@dataclass(frozen=True)
class StairRegion:
    """The detected stairs on the map: `mask` of the level at base height `floor_y`
    (metres); the `axis` (x, z) unit vector of travel along the flight and its `slope`
    (rise per run), both None when no flight plane was found; the `entry` point
    (x, y, z) on its first steps, if seen."""

    mask: np.ndarray
    floor_y: float
    axis: np.ndarray | None
    slope: float | None
    entry: np.ndarray | None = None

    def contains(self, occupancy: OccupancyMap, xyz: Sequence[float], margin_m: float) -> bool:
        """Whether a world point lies within `margin_m` of the region."""
        grid = occupancy.grid_for(self.floor_y)
        r, c = grid.cells(np.array([[xyz[0], xyz[2]]]))[0]
        n = int(np.ceil(margin_m / grid.cell_m))
        window = self.mask[max(r - n, 0) : r + n + 1, max(c - n, 0) : c + n + 1]
        return bool(window.any())


def stair_region(occupancy: OccupancyMap, views: Sequence[View],
                 detections: Sequence[Detection], pose: Pose,
                 direction: str) -> StairRegion | None:  # fmt: skip
    """The region of the stairs detected in `views` (taken at base `pose`) for a move
    `direction` ("up" | "down"); None without stairs pixels of valid depth."""
    base = pose.xyz[1]
    sign = 1.0 if direction == "up" else -1.0
    found = [(views[d.view], *_stair_pixels(views[d.view], d.box, base, sign))
             for d in detections if d.category == STAIRS]  # fmt: skip
    found = [(v, px, w) for v, px, w in found if px.any()]
    if not found:
        return None
    plane = _flight_plane(np.vstack([w[px] for _, px, w in found]), base, sign)
    mask, flight = None, []
    for view, px, world in found:
        if plane is not None:  # the floor and the flight's surface, not walls or railings
            on = px & (np.abs(_residual(plane, world)) < PLANE_TOL_M) & ~_floor(world, base)
            flight.append(world[on])
            px = px & (_floor(world, base) | on)
        cells = occupancy.pixel_mask(view, px, at_y=base)
        mask = cells if mask is None else mask | cells
    mask = ndimage.binary_closing(mask, np.ones((3, 3)), CLOSE_CELLS) | mask
    axis, slope = _axis(plane, sign)
    entry = _entry(np.vstack(flight), base, sign, axis) if flight else None
    return StairRegion(mask, base, axis, slope, entry)


def _entry(points: np.ndarray, base: float, sign: float,
           axis: np.ndarray | None) -> np.ndarray | None:  # fmt: skip
    """Where a climb enters the flight: on its first steps (its points within
    `ENTRY_BAND_M` of the base height along the climb: their mean position along the
    axis and height), midway across it (between the 5th and 95th percentiles of all its
    points across the axis). (x, y, z), or None with too few points."""
    q = sign * (points[:, 1] - base)
    near = points[(q > ENTRY_BAND_M[0]) & (q < ENTRY_BAND_M[1])]
    if axis is None or len(near) < 10:
        return None
    across = np.array([-axis[1], axis[0]])
    lateral = points[:, [0, 2]] @ across
    middle = 0.5 * (np.percentile(lateral, 5) + np.percentile(lateral, 95))
    xz = float(near[:, [0, 2]].mean(axis=0) @ axis) * axis + middle * across
    return np.array([xz[0], near[:, 1].mean(), xz[1]])


def _stair_pixels(view: View, box, base: float, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel mask (H, W) of a box's pixels with valid depth on the flight's side of the
    base height, and the view's world points (H, W, 3)."""
    x0, y0, x1, y1 = (round(v) for v in box)
    inside = np.zeros(view.depth.shape, bool)
    inside[max(y0, 0) : y1 + 1, max(x0, 0) : x1 + 1] = True
    valid = (view.depth > view.min_depth) & (view.depth < view.max_depth)
    world = backproject(view.depth, view.intrinsics, view.cam_to_world)
    q = sign * (world[..., 1] - base)  # height along the climb
    return inside & valid & (q >= -FLOOR_BAND_M) & (q <= MAX_RISE_M), world


def _floor(world: np.ndarray, base: float) -> np.ndarray:
    return np.abs(world[..., 1] - base) < FLOOR_BAND_M


def _residual(plane: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Height (m) of points (..., 3) above the plane y = a x + b z + c, (a, b, c)."""
    return world[..., 1] - (plane[0] * world[..., 0] + plane[1] * world[..., 2] + plane[2])


def _flight_plane(points: np.ndarray, base: float, sign: float) -> np.ndarray | None:
    """The sloped plane y = a x + b z + c (a, b, c) that most stair points off the floor
    lie near (RANSAC, slope between `SLOPE_RANGE`): the treads and risers of a straight
    flight; walls and railings are not sloped planes. None with too few inliers."""
    q = sign * (points[:, 1] - base)
    pts = points[q > FLOOR_BAND_M]
    if len(pts) < MIN_PLANE_POINTS:
        return None
    rng = np.random.default_rng(0)
    pts = pts[rng.permutation(len(pts))[:PLANE_SAMPLE]]
    design = np.column_stack([pts[:, 0], pts[:, 2], np.ones(len(pts))])
    best, best_n = None, MIN_PLANE_POINTS - 1
    for _ in range(PLANE_TRIALS):
        pick = rng.choice(len(pts), 3, replace=False)
        try:
            plane = np.linalg.solve(design[pick], pts[pick, 1])
        except np.linalg.LinAlgError:
            continue
        if not SLOPE_RANGE[0] <= np.hypot(plane[0], plane[1]) <= SLOPE_RANGE[1]:
            continue
        n = int((np.abs(_residual(plane, pts)) < PLANE_TOL_M).sum())
        if n > best_n:
            best, best_n = plane, n
    if best is None:
        return None
    inl = np.abs(_residual(best, pts)) < PLANE_TOL_M
    return np.linalg.lstsq(design[inl], pts[inl, 1], rcond=None)[0]


def _axis(plane: np.ndarray | None, sign: float) -> tuple[np.ndarray | None, float | None]:
    """Unit (x, z) of travel along the flight (uphill for up, downhill for down) and the
    rise per run, from the flight's plane."""
    if plane is None:
        return None, None
    g = np.asarray(plane[:2], float)
    slope = float(np.hypot(*g))
    return sign * g / slope, slope


@dataclass
class StairMove:
    """A VerticalMove's climb: the base heights (metres) before the approach and after
    the climb, the climb's actions and moves, and its outcome (see the module notes)."""

    direction: str
    start_floor: int
    start_y: float
    end_y: float = 0.0
    actions: int = 0
    moves: int = 0
    outcome: str = "not on stairs"
    outcomes: list[MoveOutcome] = field(default_factory=list, repr=False)

    @property
    def climbed(self) -> bool:
        return self.outcome == "climbed"

    def to_dict(self) -> dict:
        return {"direction": self.direction, "start_floor": self.start_floor,
                "start_height": round(self.start_y, 3), "end_height": round(self.end_y, 3),
                "actions": self.actions, "moves": self.moves,
                "outcome": self.outcome}  # fmt: skip

    def feedback(self, floor: int) -> str:
        """What the next decision's working memory says about it (now on `floor`)."""
        dy = self.end_y - self.start_y
        done = f"the base height changed by {dy:+.2f} m over {self.moves} stair moves"
        if self.climbed and floor != self.start_floor:
            return (f"the VerticalMove {self.direction} reached a new floor: floor "
                    f"{self.start_floor} -> {floor} ({done})")  # fmt: skip
        why = self.outcome if not self.climbed else "no floor change"
        return (f"the VerticalMove {self.direction} failed: {why} ({done}); the robot is "
                f"on floor {floor}")  # fmt: skip


Walk = Callable[[tuple[float, float, float], int], MoveOutcome]


def climb(walk: Walk, move: StairMove, at: np.ndarray, region: StairRegion | None,
          axis: np.ndarray, cfg: AgentConfig) -> StairMove:  # fmt: skip
    """Continue from the base point `at` (x, y, z) along `axis` (x, z) until off the
    flight, first lining up with it and entering it at the region's entry point when
    there is one; `walk(target, max_actions)` is the environment's move. Fills `move`."""
    sign = 1.0 if move.direction == "up" else -1.0
    pos, flat, rose = np.asarray(at, float), 0, False
    slope = region.slope if region is not None and region.slope else cfg.stair_slope
    plan = _line_up(region, axis, slope, pos[1])
    outcome = None
    while outcome is None:
        left = cfg.stair_max_actions - move.actions
        if left <= 0:
            outcome = "budget"
            break
        planned = bool(plan)
        step = cfg.stair_step_m
        target = plan.pop(0) if plan else pos + step * np.array([axis[0], sign * slope, axis[1]])
        out = walk(tuple(float(v) for v in target), min(left, cfg.stair_move_actions))
        move.outcomes.append(out)
        move.actions, move.moves = move.actions + out.actions, move.moves + 1
        new = out.path[-1].xyz if out.path else pos
        run, dy = float(np.hypot(*(new - pos)[[0, 2]])), float(new[1] - pos[1])
        if out.truncated:
            outcome = "budget"
        elif planned:  # lining up and entering: judged by the moves after them
            rose = rose or sign * dy > ON_FLIGHT_M
        elif sign * (new[1] - move.start_y) < -ON_FLIGHT_M:
            outcome = "wrong way"  # below the start for up, above it for down
        elif sign * dy < -ON_FLIGHT_M:
            pass  # a move back along the flight: the next one aims on from here
        elif abs(dy) > ON_FLIGHT_M:
            rose, flat = True, 0
            slope = float(np.clip(abs(dy) / max(run, 1e-3), 0.3, 1.2))
            axis = _follow(axis, new - pos, run)
        elif run < NO_PROGRESS_M:
            outcome = "blocked"
        else:
            flat += 1
            if sign * (new[1] - move.start_y) > CLIMB_M:
                outcome = "climbed"
            elif flat >= FLAT_MOVES:
                outcome = "no floor change" if rose else "not on stairs"
        pos = new
    move.end_y, move.outcome = float(pos[1]), outcome
    return move


def _line_up(region: StairRegion | None, axis: np.ndarray, slope: float,
             base: float) -> list[np.ndarray]:  # fmt: skip
    """Targets (x, y, z) before the stair moves: a floor point `LINE_UP_M` before the
    flight's edge on its axis through the entry point, then the entry point; none
    without an entry point."""
    entry = None if region is None else region.entry
    if entry is None:
        return []
    back = abs(entry[1] - base) / slope + LINE_UP_M
    start = entry - back * np.array([axis[0], 0.0, axis[1]])
    return [np.array([start[0], base, start[2]]), np.asarray(entry, float)]


def _follow(axis: np.ndarray, delta: np.ndarray, run: float) -> np.ndarray:
    """The axis turned halfway towards the horizontal motion `delta` (x, y, z), when that
    motion went roughly along it (within 60 degrees)."""
    motion = delta[[0, 2]] / max(run, 1e-6)
    if run < NO_PROGRESS_M or float(motion @ axis) < 0.5:
        return axis
    d = 0.5 * axis + 0.5 * motion
    return d / max(float(np.hypot(*d)), 1e-6)


def merged(outcomes: Sequence[MoveOutcome], reached: bool) -> MoveOutcome:
    """One move of several in a row: their paths, frames and actions joined."""
    return MoveOutcome(
        path=[p for o in outcomes for p in o.path],
        frames=[f for o in outcomes for f in o.frames],
        actions=sum(o.actions for o in outcomes),
        reached=reached,
        truncated=any(o.truncated for o in outcomes),
    )
