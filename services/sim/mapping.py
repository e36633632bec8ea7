"""Log-odds occupancy mapping of 2D lidar scans: the robot's "SLAM map" (DESIGN.md 5.2).

Each scan adds ``log_odds_miss`` to every cell a beam passes through before its return and
``log_odds_hit`` to the cell of the return (a cell hit by one beam and crossed by another in the same
scan counts as hit). Beams without a return clear cells out to the maximum range. Log-odds are
clamped so the map can change its mind. A cell never touched stays unknown (-1); otherwise it is
occupied (100) above ``occupied_above_p``, free (0) below ``free_below_p`` and unknown in between.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry
from sage.services.sim.config import MappingConfig


def _logit(p: float) -> float:
    return math.log(p / (1.0 - p))


class LogOddsMapper:
    """An occupancy grid over a fixed extent, updated one scan at a time."""

    def __init__(self, grid: GridGeometry, config: MappingConfig) -> None:
        self.grid = grid
        self.config = config
        self.log_odds = np.zeros(grid.shape, dtype=np.float32)
        self.observed = np.zeros(grid.shape, dtype=bool)
        self.scans = 0
        self._occupied_above = _logit(config.occupied_above_p)
        self._free_below = _logit(config.free_below_p)
        self._occupancy: tuple[int, np.ndarray] | None = None

    def reset(self) -> None:
        self.log_odds[:] = 0.0
        self.observed[:] = False
        self.scans = 0
        self._occupancy = None

    def integrate(
        self,
        ranges: np.ndarray,
        angles: np.ndarray,
        sensor_pose: tuple[float, float, float],
        max_range_m: float,
    ) -> None:
        """Add one scan taken at ``sensor_pose`` (x, y, yaw); ``inf`` ranges mean no return."""
        ranges = np.asarray(ranges, dtype=np.float64)
        angles = np.asarray(angles, dtype=np.float64)
        if ranges.shape != angles.shape or ranges.ndim != 1:
            raise ValueError(f"ranges {ranges.shape} and angles {angles.shape} must be equal-length vectors")
        if np.isnan(ranges).any() or not np.isfinite(sensor_pose).all():
            raise ValueError("ranges must not be NaN (use inf for no return) and the pose must be finite")
        x, y, yaw = sensor_pose
        res = self.grid.resolution_m
        hit = np.isfinite(ranges) & (ranges <= max_range_m)
        reach = np.where(hit, ranges, max_range_m)
        heading = angles + yaw
        cos, sin = np.cos(heading), np.sin(heading)
        # points every half cell along each beam, up to half a cell short of its end: seen empty
        step = res / 2.0
        counts = np.maximum(np.ceil((reach - step) / step).astype(np.int64), 0)
        beam = np.repeat(np.arange(ranges.size), counts)
        t = (np.arange(beam.size) - np.repeat(np.cumsum(counts) - counts, counts)) * step
        free = self._cells_mask(x + cos[beam] * t, y + sin[beam] * t)
        # a return lies on the obstacle's surface, often a cell boundary: a quarter cell further in
        # puts it in the obstacle's cell rather than the free cell in front of it
        end = ranges[hit] + res / 4.0
        occupied = self._cells_mask(x + cos[hit] * end, y + sin[hit] * end)
        free &= ~occupied
        cfg = self.config
        self.log_odds[free] += cfg.log_odds_miss
        self.log_odds[occupied] += cfg.log_odds_hit
        np.clip(self.log_odds, cfg.log_odds_min, cfg.log_odds_max, out=self.log_odds)
        self.observed |= free | occupied
        self.scans += 1

    def _cells_mask(self, px: np.ndarray, py: np.ndarray) -> np.ndarray:
        mask = np.zeros(self.grid.shape, dtype=bool)
        iy, ix = self.grid.to_cells(np.stack([px, py], axis=-1))
        inside = (iy >= 0) & (iy < self.grid.rows) & (ix >= 0) & (ix < self.grid.cols)
        mask[iy[inside], ix[inside]] = True
        return mask

    def occupancy(self) -> np.ndarray:
        """The grid as int8: -1 unknown, 0 free, 100 occupied (read-only, rebuilt once per scan)."""
        if self._occupancy is None or self._occupancy[0] != self.scans:
            out = np.full(self.grid.shape, UNKNOWN, dtype=np.int8)
            out[self.observed & (self.log_odds < self._free_below)] = FREE
            out[self.observed & (self.log_odds > self._occupied_above)] = OCCUPIED
            out.setflags(write=False)
            self._occupancy = (self.scans, out)
        return self._occupancy[1]
