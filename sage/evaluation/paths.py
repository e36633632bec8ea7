"""Geodesic paths on the simulator's ground-truth grid: the oracle's goal and the reports' shortest paths.

:class:`~sage.services.sim.ground_truth.GroundTruth` gives distance fields (Dijkstra, 8-connected, on
the navigable cells). From the field of a target set, the shortest path from a start is found by
stepping to the neighbour that minimises field value plus step length, which follows a shortest path
of the same graph down to a target cell.
"""

from __future__ import annotations

import math

import numpy as np

from sage.services.sim.ground_truth import GroundTruth

_NEIGHBOURS = [(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dy, dx) != (0, 0)]


def snap_to_navigable(
    gt: GroundTruth, xy: tuple[float, float], snap_m: float = 0.3
) -> tuple[int, int] | None:
    """The navigable cell holding ``xy``, else the nearest one within ``snap_m``; None if there is none."""
    grid = gt.grid
    iy, ix = grid.to_cell(*xy)
    if grid.contains(iy, ix) and gt.navigable[iy, ix]:
        return iy, ix
    r = math.ceil(snap_m / grid.resolution_m)
    best: tuple[float, tuple[int, int]] | None = None
    for jy in range(max(0, iy - r), min(grid.rows, iy + r + 1)):
        for jx in range(max(0, ix - r), min(grid.cols, ix + r + 1)):
            if gt.navigable[jy, jx]:
                cx, cy = grid.cell_center(jy, jx)
                d = math.hypot(cx - xy[0], cy - xy[1])
                if d <= snap_m and (best is None or d < best[0]):
                    best = (d, (jy, jx))
    return None if best is None else best[1]


def shortest_path_xy(
    gt: GroundTruth, target_mask: np.ndarray, start_xy: tuple[float, float]
) -> list[tuple[float, float]]:
    """Cell centres of a shortest navigable path from ``start_xy`` to the nearest target cell.

    Empty when the start has no navigable cell near it or no target is reachable from there.
    """
    start = snap_to_navigable(gt, start_xy)
    if start is None:
        return []
    field = gt.distance_field(target_mask)
    if not math.isfinite(float(field[start])):
        return []
    res = gt.grid.resolution_m
    path = [start]
    cell = start
    height, width = field.shape
    while field[cell] > 1e-9:
        best = None
        for dy, dx in _NEIGHBOURS:
            ny, nx = cell[0] + dy, cell[1] + dx
            if not (0 <= ny < height and 0 <= nx < width) or not np.isfinite(field[ny, nx]):
                continue
            value = float(field[ny, nx]) + res * math.hypot(dy, dx)
            if best is None or value < best[0]:
                best = (value, (ny, nx))
        if best is None or field[best[1]] >= field[cell]:
            break
        cell = best[1]
        path.append(cell)
    return [gt.grid.cell_center(iy, ix) for iy, ix in path]
