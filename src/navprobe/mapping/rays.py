"""Free space by 2-D ray casting from a camera centre, vectorised over rays.

All rays of a view start at the same point, so the cells they sweep are, per azimuth
bin, those no farther than the longest ray of the bin: the union of the segments
camera -> target is rasterised at once without tracing each ray.

The views of a panorama share their camera centre: a `RaySweep` measures the cells
around it (distance and azimuth bin) once for all of them, and each view's swept cells
are those of its own box and bins, as `swept_cells` gives them one view at a time.
"""

from __future__ import annotations

import math

import numpy as np

NEAR = 1e-9  # relative margin, far above the few ulp between x*x + z*z and hypot(x, z)**2


def swept_cells(origin_xz: np.ndarray, targets_xz: np.ndarray, bin_rad: float,
                cell_m: float) -> np.ndarray:  # fmt: skip
    """World cell indices (N, 2) as (row along z, column along x) swept by the segments
    from `origin_xz` to each of `targets_xz` (M, 2), world metres.

    Rays are grouped in azimuth bins of `bin_rad` radians; a cell is swept when its
    centre lies within half a cell beyond the longest ray of its centre's bin.
    """
    d = np.asarray(targets_xz, float) - origin_xz
    if d.size == 0:
        return np.zeros((0, 2), int)
    n_bins = math.ceil(2 * math.pi / bin_rad)
    reach = _reach(d, bin_rad, n_bins)
    lo, hi = _box(origin_xz, float(reach.max()), cell_m)
    cols, rows = np.meshgrid(np.arange(lo[0], hi[0]), np.arange(lo[1], hi[1]))
    c = np.stack([cols.ravel(), rows.ravel()], axis=1)
    dc = (c + 0.5) * cell_m - origin_xz
    swept = (
        np.hypot(dc[:, 0], dc[:, 1])
        <= reach[_bin(dc[:, 0], dc[:, 1], bin_rad, n_bins)] + cell_m / 2
    )
    return c[swept][:, ::-1]


class RaySweep:
    """`swept_cells` for views sharing one camera centre and azimuth bin: the cells of the
    box around `origin_xz` holding every target within `radius_m` are measured once
    (distance and bin of their centres, the same numbers `swept_cells` computes), and
    `swept` selects each view's cells from them."""

    def __init__(self, origin_xz: np.ndarray, bin_rad: float, cell_m: float, radius_m: float):
        self.origin = np.asarray(origin_xz, float)
        self.bin_rad, self.cell_m, self.radius_m = bin_rad, cell_m, radius_m
        self.n_bins = math.ceil(2 * math.pi / bin_rad)
        self.lo, hi = _box(self.origin, radius_m, cell_m)  # world (column, row) of cell [0, 0]
        # the offsets of the cell centres, a row of x and a column of z broadcast (H, W)
        dx = ((np.arange(self.lo[0], hi[0]) + 0.5) * cell_m - self.origin[0])[None, :]
        dz = ((np.arange(self.lo[1], hi[1]) + 0.5) * cell_m - self.origin[1])[:, None]
        self._dist = np.hypot(dx, dz)
        self._bins = _bin(dx, dz, bin_rad, self.n_bins)

    def fits(self, origin_xz: np.ndarray, bin_rad: float) -> bool:
        """Whether the sweep is around this camera centre, with this azimuth bin."""
        return bin_rad == self.bin_rad and np.array_equal(np.asarray(origin_xz, float), self.origin)

    def swept(self, reach: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
        """A view's swept cells given its longest ray per bin (`reach_per_bin`, at most
        `radius_m`): a mask (H, W) and the world cell (row, column) of its element [0, 0]."""
        if reach.max() > self.radius_m:
            raise ValueError(
                f"a ray of {reach.max():.2f} m is beyond the sweep's {self.radius_m:.2f} m"
            )
        lo, hi = _box(self.origin, float(reach.max()), self.cell_m)
        rows = slice(lo[1] - self.lo[1], hi[1] - self.lo[1])
        cols = slice(lo[0] - self.lo[0], hi[0] - self.lo[0])
        mask = self._dist[rows, cols] <= reach[self._bins[rows, cols]] + self.cell_m / 2
        return mask, (int(lo[1]), int(lo[0]))


def reach_per_bin(origin_xz: np.ndarray, targets_xz: np.ndarray, bin_rad: float) -> np.ndarray:
    """The longest ray from `origin_xz` to `targets_xz` (M >= 1, 2) in each azimuth bin."""
    d = np.asarray(targets_xz, float) - origin_xz
    return _reach(d, bin_rad, math.ceil(2 * math.pi / bin_rad))


def _reach(d: np.ndarray, bin_rad: float, n_bins: int) -> np.ndarray:
    """Per bin, the greatest `np.hypot` of the offsets d (N, 2), 0 where none falls.

    `np.hypot` is slow; the squared lengths (within a few ulp of its square) pick, per
    bin, the offsets within 1e-9 of the longest, and only those are measured exactly
    (every offset whose squared length is not a number is measured too)."""
    dx, dz = d[:, 0], d[:, 1]
    bins = _bin(dx, dz, bin_rad, n_bins)
    r2 = dx * dx
    r2 += dz * dz
    longest = np.zeros(n_bins)
    np.maximum.at(longest, bins, r2)
    keep = ~(r2 < longest[bins] * (1.0 - NEAR))
    reach = np.zeros(n_bins)
    np.maximum.at(reach, bins[keep], np.hypot(dx[keep], dz[keep]))
    return reach


def _box(origin_xz: np.ndarray, radius: float, cell_m: float) -> tuple[np.ndarray, np.ndarray]:
    """World (column, row) cell indices [lo, hi) of the square of `radius` around a point."""
    lo = np.floor((origin_xz - radius) / cell_m).astype(int)
    hi = np.floor((origin_xz + radius) / cell_m).astype(int) + 1
    return lo, hi


def _bin(dx: np.ndarray, dz: np.ndarray, bin_rad: float, n_bins: int) -> np.ndarray:
    """Azimuth bin of the offsets (dx, dz), metres (arrays that broadcast together)."""
    a = np.arctan2(dz, dx)
    a += math.pi
    a /= bin_rad
    bins = a.astype(int)
    return np.minimum(bins, n_bins - 1, out=bins)
