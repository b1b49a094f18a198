"""VerticalMove over stairs, from the agent's own pose, depth and detections.

Stair region: the pixels of the stairs detections' boxes in the planning views with a
valid depth, back-projected, on the flight's side of the base height (up: from the
floor to `MAX_RISE_M` above it; down: the floor and below it), painted on the base's
level of the occupancy map and closed over small gaps. The box's bottom rows reach the
floor at the foot of an up flight (or at the top edge of a down one), so the region
joins the floor the agent stands on. FSS treats it as traversable (`extra_traversable`)
so that the VerticalMove's candidates lie on and beyond the stairs.

Climb: after the approach, short moves (`stair_step_m`) along the flight's axis, each
aimed at the height the flight's slope predicts (so a navmesh snaps the target onto
the stair surface, not onto the floor under it), until a move leaves the base height
unchanged. The axis is first estimated from the stair points (from their nearer half
to their farther half along the climb) and then follows the agent's own motion; the
slope starts at `stair_slope` and follows the rise per run measured on the flight.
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


@dataclass(frozen=True)
class StairRegion:
    """The detected stairs on the map: `mask` of the level at base height `floor_y`
    (metres), the `axis` (x, z) unit vector of travel along the flight (None when too
    few points), and the number of stair `points` it was built from."""

    mask: np.ndarray
    floor_y: float
    axis: np.ndarray | None
    points: int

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
    mask, pts = None, []
    for det in (d for d in detections if d.category == STAIRS):
        view = views[det.view]
        pixels, world = _stair_pixels(view, det.box, base, sign)
        if not pixels.any():
            continue
        cells = occupancy.pixel_mask(view, pixels, at_y=base)
        mask = cells if mask is None else mask | cells
        pts.append(world)
    if mask is None:
        return None
    mask = ndimage.binary_closing(mask, np.ones((3, 3)), CLOSE_CELLS) | mask
    points = np.vstack(pts)
    return StairRegion(mask, base, _axis(points, base, sign), len(points))


def _stair_pixels(view: View, box, base: float, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixel mask (H, W) of a box's pixels with valid depth on the flight's side of the
    base height, and their world points (N, 3)."""
    x0, y0, x1, y1 = (round(v) for v in box)
    inside = np.zeros(view.depth.shape, bool)
    inside[max(y0, 0) : y1, max(x0, 0) : x1] = True
    valid = (view.depth > view.min_depth) & (view.depth < view.max_depth)
    world = backproject(view.depth, view.intrinsics, view.cam_to_world)
    q = sign * (world[..., 1] - base)  # height along the climb
    keep = inside & valid & (q >= -FLOOR_BAND_M) & (q <= MAX_RISE_M)
    return keep, world[keep]


def _axis(points: np.ndarray, base: float, sign: float) -> np.ndarray | None:
    """Unit (x, z) from the nearer to the farther half (along the climb) of the stair
    points off the floor; None with fewer than 20 of them."""
    q = sign * (points[:, 1] - base)
    off = points[q > FLOOR_BAND_M]
    if len(off) < 20:
        return None
    qo = sign * (off[:, 1] - base)
    mid = np.median(qo)
    d = off[qo > mid][:, [0, 2]].mean(axis=0) - off[qo <= mid][:, [0, 2]].mean(axis=0)
    n = float(np.hypot(*d))
    return d / n if n > 1e-6 else None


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


def climb(walk: Walk, move: StairMove, at: np.ndarray, axis: np.ndarray,
          cfg: AgentConfig) -> StairMove:  # fmt: skip
    """Continue from the base point `at` (x, y, z) along `axis` (x, z) until off the
    flight; `walk(target, max_actions)` is the environment's move. Fills `move`."""
    sign = 1.0 if move.direction == "up" else -1.0
    pos, slope, flat, rose = np.asarray(at, float), cfg.stair_slope, 0, False
    outcome = None
    while outcome is None:
        left = cfg.stair_max_actions - move.actions
        if left <= 0:
            outcome = "budget"
            break
        step = cfg.stair_step_m
        target = pos + step * np.array([axis[0], sign * slope, axis[1]])
        out = walk(tuple(float(v) for v in target), min(left, cfg.stair_move_actions))
        move.outcomes.append(out)
        move.actions, move.moves = move.actions + out.actions, move.moves + 1
        new = out.path[-1].xyz if out.path else pos
        run, dy = float(np.hypot(*(new - pos)[[0, 2]])), float(new[1] - pos[1])
        if out.truncated:
            outcome = "budget"
        elif abs(dy) > ON_FLIGHT_M and sign * dy < 0:
            outcome = "wrong way"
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


def _follow(axis: np.ndarray, delta: np.ndarray, run: float) -> np.ndarray:
    """The axis turned halfway towards the horizontal motion `delta` (x, y, z)."""
    if run < NO_PROGRESS_M:
        return axis
    d = 0.5 * axis + 0.5 * delta[[0, 2]] / run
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
