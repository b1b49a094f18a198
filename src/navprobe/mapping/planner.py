"""Clearance-weighted shortest paths over traversable cells (Dijkstra on the 8-grid).

A step between neighbouring cells costs its length times the mean of the two cells'
factors 1 + w * max(0, 1 - c / c0), where c is the cell's clearance (metres to the
nearest non-traversable cell centre) and w, c0 = `clearance_weight`,
`comfort_clearance_m`: paths keep off obstacles and unexplored space when that is
cheap. One search from the start serves every goal.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from navprobe.mapping.config import FssConfig
from navprobe.mapping.grid import FloorGrid, bbox

STEPS = ((0, 1), (1, 0), (1, 1), (1, -1))  # each undirected 8-neighbour pair once


class Planner:
    """Shortest paths from `start` (world x, y, z) over the `traversable` cells of `grid`,
    from the start's cell or, when that is not traversable, the nearest traversable one;
    paths are world points at the start's height y. `window` is the box (row and column
    slices) of the traversable cells grown by one cell, and `distance` the Euclidean
    distance transform of the traversable cells over it: each cell's distance, in cells,
    to the nearest non-traversable cell centre."""

    def __init__(self, grid: FloorGrid, traversable: np.ndarray, start: np.ndarray,
                 config: FssConfig):  # fmt: skip
        self.grid, self.y = grid, float(start[1])
        window = bbox(traversable, pad=1)
        mask = traversable[window]
        self.window = window
        self.distance = ndimage.distance_transform_edt(mask)
        offset = np.array([window[0].start, window[1].start])
        self._cells = np.argwhere(mask) + offset  # node -> grid cell
        self._index = np.full(grid.shape, -1)  # grid cell -> node
        self._index[self._cells[:, 0], self._cells[:, 1]] = np.arange(len(self._cells))
        self._dist = np.full(len(self._cells), np.inf)
        self._pred = np.full(len(self._cells), -9999)
        self._pred_list: list[int] | None = None
        node = self._nearest_node(np.asarray(start, float)[[0, 2]])
        if node >= 0:
            factor = _cost_factor(self.distance * grid.cell_m, config)
            graph = _graph(self._index[window], factor, grid.cell_m)
            self._dist, self._pred = dijkstra(graph, directed=False, indices=node,
                                              return_predecessors=True)  # fmt: skip
        reached = self._cells[np.isfinite(self._dist)]
        self._reached = grid.centers(reached)  # (x, z) of each reached cell, row-major
        self._reached_at = np.full(grid.shape, -1)  # grid cell -> index in `_reached`
        self._reached_at[reached[:, 0], reached[:, 1]] = np.arange(len(reached))

    @property
    def reachable(self) -> np.ndarray:
        """Mask (of the grid's shape) of the cells a path reaches."""
        out = np.zeros(self.grid.shape, bool)
        cells = self._cells[np.isfinite(self._dist)]
        out[cells[:, 0], cells[:, 1]] = True
        return out

    def snap(self, xz: np.ndarray, max_m: float) -> np.ndarray | None:
        """Centre (x, z) of the reachable cell nearest a world point (x, z) (the first in
        row-major order on a tie), or None when none lies within `max_m`. Only the cells
        of the square window that holds every cell centre within `max_m` are measured."""
        return self.snap_all(np.asarray(xz, float).reshape(1, 2), max_m)[0]

    def snap_all(self, xz: np.ndarray, max_m: float) -> list[np.ndarray | None]:
        """`snap` of each world point (N, 2) given as (x, z), at once."""
        xz = np.asarray(xz, float).reshape(-1, 2)
        if len(self._reached) == 0:
            return [None] * len(xz)
        r = math.ceil(max_m / self.grid.cell_m) + 1
        cells, steps, (h, w) = self.grid.cells(xz), np.arange(-r, r + 1), self.grid.shape
        rows = cells[:, 0, None, None] + steps[:, None]  # (N, window rows, 1)
        cols = cells[:, 1, None, None] + steps  # (N, 1, window columns)
        near = self._reached_at[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)]
        near[(rows < 0) | (rows >= h) | (cols < 0) | (cols >= w)] = -1
        near = near.reshape(len(xz), -1)  # each window's cells in row-major order
        d = np.linalg.norm(self._reached[near] - xz[:, None], axis=2)
        d[near < 0] = np.inf
        k = np.argmin(d, axis=1)
        return [self._reached[near[i, k[i]]] if d[i, k[i]] <= max_m else None
                for i in range(len(xz))]  # fmt: skip

    def path_to(self, goal: np.ndarray) -> np.ndarray | None:
        """World points (K, 3) from the start cell to the cell of `goal` (world x, y, z):
        cell centres at the start's height; None when the goal cell is not reachable."""
        return self.paths_to(np.asarray(goal, float).reshape(1, 3))[0]

    def paths_to(self, goals: np.ndarray) -> list[np.ndarray | None]:
        """`path_to` of each goal (N, 3), at once."""
        walks = [self._walk(node) for node in self._nodes(np.asarray(goals, float).reshape(-1, 3))]
        nodes = np.array([node for walk in walks if walk is not None for node in walk], int)
        xz = self.grid.centers(self._cells[nodes])
        points = np.column_stack([xz[:, 0], np.full(len(xz), self.y), xz[:, 1]])
        ends = np.cumsum([len(walk) for walk in walks if walk is not None])
        paths = iter(np.split(points, ends[:-1]))
        return [None if walk is None else next(paths) for walk in walks]

    def _walk(self, node: int) -> list[int] | None:
        """The nodes from the start to `node` along the predecessors, or None when `node`
        is -1 or not reached."""
        if node < 0 or not np.isfinite(self._dist[node]):
            return None
        if self._pred_list is None:  # Python ints: the walk reads one per step
            self._pred_list = self._pred.tolist()
        pred, nodes = self._pred_list, [node]
        while pred[nodes[-1]] >= 0:
            nodes.append(pred[nodes[-1]])
        return nodes[::-1]

    def _nearest_node(self, xz: np.ndarray) -> int:
        """The node of the cell of `xz`, or of the nearest traversable cell; -1 if none."""
        if len(self._cells) == 0:
            return -1
        d = ((self._cells - self.grid.cells(xz)[0]) ** 2).sum(axis=1)
        return int(np.argmin(d))

    def _nodes(self, xyz: np.ndarray) -> list[int]:
        """The node of the cell of each world point (N, 3); -1 where there is none."""
        cells = self.grid.cells(xyz[:, [0, 2]])
        inside = self.grid.inside(cells)
        nodes = np.full(len(cells), -1)
        nodes[inside] = self._index[cells[inside, 0], cells[inside, 1]]
        return nodes.tolist()


def _cost_factor(clearance: np.ndarray, config: FssConfig) -> np.ndarray:
    """Cost per metre of each cell of clearance (metres): 1 + w * max(0, 1 - clearance /
    comfort)."""
    shortfall = np.clip(1 - clearance / config.comfort_clearance_m, 0.0, None)
    return 1 + config.clearance_weight * shortfall


def _graph(index: np.ndarray, factor: np.ndarray, cell_m: float) -> coo_matrix:
    """Weighted graph of the 8-neighbour steps between indexed cells (index >= 0)."""
    h, w = index.shape
    rows, cols, weights = [], [], []
    for dr, dc in STEPS:
        a = (slice(0, h - dr), slice(max(-dc, 0), w - max(dc, 0)))
        b = (slice(dr, h), slice(max(dc, 0), w - max(-dc, 0)))
        both = (index[a] >= 0) & (index[b] >= 0)
        rows.append(index[a][both])
        cols.append(index[b][both])
        weights.append(np.hypot(dr, dc) * cell_m * (factor[a][both] + factor[b][both]) / 2)
    n = int(index.max()) + 1
    data = (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols)))
    return coo_matrix(data, shape=(n, n))
