"""Navigable grids and shortest paths on them (8-connected, vectorised through scipy).

The generator (is every object reachable?), the ground truth (geodesic distances for SPL) and the
planner (paths on the SLAM map) all ask the same two questions of a 2D grid: how far is each cell from
an obstacle, and what is the cheapest 8-connected path between cells. This module answers both once.

Moves: the 8 neighbours with lengths 1 and sqrt(2) cells; a diagonal move is allowed only when both
cells it cuts past are traversable, so no path squeezes between two obstacles touching at a corner.
A move costs its length times the mean of the two cells' costs per metre.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import scipy.sparse as sp
from scipy import ndimage
from scipy.sparse.csgraph import dijkstra

NEIGHBOURS_8 = ((0, 1), (1, 0), (1, 1), (1, -1), (0, -1), (-1, 0), (-1, -1), (-1, 1))
CONNECTIVITY_8 = np.ones((3, 3), dtype=bool)


def clearance_m(obstacles: np.ndarray, resolution_m: float) -> np.ndarray:
    """Distance (m) from each cell centre to the nearest obstacle cell's edge; +inf with no obstacle.

    The Euclidean distance transform measures centre to centre; half a cell less is the distance to
    the obstacle cell's near edge along the axes, which is what a disc of the base's radius must clear.
    """
    if not obstacles.any():
        return np.full(obstacles.shape, np.inf, dtype=np.float32)
    dist = ndimage.distance_transform_edt(~obstacles).astype(np.float32) * np.float32(resolution_m)
    return np.maximum(dist - np.float32(resolution_m / 2.0), 0.0).astype(np.float32)


def navigable_mask(
    obstacles: np.ndarray, inside: np.ndarray, radius_m: float, resolution_m: float
) -> np.ndarray:
    """Cells inside the building where a disc of ``radius_m`` centred on the cell clears every obstacle."""
    return inside & (clearance_m(obstacles, resolution_m) >= radius_m) & ~obstacles


def near_mask(mask: np.ndarray, distance_m: float, resolution_m: float) -> np.ndarray:
    """Cells whose centre lies within ``distance_m`` of the centre of some cell of ``mask``."""
    if not mask.any():
        return np.zeros(mask.shape, dtype=bool)
    return ndimage.distance_transform_edt(~mask) * resolution_m <= distance_m + 1e-9


def components(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected component labels (0 outside the mask) and how many there are."""
    labels, count = ndimage.label(mask, structure=CONNECTIVITY_8)
    return labels, int(count)


class GridGraph:
    """The 8-connected move graph of an HxW grid, built once per shape; costs change per query.

    The sparse structure (which cell connects to which) depends only on the shape, so it is kept and
    only the edge weights are refilled from a cost map: a query costs one vectorised weight fill and
    one scipy Dijkstra run.
    """

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        h, w = shape
        idx = np.arange(h * w, dtype=np.int64).reshape(h, w)
        src, dst, length, side_a, side_b = [], [], [], [], []
        for dy, dx in NEIGHBOURS_8:
            rows = slice(max(0, -dy), h - max(0, dy))
            cols = slice(max(0, -dx), w - max(0, dx))
            a = idx[rows, cols]
            src.append(a.ravel())
            dst.append((a + dy * w + dx).ravel())
            length.append(np.full(a.size, math.hypot(dy, dx)))
            # cells a diagonal move cuts past (for straight moves both are the target itself)
            side_a.append((a + dy * w).ravel())
            side_b.append((a + dx).ravel())
        self._src = np.concatenate(src)
        self._dst = np.concatenate(dst)
        self._length = np.concatenate(length)
        self._side_a = np.concatenate(side_a)
        self._side_b = np.concatenate(side_b)
        order = sp.csr_matrix(
            (np.arange(1, self._src.size + 1, dtype=np.float64), (self._src, self._dst)), shape=(h * w, h * w)
        )
        self._perm = (order.data - 1).astype(np.int64)
        self._matrix = order

    def shortest(
        self, cost_per_m: np.ndarray, sources: np.ndarray, resolution_m: float, predecessors: bool = False
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Cheapest path cost (m times cost) from the nearest source to every cell, HxW float64.

        ``cost_per_m`` is HxW, ``inf`` where a cell cannot be entered; ``sources`` are flat cell
        indices. With ``predecessors`` (one source only) also the flat index of each cell's previous
        cell on its path (-9999 where there is none).
        """
        if cost_per_m.shape != self.shape:
            raise ValueError(f"cost map has shape {cost_per_m.shape}, the graph was built for {self.shape}")
        sources = np.asarray(sources, dtype=np.int64).ravel()
        if sources.size == 0:
            return np.full(self.shape, np.inf), None
        if predecessors and sources.size != 1:
            raise ValueError("predecessors need exactly one source")
        cost = cost_per_m.ravel().astype(np.float64)
        weight = self._length * resolution_m * 0.5 * (cost[self._src] + cost[self._dst])
        blocked_corner = ~np.isfinite(cost[self._side_a]) | ~np.isfinite(cost[self._side_b])
        weight[blocked_corner | ~np.isfinite(weight)] = np.inf
        graph = self._matrix.copy()
        graph.data = weight[self._perm]
        if predecessors:
            dist, pred = dijkstra(graph, directed=True, indices=int(sources[0]), return_predecessors=True)
            return dist.reshape(self.shape), pred
        dist = dijkstra(graph, directed=True, indices=sources, min_only=True)
        return np.asarray(dist).reshape(self.shape), None


@lru_cache(maxsize=8)
def grid_graph(shape: tuple[int, int]) -> GridGraph:
    """A shared :class:`GridGraph` per grid shape."""
    return GridGraph(shape)


def trace_path(pred: np.ndarray, goal: int, start: int) -> list[int]:
    """Flat cell indices from ``start`` to ``goal`` by following Dijkstra predecessors."""
    path = [goal]
    while path[-1] != start:
        prev = int(pred[path[-1]])
        if prev < 0:
            raise ValueError(f"cell {goal} is not reachable from cell {start}")
        path.append(prev)
    path.reverse()
    return path
