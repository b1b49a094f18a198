"""One floor level of the occupancy map: boolean layers over world-aligned x-z cells.

Cell (r, c) of the layers covers world x in [(c0 + c) * cell_m, (c0 + c + 1) * cell_m)
and z in [(r0 + r) * cell_m, (r0 + r + 1) * cell_m), where (r0, c0) = `origin`: rows
follow +z, columns +x, and cell edges lie on multiples of `cell_m` in the world, so
grids of the same cell size line up. The layers grow on demand.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

EIGHT = np.ones((3, 3), bool)  # 8-neighbourhood structuring element


class FloorGrid:
    """Free and obstacle cells of one floor level whose base height is `floor_y` metres."""

    def __init__(self, floor_y: float, cell_m: float):
        self.floor_y, self.cell_m = float(floor_y), float(cell_m)
        self.origin = (0, 0)  # world cell index (row along z, column along x) of cell (0, 0)
        self.free = np.zeros((0, 0), bool)
        self.obstacle = np.zeros((0, 0), bool)

    @property
    def shape(self) -> tuple[int, int]:
        return self.free.shape

    @property
    def explored(self) -> np.ndarray:
        """Cells seen free or occupied."""
        return self.free | self.obstacle

    # -- coordinates -------------------------------------------------------------------
    def cells(self, xz: np.ndarray) -> np.ndarray:
        """Cell indices (N, 2) as (row, column) of world points (N, 2) given as (x, z);
        they may fall outside the layers."""
        return np.floor(self.to_cells(xz)).astype(int)

    def to_cells(self, xz: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates (N, 2) as (row, column) of world points (N, 2) given
        as (x, z): cell (r, c) spans [r, r + 1) x [c, c + 1)."""
        return np.asarray(xz, float).reshape(-1, 2)[:, ::-1] / self.cell_m - self.origin

    def centers(self, cells: np.ndarray) -> np.ndarray:
        """World (x, z) of the centres of cells (N, 2) given as (row, column)."""
        rc = np.asarray(cells, float).reshape(-1, 2) + np.asarray(self.origin) + 0.5
        return rc[:, ::-1] * self.cell_m

    def inside(self, cells: np.ndarray) -> np.ndarray:
        """Whether each cell (N, 2) lies within the layers."""
        c = np.asarray(cells).reshape(-1, 2)
        return (c >= 0).all(axis=1) & (c[:, 0] < self.shape[0]) & (c[:, 1] < self.shape[1])

    # -- growth and painting -------------------------------------------------------------
    def cover(self, lo_xz: np.ndarray, hi_xz: np.ndarray) -> None:
        """Grow the layers so that they contain the world box [lo, hi] given as (x, z)."""
        lo = np.floor(np.asarray(lo_xz, float)[::-1] / self.cell_m).astype(int)
        hi = np.floor(np.asarray(hi_xz, float)[::-1] / self.cell_m).astype(int) + 1
        if not self.free.size:
            self.free = np.zeros(tuple(hi - lo), bool)
            self.obstacle = np.zeros_like(self.free)
        else:
            old_lo = np.asarray(self.origin)
            old_hi = old_lo + np.asarray(self.shape)
            lo, hi = np.minimum(lo, old_lo), np.maximum(hi, old_hi)
            pad = [(int(a), int(b)) for a, b in zip(old_lo - lo, hi - old_hi, strict=True)]
            if any(pad[0] + pad[1]):  # the layers kept when they already hold the box
                self.free, self.obstacle = np.pad(self.free, pad), np.pad(self.obstacle, pad)
        self.origin = (int(lo[0]), int(lo[1]))

    def paint(self, layer: np.ndarray, cells: np.ndarray) -> None:
        """Set `layer` at the cells (N, 2) that lie within the layers."""
        c = np.asarray(cells).reshape(-1, 2)
        c = np.compress(self.inside(c), c, axis=0)  # c[inside], faster on 2-D arrays
        layer[c[:, 0], c[:, 1]] = True

    def paint_mask(self, layer: np.ndarray, mask: np.ndarray, corner: tuple[int, int]) -> None:
        """Set `layer` at the cells of a mask (H, W) whose element [0, 0] is world cell
        `corner` (row, column), where they lie within the layers: `paint` of its cells."""
        r0, c0 = corner[0] - self.origin[0], corner[1] - self.origin[1]
        rows = slice(max(r0, 0), max(min(r0 + mask.shape[0], self.shape[0]), 0))
        cols = slice(max(c0, 0), max(min(c0 + mask.shape[1], self.shape[1]), 0))
        if rows.start < rows.stop and cols.start < cols.stop:
            layer[rows, cols] |= mask[
                rows.start - r0 : rows.stop - r0, cols.start - c0 : cols.stop - c0
            ]

    def disk(self, center_xz: np.ndarray, radius_m: float) -> np.ndarray:
        """Cells (N, 2) whose centres lie within `radius_m` of a world point (x, z)."""
        n = math.ceil(radius_m / self.cell_m) + 1
        rr, cc = np.mgrid[-n : n + 1, -n : n + 1]
        cells = self.cells(np.asarray(center_xz)) + np.stack([rr.ravel(), cc.ravel()], axis=1)
        near = np.linalg.norm(self.centers(cells) - np.asarray(center_xz), axis=1) <= radius_m
        return cells[near]

    # -- derived masks ---------------------------------------------------------------------
    def traversable(self, radius_m: float, at_xz: np.ndarray, gap_m: float = 0.0,
                    extra: np.ndarray | None = None,
                    off_unexplored: bool = False) -> np.ndarray:  # fmt: skip
        """Cells an agent cylinder of `radius_m` reaches from the world point `at_xz`.

        Free cells, with unexplored gaps up to 2 * `gap_m` wide between free cells
        filled (the shadows of thin obstacles), at least `radius_m` from every obstacle
        cell's edge (and from every unexplored cell's with `off_unexplored`); plus the
        `extra` cells (a mask of the layers' shape, e.g. a staircase, where nothing
        blocks); restricted to the 8-connected component of the cell of `at_xz` (or of
        the nearest open cell when that one is blocked).
        """
        gap = round(gap_m / self.cell_m)
        at = self.cells(np.asarray(at_xz))[0]
        if not off_unexplored:
            return _traversable(self.free, self.obstacle, extra, gap, radius_m, self.cell_m,
                                False, at)  # fmt: skip
        # Kept off unexplored cells, nothing outside the box of the free (and extra) cells
        # is open, and each cell's nearest blocked one lies within a ring around it: the
        # box and a ring wider than the gap filling are all that is computed.
        window = bbox(self.free if extra is None else self.free | extra, pad=2 * gap + 2)
        out = np.zeros(self.shape, bool)
        if window[0].start < window[0].stop:
            corner = np.array([window[0].start, window[1].start])
            out[window] = _traversable(self.free[window], self.obstacle[window],
                                       None if extra is None else extra[window], gap, radius_m,
                                       self.cell_m, True, at - corner)  # fmt: skip
        return out

    def clearance(self, blocked: np.ndarray) -> np.ndarray:
        """Metres from each cell centre to the nearest edge of a `blocked` cell (inf if none)."""
        return _clearance(blocked, self.cell_m)

    def line_is_clear(self, a_xz: np.ndarray, b_xz: np.ndarray) -> bool:
        """Whether every cell on the segment a-b (world x, z) is free and not an obstacle."""
        a, b = self.cells(np.asarray(a_xz))[0], self.cells(np.asarray(b_xz))[0]
        n = int(np.abs(b - a).max()) + 1
        line = np.round(np.linspace(a, b, n)).astype(int)
        if not self.inside(line).all():
            return False
        rows, cols = line[:, 0], line[:, 1]
        return bool((self.free[rows, cols] & ~self.obstacle[rows, cols]).all())


