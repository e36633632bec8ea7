"""Distance to the nearest SLAM obstacle, kept up to date incrementally.

Three parts of the coordinator ask "how far is this cell from an occupied cell": the inflated map that
suppresses narrow passages and wall-hugging frontiers (section 3.2), the Nav2-style costmap behind
w_cost (eqs. 28 to 30) and the ApproachPoseAdjustor. One Euclidean distance field serves all three. It
is exact up to ``horizon_m`` (the largest distance any of them asks about) and clamped there, which lets
an occupancy update recompute only the region around the cells that changed.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from sage.common.geometry.grid import OCCUPIED, GridGeometry

from .grid import remap


class ObstacleField:
    """Per-cell distance (m) to the nearest occupied cell of the SLAM grid, clamped at ``horizon_m``."""

    def __init__(self, horizon_m: float) -> None:
        if horizon_m <= 0.0:
            raise ValueError(f"horizon_m must be positive, got {horizon_m}")
        self.horizon_m = float(horizon_m)
        self.geometry: GridGeometry | None = None
        self.distance_m: np.ndarray | None = None
        self._occupied: np.ndarray | None = None

    def update(self, occupancy: np.ndarray, geometry: GridGeometry) -> tuple[int, int, int, int] | None:
        """Bring the field in line with a new occupancy grid; return the (inclusive) box of changed cells.

        The box covers every cell whose distance may have changed, or None when nothing changed.
        """
        occupied = occupancy == OCCUPIED
        if self.geometry is None or self._occupied is None or self.distance_m is None:
            self.distance_m = np.full(geometry.shape, self.horizon_m, dtype=np.float32)
            changed = np.ones(geometry.shape, dtype=bool)
        elif self.geometry != geometry:
            if self.geometry.cell_shift_to(geometry) is None:
                self.distance_m = np.full(geometry.shape, self.horizon_m, dtype=np.float32)
                changed = np.ones(geometry.shape, dtype=bool)
            else:
                previous = remap(self._occupied, self.geometry, geometry, False)
                self.distance_m = remap(self.distance_m, self.geometry, geometry, self.horizon_m)
                changed = previous != occupied
        else:
            changed = self._occupied != occupied
        self.geometry = geometry
        self._occupied = occupied
        rows = np.flatnonzero(changed.any(axis=1))
        if rows.size == 0:
            return None
        cols = np.flatnonzero(changed.any(axis=0))
        pad = math.ceil(self.horizon_m / geometry.resolution_m) + 1
        box = (
            max(0, int(rows[0]) - pad),
            min(geometry.rows - 1, int(rows[-1]) + pad),
            max(0, int(cols[0]) - pad),
            min(geometry.cols - 1, int(cols[-1]) + pad),
        )
        self._recompute(box, pad)
        return box

    def _recompute(self, box: tuple[int, int, int, int], pad: int) -> None:
        assert self.geometry is not None and self._occupied is not None and self.distance_m is not None
        r0, r1, c0, c1 = box
        i0, i1 = max(0, r0 - pad), min(self.geometry.rows, r1 + 1 + pad)
        j0, j1 = max(0, c0 - pad), min(self.geometry.cols, c1 + 1 + pad)
        free = ~self._occupied[i0:i1, j0:j1]
        if free.all():
            dist = np.full(free.shape, self.horizon_m, dtype=np.float32)
        else:
            dist = ndimage.distance_transform_edt(free, sampling=self.geometry.resolution_m).astype(
                np.float32
            )
            np.minimum(dist, self.horizon_m, out=dist)
        self.distance_m[r0 : r1 + 1, c0 : c1 + 1] = dist[r0 - i0 : r1 + 1 - i0, c0 - j0 : c1 + 1 - j0]


def inflation_cost(
    distance_m: np.ndarray, robot_radius_m: float, inflation_radius_m: float, scaling: float
) -> np.ndarray:
    """Nav2 inflation-layer cost in [0, 1] from the distance to the nearest obstacle.

    1 within the robot radius (the base would touch the obstacle), ``exp(-scaling (d - r))`` out to the
    inflation radius, 0 beyond: the costmap c_j that eq. 29 averages. Scaled by Nav2's 252/253 so that
    only cells inside the footprint reach 1.
    """
    cost = np.where(
        distance_m <= robot_radius_m,
        1.0,
        (252.0 / 253.0) * np.exp(-scaling * (distance_m - robot_radius_m)),
    )
    return np.where(distance_m > inflation_radius_m, 0.0, cost)
