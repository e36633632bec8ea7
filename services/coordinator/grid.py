"""Grid helpers of the coordinator's maps (docs/architecture.md, "Grids"): boxes, remapping, disks, sight.

All maps (exploration, value, confidence, relevance) live on the SLAM occupancy grid: same
:class:`~sage.common.geometry.grid.GridGeometry`, indexed ``[row, col] = [iy, ix]``. When the SLAM
grid grows or moves, the maps are shifted into the new geometry (:func:`remap`) instead of being
thrown away.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry

Box = tuple[int, int, int, int]
"""A rectangle of cells: (row_min, row_max, col_min, col_max), inclusive."""


def union_boxes(a: Box | None, b: Box | None) -> Box | None:
    """The smallest box holding both (None is the empty box)."""
    if a is None:
        return b
    if b is None:
        return a
    return (min(a[0], b[0]), max(a[1], b[1]), min(a[2], b[2]), max(a[3], b[3]))


def pad_box(box: Box, cells: int, geometry: GridGeometry) -> Box:
    """A box grown by ``cells`` on every side, clipped to the grid."""
    return (
        max(0, box[0] - cells),
        min(geometry.rows - 1, box[1] + cells),
        max(0, box[2] - cells),
        min(geometry.cols - 1, box[3] + cells),
    )


def mask_box(mask: np.ndarray) -> Box | None:
    """The bounding box of the True cells of a 2D mask, or None when there are none."""
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return (int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1]))


def validate_occupancy(grid: np.ndarray) -> None:
    """Raise ValueError unless ``grid`` is a 2D int8 array of -1, 0 and 100."""
    if not isinstance(grid, np.ndarray):
        raise ValueError(f"occupancy grid must be a numpy array, got {type(grid).__name__}")
    if grid.ndim != 2 or grid.dtype != np.int8:
        raise ValueError(f"occupancy grid must be a 2D int8 array, got dtype {grid.dtype} shape {grid.shape}")
    bad = (grid != UNKNOWN) & (grid != FREE) & (grid != OCCUPIED)  # three comparisons: ~10x a bincount
    if bad.any():
        found = np.unique(grid[bad])
        raise ValueError(f"occupancy grid values must be -1, 0 or 100, found {found.tolist()[:5]}")


def remap(array: np.ndarray, old: GridGeometry, new: GridGeometry, fill: float | bool | int) -> np.ndarray:
    """Carry a map (last two axes = grid) into a new grid geometry, filling cells that were outside.

    Falls back to an all-``fill`` map when the geometries do not share cell boundaries.
    """
    out = np.full((*array.shape[:-2], new.rows, new.cols), fill, dtype=array.dtype)
    shift = old.cell_shift_to(new)
    if shift is None:
        return out
    dr, dc = shift
    r0, r1 = max(0, -dr), min(old.rows, new.rows - dr)
    c0, c1 = max(0, -dc), min(old.cols, new.cols - dc)
    if r0 < r1 and c0 < c1:
        out[..., r0 + dr : r1 + dr, c0 + dc : c1 + dc] = array[..., r0:r1, c0:c1]
    return out


@lru_cache(maxsize=32)
def disk_offsets(radius_m: float, resolution_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row offsets, col offsets, distances in m) of all cells whose centre lies within a radius."""
    n = math.ceil(radius_m / resolution_m)
    dr, dc = np.mgrid[-n : n + 1, -n : n + 1]
    dist = np.hypot(dr, dc) * resolution_m
    keep = dist <= radius_m + 1e-9
    out = (dr[keep].astype(np.int64), dc[keep].astype(np.int64), dist[keep])
    for a in out:
        a.setflags(write=False)
    return out


_NEAR_EDGE = 1e-12
"""Relative margin within which ``sqrt(x^2 + y^2)`` (a few ulp from ``hypot``) cannot decide a comparison."""


@lru_cache(maxsize=32)
def _disk_ring(radius_m: float, resolution_m: float) -> tuple[np.ndarray, np.ndarray]:
    """For the offsets of ``disk_offsets(radius_m + resolution_m)``: which are within ``radius_m`` of
    any point of the centre cell (the centre cell itself included), and the indices of those that are
    within it for some points only (the ring where a point's place in its cell decides).

    A point lies at most half a cell diagonal from its cell's centre, so an offset whose centre is
    nearer than ``radius_m`` by more than that is always inside, and one farther by more is never.
    """
    dr, dc, dist = disk_offsets(radius_m + resolution_m, resolution_m)
    half_diagonal = math.sqrt(0.5) * resolution_m * (1.0 + 1e-6)
    sure = (dist + half_diagonal < radius_m) | ((dr == 0) & (dc == 0))
    ring = np.flatnonzero(~sure & (dist - half_diagonal <= radius_m + 1e-9))
    sure.setflags(write=False)
    ring.setflags(write=False)
    return sure, ring