def _traversable(free: np.ndarray, obstacle: np.ndarray, extra: np.ndarray | None, gap: int,
                 radius_m: float, cell_m: float, off_unexplored: bool,
                 start: np.ndarray) -> np.ndarray:  # fmt: skip
    """`FloorGrid.traversable` on layers (`gap` cells of gap filling, `start` a cell)."""
    free = _closed(free, gap)
    blocked = obstacle | ~free if off_unexplored else obstacle
    if extra is not None:
        blocked = blocked & ~extra
    open_ = free & ~obstacle & (_clearance(blocked, cell_m) >= radius_m)
    if extra is not None:
        open_ |= extra
    cells = np.argwhere(open_)
    if cells.size == 0:
        return open_
    labels, _ = ndimage.label(open_, structure=EIGHT)
    nearest = cells[np.argmin(((cells - start) ** 2).sum(axis=1))]
    return labels == labels[nearest[0], nearest[1]]


def _clearance(blocked: np.ndarray, cell_m: float) -> np.ndarray:
    if not blocked.any():
        return np.full(blocked.shape, np.inf)
    return (ndimage.distance_transform_edt(~blocked) - 0.5) * cell_m


def _closed(mask: np.ndarray, radius: int) -> np.ndarray:
    """Morphological closing of `mask` by a disk of `radius` cells (the mask if 0)."""
    if radius <= 0:
        return mask
    rr, cc = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    disk = rr**2 + cc**2 <= radius**2
    return mask | ndimage.binary_closing(mask, structure=disk)


def bbox(mask: np.ndarray, pad: int) -> tuple[slice, slice]:
    """Slices of the bounding box of `mask`'s True cells grown by `pad` cells (clipped)."""
    rows, cols = np.nonzero(mask.any(axis=1))[0], np.nonzero(mask.any(axis=0))[0]
    if rows.size == 0:
        return slice(0, 0), slice(0, 0)
    h, w = mask.shape
    return (slice(max(rows[0] - pad, 0), min(rows[-1] + pad + 1, h)),
            slice(max(cols[0] - pad, 0), min(cols[-1] + pad + 1, w)))  # fmt: skip
