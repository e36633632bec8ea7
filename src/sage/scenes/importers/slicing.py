"""From triangles to an occupancy grid in the robot's height band, and from cells to wall boxes.

The scene format's structure is straight wall boxes from the floor up, so imported structure of any
shape (mesh walls, door frames, pillars, stairs) and a ROS map's occupied cells both end up as boxes:

1. :func:`band_occupancy` marks the grid cells where a surface has material between two heights
   (by default 0.05 m, above floor tiles and thresholds, to 1.0 m, the base's body height). Each
   triangle is sampled on a barycentric lattice no coarser than half a cell, so vertical faces
   (whose footprint is a line) are found as surely as horizontal ones.
2. :func:`fill_cavities` fills the insides of solids, which surfaces only outline.
3. :func:`merge_cells` joins runs of occupied cells in a row, then stacks equal runs of consecutive
   rows into rectangles, keeping each rectangle's short side within the scene's wall thickness limit.
4. :func:`rectangle_walls` turns rectangles into :class:`~sage.common.scene.Wall` records.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence

import numpy as np
from scipy import ndimage

from sage.common.geometry.grid import GridGeometry
from sage.common.scene import Wall
from sage.scenes.importers.surfaces import Surface

SAMPLE_CHUNK = 1_000_000
"""Most lattice points generated at once (keeps memory flat for very large triangles)."""

INSET_M = 1e-3
"""Samples lie this far inside each face (see :func:`_inset`): faces on cell boundaries are common in
worlds built on a metric lattice, and a millimetre also absorbs rotations like ``1.5708`` for pi/2."""

CellRect = tuple[int, int, int, int]
"""Half-open cell rectangle ``(row0, row1, col0, col1)``."""


def band_occupancy(
    grid: GridGeometry,
    surfaces: Sequence[Surface],
    z_lo_m: float,
    z_hi_m: float,
    spacing_m: float | None = None,
) -> np.ndarray:
    """HxW bool mask of cells holding surface material between ``z_lo_m`` and ``z_hi_m``."""
    if not z_lo_m < z_hi_m:
        raise ValueError(f"the height band needs z_lo_m < z_hi_m, got {z_lo_m} and {z_hi_m}")
    spacing = grid.resolution_m / 2.0 if spacing_m is None else spacing_m
    if spacing <= 0.0:
        raise ValueError(f"spacing_m must be positive, got {spacing}")
    mask = np.zeros(grid.shape, dtype=bool)
    for surface in surfaces:
        corners = surface.vertices[surface.triangles]
        z = corners[:, :, 2]
        keep = (z.max(axis=1) >= z_lo_m) & (z.min(axis=1) <= z_hi_m)
        corners = corners[keep]
        if len(corners) == 0:
            continue
        edges = np.stack(
            [
                np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1),
                np.linalg.norm(corners[:, 2] - corners[:, 0], axis=1),
                np.linalg.norm(corners[:, 2] - corners[:, 1], axis=1),
            ],
            axis=1,
        )
        steps = np.maximum(1, np.ceil(edges.max(axis=1) / spacing)).astype(np.int64)
        inset = _inset(corners)
        for k in np.unique(steps):
            group = inset[steps == k]
            for points in _lattice_points(group, int(k)):
                inside = (points[:, 2] >= z_lo_m) & (points[:, 2] <= z_hi_m)
                iy, ix = grid.to_cells(points[inside, :2])
                on_grid = (iy >= 0) & (iy < grid.rows) & (ix >= 0) & (ix < grid.cols)
                mask[iy[on_grid], ix[on_grid]] = True
    return mask


def _inset(corners: np.ndarray) -> np.ndarray:
    """Triangles moved :data:`INSET_M` against their outward normal and shrunk as far away from
    their edges, so samples of a face or edge lying exactly on a cell boundary fall inside the solid."""
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    inward = -normals / np.where(lengths > 0, lengths, 1.0)
    to_center = corners.mean(axis=1, keepdims=True) - corners
    distance = np.linalg.norm(to_center, axis=2, keepdims=True)
    shrink = to_center / np.where(distance > 0, distance, 1.0) * np.minimum(INSET_M, distance)
    return corners + shrink + INSET_M * inward[:, None, :]


def _lattice_points(triangles: np.ndarray, k: int) -> Iterator[np.ndarray]:
    """Points ``a + i/k (b - a) + j/k (c - a)`` for ``i + j <= k`` of T x 3 x 3 triangles, in chunks."""
    a, ab, ac = triangles[:, 0], triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]
    rows_per_chunk = max(1, SAMPLE_CHUNK // (k + 1))
    for i0 in range(0, k + 1, rows_per_chunk):
        i = np.concatenate([np.full(k - r + 1, r) for r in range(i0, min(k + 1, i0 + rows_per_chunk))])
        j = np.concatenate([np.arange(k - r + 1) for r in range(i0, min(k + 1, i0 + rows_per_chunk))])
        u, v = i / k, j / k
        tris_per_chunk = max(1, SAMPLE_CHUNK // len(u))
        for t0 in range(0, len(a), tris_per_chunk):
            t1 = t0 + tris_per_chunk
            points = (
                a[t0:t1, None, :]
                + u[None, :, None] * ab[t0:t1, None, :]
                + v[None, :, None] * ac[t0:t1, None, :]
            )
            yield points.reshape(-1, 3)


def fill_cavities(mask: np.ndarray, max_width_cells: float) -> np.ndarray:
    """``mask`` with enclosed free pockets no wider than ``max_width_cells`` filled.

    Slicing surfaces marks a solid's outline, not its inside: a wall modelled as a closed box comes
    out as two thin shells with a gap between. Every enclosed pocket (free cells not connected to
    the grid's border) whose widest point is within the limit is such an inside and is filled;
    rooms, enclosed or not, are far wider and stay free.
    """
    holes = ndimage.binary_fill_holes(mask) & ~mask
    labels, count = ndimage.label(holes)
    if count == 0:
        return mask.copy()
    depth = ndimage.distance_transform_edt(holes)
    widest = 2.0 * np.asarray(ndimage.maximum(depth, labels, index=np.arange(1, count + 1)))
    narrow = np.concatenate([[False], widest <= max_width_cells + 1.0])
    return mask | narrow[labels]


def merge_cells(mask: np.ndarray, max_short_side_cells: int) -> list[CellRect]:
    """Rectangles covering exactly the ``True`` cells, each with a short side of at most the limit.

    Runs of cells in a row are joined, then a run is stacked with the same run in the rows above
    while the rectangle stays thin in one direction; this turns walls along either axis into one
    rectangle each.
    """
    if mask.ndim != 2 or mask.dtype != np.bool_:
        raise ValueError(f"mask must be a 2D bool array, got {mask.dtype} {mask.shape}")
    if max_short_side_cells < 1:
        raise ValueError(f"max_short_side_cells must be at least 1, got {max_short_side_cells}")
    rects: list[CellRect] = []
    open_rects: dict[tuple[int, int], int] = {}
    for row in range(mask.shape[0] + 1):
        runs = set(_runs(mask[row])) if row < mask.shape[0] else set()
        for key in list(open_rects):
            c0, c1 = key
            start = open_rects[key]
            thin = (c1 - c0) <= max_short_side_cells or (row + 1 - start) <= max_short_side_cells
            if key not in runs or not thin:
                rects.append((start, row, c0, c1))
                del open_rects[key]
        for key in runs:
            open_rects.setdefault(key, row)
    return sorted(rects)


def _runs(row: np.ndarray) -> list[tuple[int, int]]:
    padded = np.concatenate([[False], row, [False]])
    changes = np.flatnonzero(padded[1:] != padded[:-1])
    return [(int(changes[k]), int(changes[k + 1])) for k in range(0, len(changes), 2)]


def rectangle_walls(
    rects: Sequence[CellRect],
    origin_xy: tuple[float, float],
    resolution_m: float,
    height_m: float,
    yaw_rad: float = 0.0,
) -> list[Wall]:
    """Walls filling cell rectangles of a grid whose cell (0, 0) has its lower-left corner at
    ``origin_xy`` and whose axes are turned by ``yaw_rad`` (a ROS map's origin yaw)."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ox, oy = origin_xy

    def to_map(x: float, y: float) -> tuple[float, float]:
        return (round(ox + c * x - s * y, 6), round(oy + s * x + c * y, 6))

    walls = []
    for r0, r1, c0, c1 in rects:
        x0, x1, y0, y1 = c0 * resolution_m, c1 * resolution_m, r0 * resolution_m, r1 * resolution_m
        if (x1 - x0) >= (y1 - y0):
            start, end, thickness = to_map(x0, (y0 + y1) / 2), to_map(x1, (y0 + y1) / 2), y1 - y0
        else:
            start, end, thickness = to_map((x0 + x1) / 2, y0), to_map((x0 + x1) / 2, y1), x1 - x0
        walls.append(Wall(start_xy=start, end_xy=end, thickness_m=round(thickness, 6), height_m=height_m))
    return walls