def disk_cells(
    geometry: GridGeometry, xy_m: np.ndarray, radius_m: float, distances: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Cells within ``radius_m`` of each of N points: (rows, cols, valid mask, distance), each (N, M).

    Distances are measured from the points themselves, not from their cells' centres; the cell containing
    a point always counts, however small the radius. Rows and cols of cells outside the grid are
    clipped, so they are safe to index with; the mask says which to use. Without ``distances`` the
    fourth array is empty: the mask is the same, decided for the ring of cells that a point's place in
    its cell can move in or out (:func:`_disk_ring`) only, with a square root (several times faster than
    ``hypot``) and with ``hypot`` only for the cells too close to the edge for the square root to tell.
    """
    res = geometry.resolution_m
    dr, dc, _ = disk_offsets(radius_m + res, res)
    fx = (xy_m[:, 0] - geometry.origin_x_m) / res
    fy = (xy_m[:, 1] - geometry.origin_y_m) / res
    cols0, rows0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    edge = radius_m + 1e-9
    if distances:
        # Offsets from each point to the centres of the disk's cells, in cells.
        ox = (cols0 + 0.5 - fx)[:, None] + dc[None, :]
        oy = (rows0 + 0.5 - fy)[:, None] + dr[None, :]
        dist = np.hypot(ox, oy) * res
        valid = (dist <= edge) | ((dr == 0) & (dc == 0))[None, :]
    else:
        dist = np.zeros((0, 0))
        sure, ring = _disk_ring(radius_m, res)
        ox = (cols0 + 0.5 - fx)[:, None] + dc[ring][None, :]
        oy = (rows0 + 0.5 - fy)[:, None] + dr[ring][None, :]
        approx = np.sqrt(ox * ox + oy * oy) * res
        in_ring = approx <= edge
        unsure = np.abs(approx - edge) <= _NEAR_EDGE * edge
        if unsure.any():
            in_ring[unsure] = np.hypot(ox[unsure], oy[unsure]) * res <= edge
        valid = np.empty((xy_m.shape[0], dr.size), dtype=bool)
        valid[:] = sure
        valid[:, ring] = in_ring
    rows = rows0[:, None] + dr[None, :]
    cols = cols0[:, None] + dc[None, :]
    margin = int(dr.max(initial=0))  # the disk is symmetric: its largest |offset|
    if rows0.size and not (
        rows0.min() >= margin
        and rows0.max() < geometry.rows - margin
        and cols0.min() >= margin
        and cols0.max() < geometry.cols - margin
    ):
        valid &= (rows >= 0) & (rows < geometry.rows) & (cols >= 0) & (cols < geometry.cols)
        np.clip(rows, 0, geometry.rows - 1, out=rows)
        np.clip(cols, 0, geometry.cols - 1, out=cols)
    return rows, cols, valid, dist


def segment_clear(
    occupancy: np.ndarray,
    geometry: GridGeometry,
    start_xy: np.ndarray,
    end_xy: np.ndarray,
    ignore_end_m: float = 0.0,
) -> np.ndarray:
    """Line of sight for N segments: True where no occupied cell lies on the segment.

    Samples every half cell; the last ``ignore_end_m`` before each end point is not checked (the end
    point may be an object whose own footprint is occupied). Cells outside the grid do not block.
    """
    start_xy = np.atleast_2d(start_xy).astype(np.float64)
    end_xy = np.atleast_2d(end_xy).astype(np.float64)
    delta = end_xy - start_xy
    length = np.hypot(delta[:, 0], delta[:, 1])
    step = 0.5 * geometry.resolution_m
    n = max(1, math.ceil(float(length.max(initial=0.0)) / step))
    t = np.arange(n + 1, dtype=np.float64) / n
    pts = start_xy[:, None, :] + t[None, :, None] * delta[:, None, :]
    checked = (t[None, :] * length[:, None]) <= (length[:, None] - ignore_end_m)
    rows, cols = geometry.to_cells(pts.reshape(-1, 2))
    inside = (rows >= 0) & (rows < geometry.rows) & (cols >= 0) & (cols < geometry.cols)
    blocked = np.zeros(rows.shape, dtype=bool)
    blocked[inside] = occupancy[rows[inside], cols[inside]] == OCCUPIED
    blocked = blocked.reshape(pts.shape[:2]) & checked
    return ~blocked.any(axis=1)
