"""Geodesic paths on the simulator's ground-truth grid: the oracle's goal and SPL's shortest path.

:class:`~sage.services.sim.ground_truth.GroundTruth` gives distance fields (Dijkstra, 8-connected, on
the navigable cells). From the field of a target set, the shortest path from a start is found by
stepping to the neighbour that minimises field value plus step length, which follows a shortest path
of the same graph down to a target cell.

An 8-connected path is longer than the straight line it stands for, by up to 8.2 % (a 22.5 degree
heading: 1 + (sqrt 2 - 1) tan 22.5 against sec 22.5), so SPL's ``l`` is the **any-angle** length
(:func:`any_angle_path`): the grid path pulled taut by line-of-sight checks on the navigable cells,
then ended at the target cell nearest (in a straight, clear line) to any of its vertices. It is a real
path on the free grid, so it is never shorter than the true geodesic; it is longer where the taut path
bends round a corner between grid cell centres (under a cell per corner) or where the grid path's
homotopy class is not the any-angle one (rare: the two metrics differ by at most 8 %).
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import GridGeometry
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


SAMPLES_PER_CELL = 4
"""Line-of-sight checks sample a segment every quarter cell."""

_TARGET_BATCH = 256


def segments_clear(
    navigable: np.ndarray, grid: GridGeometry, a_xy: np.ndarray, b_xy: np.ndarray
) -> np.ndarray:
    """Whether each straight segment from ``a_xy`` (2,) to ``b_xy`` (N, 2) stays on navigable cells.

    Sampled every ``1 / SAMPLES_PER_CELL`` of a cell, endpoints included; cells off the grid block.
    """
    b = np.asarray(b_xy, dtype=np.float64).reshape(-1, 2)
    a = np.asarray(a_xy, dtype=np.float64).reshape(2)
    if b.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    delta = b - a
    longest = float(np.hypot(delta[:, 0], delta[:, 1]).max())
    n = max(2, math.ceil(longest * SAMPLES_PER_CELL / grid.resolution_m) + 1)
    t = np.linspace(0.0, 1.0, n)
    points = a + t[None, :, None] * delta[:, None, :]
    rows, cols = grid.to_cells(points)
    inside = (rows >= 0) & (rows < grid.rows) & (cols >= 0) & (cols < grid.cols)
    free = np.zeros(points.shape[:2], dtype=bool)
    free[inside] = navigable[rows[inside], cols[inside]]
    return np.asarray(free.all(axis=1))


_MAX_RELAX_PASSES = 20


def pull_taut(navigable: np.ndarray, grid: GridGeometry, points: np.ndarray) -> np.ndarray:
    """String pulling of the polyline ``points``, then relaxation of its vertices.

    Pulling: from each kept vertex, jump to the farthest later point in clear line of sight. Greedy
    jumps can overshoot a corner (the farthest visible point lies well past it), so each kept vertex is
    then moved, pass after pass, to the point between its neighbours that shortens the path most while
    both of its segments stay clear, and dropped when its neighbours see each other. Every segment is
    clear, so the result is a path on the free grid, never longer than ``points``.
    """
    kept = [0]
    i = 0
    while i < len(points) - 1:
        clear = segments_clear(navigable, grid, points[i], points[i + 1 :])
        i = i + 1 + (int(np.flatnonzero(clear).max()) if clear.any() else 0)
        kept.append(i)
    for _ in range(_MAX_RELAX_PASSES):
        changed = False
        j = 1
        while j < len(kept) - 1:
            prev, nxt = points[kept[j - 1]], points[kept[j + 1]]
            if segments_clear(navigable, grid, prev, nxt[None])[0]:
                del kept[j]
                changed = True
                continue
            span = np.arange(kept[j - 1] + 1, kept[j + 1])
            cand = points[span]
            ok = segments_clear(navigable, grid, prev, cand) & segments_clear(navigable, grid, nxt, cand)
            cost = np.hypot(*(cand - prev).T) + np.hypot(*(cand - nxt).T)
            best = int(span[np.argmin(np.where(ok, cost, np.inf))])
            if ok.any() and best != kept[j]:
                current = np.hypot(*(points[kept[j]] - prev)) + np.hypot(*(points[kept[j]] - nxt))
                if cost[best - span[0]] < current - 1e-12:
                    kept[j] = best
                    changed = True
            j += 1
        if not changed:
            break
    return points[kept]


def _nearest_visible(
    navigable: np.ndarray, grid: GridGeometry, origin: np.ndarray, targets: np.ndarray, below_m: float
) -> tuple[float, np.ndarray | None]:
    """The target point nearest ``origin`` in a clear straight line, if nearer than ``below_m``."""
    d = np.hypot(targets[:, 0] - origin[0], targets[:, 1] - origin[1])
    order = np.argsort(d, kind="stable")
    order = order[d[order] < below_m]
    for k in range(0, order.size, _TARGET_BATCH):
        batch = order[k : k + _TARGET_BATCH]
        clear = segments_clear(navigable, grid, origin, targets[batch])
        if clear.any():
            j = int(batch[int(np.argmax(clear))])
            return float(d[j]), targets[j]
    return math.inf, None


def polyline_length(points: np.ndarray) -> float:
    return float(np.hypot(*np.diff(points, axis=0).T).sum()) if len(points) > 1 else 0.0


def any_angle_path(
    gt: GroundTruth, target_mask: np.ndarray, start_xy: tuple[float, float]
) -> tuple[list[tuple[float, float]], float]:
    """The any-angle shortest path to the target cells (module docstring) and its length in metres.

    Starts at ``start_xy`` itself (a start off the navigable grid hops to the nearest navigable cell
    within the snap distance first, as :meth:`GroundTruth.geodesic_distance` does); ``([], inf)`` when
    no target is reachable.
    """
    grid, navigable = gt.grid, gt.navigable
    iy, ix = grid.to_cell(*start_xy)
    if grid.contains(iy, ix) and navigable[iy, ix] and target_mask[iy, ix]:
        return [(float(start_xy[0]), float(start_xy[1]))], 0.0
    cells = shortest_path_xy(gt, target_mask, start_xy)
    if not cells:
        return [], math.inf
    points = np.vstack([np.asarray(start_xy, dtype=np.float64)[None], np.asarray(cells)])
    taut = pull_taut(navigable, grid, points)
    best_len, best = polyline_length(taut), taut
    rows, cols = np.nonzero(target_mask & navigable)
    targets = np.column_stack(grid.cell_centers(rows, cols))
    prefix = 0.0
    for i, vertex in enumerate(taut):
        if i:
            prefix += float(np.hypot(*(vertex - taut[i - 1])))
        if prefix >= best_len:
            break
        d, point = _nearest_visible(navigable, grid, vertex, targets, best_len - prefix)
        if point is not None:
            best_len, best = prefix + d, np.vstack([taut[: i + 1], point[None]])
    return [(float(x), float(y)) for x, y in best], best_len
