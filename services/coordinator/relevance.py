"""Relevance maps and relevance-based node suppression (thesis section 3.5, eq. 39 with eq. 13).

A relevance map records how thoroughly each place has been looked at during the current task. Unlike
the value map it accumulates: every update adds ``increment * w_rad * w_ang`` to the cells in view, with
w_rad the radial term of eq. 39 and w_ang the angular term of eq. 13, so places close to the robot and on
the optical axis fill up fastest. A graph node whose surroundings reach the suppression threshold has been
"sufficiently observed" and is withheld from fusion, which stops the robot from returning to places it has
already inspected; nodes whose own score is high enough (detections at 0.8 or more) are exempt.

Choices where the thesis is silent (see docs/concepts.md):

* Updates happen at a fixed rate of sim time (``update_rate_hz``), so how fast a region fills up does not
  depend on how often the coordinator ticks.
* Visibility is ray cast (occluded cells accumulate nothing), as for the value map.
* Values are clamped at ``max_value`` (2x the threshold by default), so that a decaying map (memory and
  detection maps, lambda = 0.999 per update) can release a region within a bounded time.
* A node's relevance is the maximum within ``query_radius_m``: object centroids often lie inside an
  occupied footprint the rays never enter.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import GridGeometry

from .config import RelevanceMapConfig
from .grid import disk_cells, remap
from .value_map import angular_confidence, angular_sigma_rad
from .visibility import VisibleCells

_RENORMALISE_BELOW = 1e-3


def radial_weight(distance_m: np.ndarray, sigma_r_m: float) -> np.ndarray:
    """Thesis eq. 39: w_rad(x) = exp(-||x - x_r||^2 / (2 sigma_r^2)), decaying with distance from the robot."""
    return np.exp(-np.square(np.asarray(distance_m)) / (2.0 * sigma_r_m**2))


def relevance_weight(
    distance_m: np.ndarray, bearing_rad: np.ndarray, sigma_r_m: float, sigma_theta_rad: float
) -> np.ndarray:
    """The combined relevance weighting of section 3.5: eq. 39 times the angular term of eq. 13."""
    return radial_weight(distance_m, sigma_r_m) * angular_confidence(bearing_rad, sigma_theta_rad)


class RelevanceMap:
    """One relevance map (exploration, memory or detection parameterisation) on the SLAM grid."""

    def __init__(self, name: str, config: RelevanceMapConfig) -> None:
        self.name = name
        self.config = config
        self.sigma_r_m = config.max_range_m * config.radial_sigma_fraction_of_range
        self.sigma_theta_rad = angular_sigma_rad(config.sector_fov_deg, config.angular_sigma_fraction_of_fov)
        self.geometry: GridGeometry | None = None
        self._map: np.ndarray | None = None
        self._scale = 1.0
        self._next_update_s: float | None = None

    def reset(self) -> None:
        """Forget everything observed (start of a new task)."""
        self._scale = 1.0
        self._next_update_s = None
        if self._map is not None:
            self._map[:] = 0.0

    def set_geometry(self, geometry: GridGeometry) -> None:
        """Carry the map over when the SLAM grid grows or moves."""
        if geometry == self.geometry:
            return
        if self.geometry is None or self._map is None:
            self._map = np.zeros(geometry.shape, dtype=np.float32)
        else:
            self._map = remap(self._map, self.geometry, geometry, 0.0)
        self.geometry = geometry

    def due_steps(self, now_s: float) -> int:
        """How many fixed-rate updates have fallen due by ``now_s`` (at most one second's worth)."""
        period = 1.0 / self.config.update_rate_hz
        if self._next_update_s is None:
            self._next_update_s = now_s + period
            return 1
        if now_s < self._next_update_s:
            return 0
        steps = 1 + math.floor((now_s - self._next_update_s) / period)
        self._next_update_s += steps * period
        return min(steps, math.ceil(self.config.update_rate_hz))

    def update(self, visible: VisibleCells, steps: int) -> None:
        """Apply ``steps`` updates from one view: decay the map, add the weighted increment, clamp.

        ``visible`` may come from a cast with a wider field of view or longer range than this map's; the
        cells outside this map's own are ignored.
        """
        if self._map is None or steps <= 0:
            return
        decay = self.config.decay
        self._scale *= decay**steps
        added_per_unit = steps if decay == 1.0 else (1.0 - decay**steps) / (1.0 - decay)
        keep = (visible.range_m <= self.config.max_range_m) & (
            np.abs(visible.bearing_rad) <= 0.5 * math.radians(self.config.sector_fov_deg)
        )
        cells_flat = visible.rows[keep] * self._map.shape[1] + visible.cols[keep]
        weight = relevance_weight(
            visible.range_m[keep], visible.bearing_rad[keep], self.sigma_r_m, self.sigma_theta_rad
        )
        plane = self._map.reshape(-1)  # a view: the map is allocated C-contiguous
        current = plane[cells_flat] * self._scale + self.config.increment * added_per_unit * weight
        plane[cells_flat] = np.minimum(current, self.config.max_value) / self._scale
        if self._scale < _RENORMALISE_BELOW:
            self._map *= self._scale
            self._scale = 1.0

    def values(self) -> np.ndarray:
        """A copy of the map (true, decayed values)."""
        if self._map is None:
            raise ValueError(f"relevance map {self.name!r} has no grid yet")
        return self._map * np.float32(self._scale)

    def lookup(self, xy_m: np.ndarray) -> np.ndarray:
        """Relevance at N points: the maximum within ``query_radius_m`` (0 outside the grid)."""
        n = xy_m.shape[0]
        if self._map is None or self.geometry is None or n == 0:
            return np.zeros(n)
        rows, cols, valid, _ = disk_cells(self.geometry, xy_m, self.config.query_radius_m, distances=False)
        relevance = self._map.reshape(-1)[rows * self.geometry.cols + cols]
        return np.where(valid, relevance, 0.0).max(axis=1, initial=0.0) * self._scale

    def suppressed(self, xy_m: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """Which of N nodes to withhold: relevance at or above the threshold, unless exempt by their score."""
        if not self.config.suppress:
            return np.zeros(xy_m.shape[0], dtype=bool)
        mask = self.lookup(xy_m) >= self.config.suppress_threshold
        if self.config.exempt_min_score is not None:
            mask &= np.asarray(scores) < self.config.exempt_min_score
        return mask
