"""The 2D map grid of docs/architecture.md and its cell codes, shared by the simulator, the coordinator
and the scene toolkit.

Arrays are indexed ``[row, col] = [iy, ix]`` from the lower-left corner ``(origin_x_m, origin_y_m)``:
cell ``(row, col)`` covers ``origin + [col, col + 1) * res`` by ``origin + [row, row + 1) * res`` and
its centre is ``origin + (col + 0.5, row + 0.5) * res``. The simulator's mapper, planner and ground
truth, the scenes' furnisher and every map of the coordinator use this one class, so their cells line
up exactly and a cell index means the same place everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

UNKNOWN = -1
FREE = 0
OCCUPIED = 100
"""Occupancy cell codes (int8), as in a ROS ``nav_msgs/OccupancyGrid``."""


@dataclass(frozen=True)
class GridGeometry:
    """Shape, cell size and lower-left corner of a 2D grid in the map frame."""

    rows: int
    cols: int
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise ValueError(f"grid must have at least one cell, got {self.rows}x{self.cols}")
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0.0):
            raise ValueError(f"resolution_m must be finite and positive, got {self.resolution_m}")
        if not (math.isfinite(self.origin_x_m) and math.isfinite(self.origin_y_m)):
            raise ValueError(f"origin must be finite, got ({self.origin_x_m}, {self.origin_y_m})")

    @classmethod
    def covering(
        cls, lo_xy: tuple[float, float], hi_xy: tuple[float, float], resolution_m: float, margin_m: float
    ) -> GridGeometry:
        """The smallest grid over ``[lo, hi]`` plus a margin, with its origin on a multiple of the cell size.

        Aligning the origin to the resolution makes every grid of the same resolution share cell
        boundaries (mapper, ground truth), so cells can be compared without resampling.
        """
        if resolution_m <= 0:
            raise ValueError(f"resolution_m must be positive, got {resolution_m}")
        ox = math.floor((lo_xy[0] - margin_m) / resolution_m) * resolution_m
        oy = math.floor((lo_xy[1] - margin_m) / resolution_m) * resolution_m
        cols = math.ceil((hi_xy[0] + margin_m - ox) / resolution_m)
        rows = math.ceil((hi_xy[1] + margin_m - oy) / resolution_m)
        return cls(rows, cols, resolution_m, round(ox, 9), round(oy, 9))

    @property
    def shape(self) -> tuple[int, int]:
        return (self.rows, self.cols)

    @property
    def origin_xy(self) -> tuple[float, float]:
        """The lower-left corner as the wire schema's ``OccupancyGrid.origin_xy`` carries it."""
        return (self.origin_x_m, self.origin_y_m)

    def to_cell(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the cell containing a map point; may lie outside the grid."""
        col = math.floor((x_m - self.origin_x_m) / self.resolution_m)
        row = math.floor((y_m - self.origin_y_m) / self.resolution_m)
        return row, col

    def to_cells(self, xy_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`to_cell` for map points ``xy_m`` (..., 2): int64 (rows, cols)."""
        cols = np.floor((xy_m[..., 0] - self.origin_x_m) / self.resolution_m).astype(np.int64)
        rows = np.floor((xy_m[..., 1] - self.origin_y_m) / self.resolution_m).astype(np.int64)
        return rows, cols

    def contains(self, row: int, col: int) -> bool:
        return 0 <= row < self.rows and 0 <= col < self.cols

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """Map coordinates of one cell's centre."""
        return (
            self.origin_x_m + (col + 0.5) * self.resolution_m,
            self.origin_y_m + (row + 0.5) * self.resolution_m,
        )

    def cell_centers(
        self, rows: np.ndarray | float, cols: np.ndarray | float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorised :meth:`cell_center`; fractional rows and cols work too (e.g. centroids)."""
        x = self.origin_x_m + (np.asarray(cols, dtype=np.float64) + 0.5) * self.resolution_m
        y = self.origin_y_m + (np.asarray(rows, dtype=np.float64) + 0.5) * self.resolution_m
        return x, y

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)`` of all cell centres as rows x cols arrays."""
        xs = self.origin_x_m + (np.arange(self.cols) + 0.5) * self.resolution_m
        ys = self.origin_y_m + (np.arange(self.rows) + 0.5) * self.resolution_m
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy

    def cell_shift_to(self, other: GridGeometry) -> tuple[int, int] | None:
        """Integer (rows, cols) to add to an index here to get the same cell in ``other``.

        None when the two grids do not share cell boundaries (other resolution, or an origin moved by a
        fraction of a cell), in which case maps cannot be carried over cell by cell.
        """
        if not math.isclose(self.resolution_m, other.resolution_m, rel_tol=1e-9):
            return None
        dc = (self.origin_x_m - other.origin_x_m) / self.resolution_m
        dr = (self.origin_y_m - other.origin_y_m) / self.resolution_m
        if abs(dc - round(dc)) > 1e-3 or abs(dr - round(dr)) > 1e-3:
            return None
        return round(dr), round(dc)
