"""The 2D grid convention of docs/architecture.md: arrays indexed ``[iy, ix]`` from ``origin_xy``.

Cell ``(ix, iy)`` covers ``origin + [ix, ix + 1) * res`` by ``origin + [iy, iy + 1) * res``; its centre
is ``origin + (ix + 0.5, iy + 0.5) * res``. The mapper, the planner and the ground truth share one
:class:`GridSpec` per scene so that their cells line up exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GridSpec:
    """Where a grid lies in the map frame and how large it is."""

    origin_xy: tuple[float, float]
    resolution_m: float
    shape: tuple[int, int]

    @classmethod
    def covering(
        cls, lo_xy: tuple[float, float], hi_xy: tuple[float, float], resolution_m: float, margin_m: float
    ) -> GridSpec:
        """The smallest grid over ``[lo, hi]`` plus a margin, with its origin on a multiple of the cell size.

        Aligning the origin to the resolution makes every grid of the same resolution share cell
        boundaries (mapper, ground truth), so cells can be compared without resampling.
        """
        if resolution_m <= 0:
            raise ValueError(f"resolution_m must be positive, got {resolution_m}")
        ox = math.floor((lo_xy[0] - margin_m) / resolution_m) * resolution_m
        oy = math.floor((lo_xy[1] - margin_m) / resolution_m) * resolution_m
        width = math.ceil((hi_xy[0] + margin_m - ox) / resolution_m)
        height = math.ceil((hi_xy[1] + margin_m - oy) / resolution_m)
        return cls(origin_xy=(round(ox, 9), round(oy, 9)), resolution_m=resolution_m, shape=(height, width))

    @property
    def height(self) -> int:
        return self.shape[0]

    @property
    def width(self) -> int:
        return self.shape[1]

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding a point (it may lie outside the grid)."""
        return (
            math.floor((y - self.origin_xy[1]) / self.resolution_m),
            math.floor((x - self.origin_xy[0]) / self.resolution_m),
        )

    def cells_of(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(iy, ix)`` int arrays of the cells holding points ``xy`` (N x 2)."""
        ix = np.floor((xy[..., 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((xy[..., 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        return iy, ix

    def contains_cell(self, iy: int, ix: int) -> bool:
        return 0 <= iy < self.shape[0] and 0 <= ix < self.shape[1]

    def center_of(self, iy: int, ix: int) -> tuple[float, float]:
        """Map coordinates of a cell centre."""
        return (
            self.origin_xy[0] + (ix + 0.5) * self.resolution_m,
            self.origin_xy[1] + (iy + 0.5) * self.resolution_m,
        )

    def centers(self) -> tuple[np.ndarray, np.ndarray]:
        """``(x, y)`` of all cell centres as HxW arrays."""
        xs = self.origin_xy[0] + (np.arange(self.shape[1]) + 0.5) * self.resolution_m
        ys = self.origin_xy[1] + (np.arange(self.shape[0]) + 0.5) * self.resolution_m
        gx, gy = np.meshgrid(xs, ys)
        return gx, gy
