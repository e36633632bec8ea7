"""Planar 2D lidar: beams cast horizontally from the base through the scene's ray caster."""

from __future__ import annotations

import math

import numpy as np

from sage.services.sim.config import LidarConfig
from sage.services.sim.raycast import SceneRaycaster


class Lidar2D:
    """``num_beams`` evenly spaced beams over 360 degrees at ``mount_height_m`` above the floor.

    Ranges are metres, ``inf`` where a beam returns nothing within ``max_range_m``. Beam ``k`` points
    at ``angles[k]`` radians counter-clockwise from the base heading.
    """

    def __init__(self, raycaster: SceneRaycaster, config: LidarConfig) -> None:
        self.raycaster = raycaster
        self.config = config
        self.angles = np.linspace(-math.pi, math.pi, config.num_beams, endpoint=False)
        self._rays = np.zeros((config.num_beams, 6), dtype=np.float32)
        self._rays[:, 2] = config.mount_height_m

    def scan(
        self, base_pose: tuple[float, float, float], noise: np.random.Generator | None = None
    ) -> np.ndarray:
        """Ranges (float32, ``num_beams``) from a base at ``(x, y, yaw)``."""
        x, y, yaw = base_pose
        heading = self.angles + yaw
        self._rays[:, 0], self._rays[:, 1] = x, y
        self._rays[:, 3], self._rays[:, 4] = np.cos(heading), np.sin(heading)
        ranges = self.raycaster.cast(self._rays).t_hit.astype(np.float32)
        if noise is not None and self.config.range_noise_std_m > 0.0:
            ranges = ranges + noise.standard_normal(ranges.shape, dtype=np.float32) * np.float32(
                self.config.range_noise_std_m
            )
        ranges[~(ranges <= self.config.max_range_m) | (ranges <= 0.0)] = np.inf
        return ranges
