"""Keyframe selection (thesis 3.3): integrate a frame only from a viewpoint the map has not seen.

"An input tuple is accepted only if the robot has translated or rotated more than a predefined
threshold and represents a novel viewpoint relative to the existing map." Here a pose is novel when,
against every keyframe already integrated, it is farther than ``translation_m`` or turned more than
``rotation_deg`` (the angle of the relative rotation). Revisiting a place therefore adds nothing,
which is what spends the block budget on new space.
"""

from __future__ import annotations

import numpy as np


class KeyframeGate:
    """The camera poses of integrated keyframes and the novelty test against them."""

    def __init__(self, translation_m: float, rotation_deg: float) -> None:
        self._translation_m = translation_m
        self._cos_rotation = float(np.cos(np.radians(rotation_deg)))
        self._poses = np.zeros((0, 4, 4))

    @property
    def poses(self) -> np.ndarray:
        return self._poses

    def rejection(self, T_map_cam: np.ndarray) -> str | None:
        """None if ``T_map_cam`` is a new viewpoint, else why not (naming the closest keyframe)."""
        if len(self._poses) == 0:
            return None
        distance = np.linalg.norm(self._poses[:, :3, 3] - T_map_cam[:3, 3], axis=1)
        # cos of the relative rotation angle: (trace(R_a^T R_b) - 1) / 2
        cos_angle = (np.einsum("kij,ij->k", self._poses[:, :3, :3], T_map_cam[:3, :3]) - 1.0) / 2.0
        near = (distance <= self._translation_m) & (cos_angle >= self._cos_rotation)
        if not near.any():
            return None
        k = int(np.flatnonzero(near)[np.argmin(distance[near])])
        angle = float(np.degrees(np.arccos(np.clip(cos_angle[k], -1.0, 1.0))))
        return f"not a new viewpoint: {distance[k]:.2f} m and {angle:.0f} deg from keyframe {k}"

    def add(self, T_map_cam: np.ndarray) -> None:
        self._poses = np.concatenate([self._poses, T_map_cam[None].astype(np.float64)])

    def restore(self, poses: np.ndarray) -> None:
        self._poses = poses.astype(np.float64).reshape(-1, 4, 4)

    def clear(self) -> None:
        self._poses = np.zeros((0, 4, 4))
