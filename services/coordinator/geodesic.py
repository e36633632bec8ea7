"""Path distance from the robot over the inflated SLAM map: the nearest-frontier baseline's ranking.

Classic frontier exploration (Yamauchi 1997) drives to the nearest *accessible* frontier, nearest along
a path, not through walls. The coordinator ranks frontiers that way with ``frontiers.ranking:
nearest``: an 8-connected Dijkstra from the robot's cell over the SLAM grid's free cells that keep the
robot's clearance from every obstacle (the cells the inflated map leaves free), with diagonal moves only
past two such cells. A frontier's cost is the smallest distance within ``reach_m`` of its centroid (the
centroid of a curved cluster may lie in unknown space; the goal is moved within that radius to a safe
cell anyway). The field (about 0.1 s on a 400 x 400 grid) is recomputed only when the SLAM grid
changed or the robot moved more than ``REFRESH_M`` from where it was computed, so the ranking may lag
the robot by that much, and a tick that changes neither costs nothing.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from sage.common.geometry.grid import FREE, GridGeometry

from .grid import disk_cells

_MOVES = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
"""Half of the 8 neighbour moves (row step, column step, length in cells); edges are undirected."""
REFRESH_M = 0.25
"""The path-distance field is recomputed once the robot is this far from its source cell."""


def path_distance_field(traversable: np.ndarray, source: tuple[int, int], resolution_m: float) -> np.ndarray:
    """Shortest 8-connected path length (m) from ``source`` to every traversable cell; inf elsewhere.

    The source cell counts as traversable even when it is not (a robot touching the inflation zone).
    """
    h, w = traversable.shape
    free = traversable.copy()
    free[source] = True
    index = np.arange(h * w, dtype=np.int64).reshape(h, w)
    src, dst, length = [], [], []
    for dy, dx, step in _MOVES:
        a = free[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)]
        b = free[max(0, dy) : h - max(0, -dy), max(0, dx) : w - max(0, -dx)]
        ok = a & b
        if dy and dx:  # no corner cutting: both cells the diagonal passes must be free too
            ok &= free[max(0, dy) : h - max(0, -dy), max(0, -dx) : w - max(0, dx)]
            ok &= free[max(0, -dy) : h - max(0, dy), max(0, dx) : w - max(0, -dx)]
        ia = index[max(0, -dy) : h - max(0, dy), max(0, -dx) : w - max(0, dx)][ok]
        src.append(ia)
        dst.append(ia + dy * w + dx)
        length.append(np.full(ia.size, step * resolution_m))
    graph = sp.csr_matrix(
        (np.concatenate(length), (np.concatenate(src), np.concatenate(dst))), shape=(h * w, h * w)
    )
    dist = dijkstra(graph, directed=False, indices=int(index[source]))
    return np.asarray(dist).reshape(h, w)


class PathDistance:
    """The robot's path-distance field, cached until the SLAM grid changes or the robot moves on."""

    def __init__(self) -> None:
        self._version: int | None = None
        self._source: tuple[int, int] = (0, 0)
        self._field: np.ndarray | None = None

    def costs(
        self,
        occupancy: np.ndarray,
        occupancy_version: int,
        obstacle_distance_m: np.ndarray,
        geometry: GridGeometry,
        clearance_m: float,
        robot_xy: tuple[float, float],
        targets_xy: np.ndarray,
        reach_m: float,
    ) -> np.ndarray:
        """Path length (m) from the robot to within ``reach_m`` of each target; inf if unreachable.

        ``occupancy_version`` changes whenever ``occupancy`` does (the cache key).
        """
        n = targets_xy.shape[0]
        cell = geometry.to_cell(*robot_xy)
        if n == 0 or not geometry.contains(*cell):
            return np.full(n, np.inf)
        moved = max(abs(cell[0] - self._source[0]), abs(cell[1] - self._source[1])) * geometry.resolution_m
        if self._field is None or occupancy_version != self._version or moved > REFRESH_M:
            traversable = (occupancy == FREE) & (obstacle_distance_m > clearance_m)
            self._field = path_distance_field(traversable, cell, geometry.resolution_m)
            self._version, self._source = occupancy_version, cell
        rows, cols, valid, _ = disk_cells(geometry, targets_xy, reach_m)
        return np.where(valid, self._field[rows, cols], np.inf).min(axis=1)
