"""RGB-D and instance-id images by ray casting (DESIGN.md 5.2).

The camera is a pinhole in the OpenCV optical frame (x right, y down, z forward) mounted on the base,
looking horizontally along the base heading. Per-pixel ray directions are precomputed with a z
component of 1 in the camera frame, so Open3D's hit distance *is* the depth along the optical axis.
Colour is the hit triangle's albedo under Lambertian shading by a light at the camera plus ambient;
pixels without a hit are black with depth 0 and instance id 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sage.common.geometry.camera import backproject, pinhole_from_hfov
from sage.common.geometry.frames import check_rigid
from sage.services.sim.config import CameraConfig
from sage.services.sim.raycast import SceneRaycaster

AMBIENT = 0.3
DIFFUSE = 0.7


def camera_pose(base_pose: tuple[float, float, float], config: CameraConfig) -> np.ndarray:
    """``T_map_cam`` (4x4) of the camera on a base at ``(x, y, yaw)``: optical axis along the heading."""
    x, y, yaw = base_pose
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    # columns: camera x (right), y (down), z (forward) expressed in the map frame
    T[:3, 0] = (s, -c, 0.0)
    T[:3, 1] = (0.0, 0.0, -1.0)
    T[:3, 2] = (c, s, 0.0)
    T[:3, 3] = (x + c * config.forward_offset_m, y + s * config.forward_offset_m, config.mount_height_m)
    return T


@dataclass(frozen=True)
class RenderedImages:
    """What one render gives: colour, depth (0 = no return), instance ids (0 = none)."""

    rgb: np.ndarray
    depth: np.ndarray
    instance_ids: np.ndarray


class CameraRenderer(Protocol):
    """What the simulator needs of a camera backend (the ray caster here, the rasteriser in ``raster``)."""

    K: np.ndarray
    config: CameraConfig

    def render(self, T_map_cam: np.ndarray, noise: np.random.Generator | None = None) -> RenderedImages: ...


def finish_depth(depth: np.ndarray, config: CameraConfig, noise: np.random.Generator | None) -> np.ndarray:
    """Depth noise (if configured, drawn from ``noise``) and the range limit, for every backend alike.

    A pixel without a surface (inf here, 0 from the rasteriser), one beyond range, or one that noise
    turned into NaN reads 0, "no return"; each backend draws the same noise for the same frame.
    """
    if noise is not None and config.depth_noise_std_at_1m_m > 0.0:
        scale = np.float32(config.depth_noise_std_at_1m_m) * depth * depth
        depth = np.maximum(depth + noise.standard_normal(depth.shape, dtype=np.float32) * scale, 0.0)
    return np.where(depth <= config.max_depth_m, depth, np.float32(0.0))


class RgbdRenderer:
    """Renders RGB, depth and instance ids from camera poses; rays are precomputed once."""

    def __init__(self, raycaster: SceneRaycaster, config: CameraConfig) -> None:
        self.raycaster = raycaster
        self.config = config
        h, w = config.height_px, config.width_px
        self.K = pinhole_from_hfov(w, h, config.hfov_deg)
        rows, cols = np.mgrid[:h, :w].reshape(2, -1)
        dirs = backproject(cols, rows, np.ones(h * w), self.K)  # rays through pixel centres, z = 1
        self._dirs_cam = dirs.astype(np.float32)
        self._inv_norm = (1.0 / np.linalg.norm(dirs, axis=1)).astype(np.float32)
        self._rays = np.empty((h * w, 6), dtype=np.float32)
        self._albedo = np.minimum(raycaster.triangle_albedo, 1.0).astype(np.float32)

    def render(self, T_map_cam: np.ndarray, noise: np.random.Generator | None = None) -> RenderedImages:
        """Images seen from ``T_map_cam``; depth noise (if configured) is drawn from ``noise``."""
        T = check_rigid(np.asarray(T_map_cam, dtype=np.float64), "T_map_cam")
        h, w = self.config.height_px, self.config.width_px
        rot = T[:3, :3].astype(np.float32)
        self._rays[:, :3] = T[:3, 3].astype(np.float32)
        np.matmul(self._dirs_cam, rot.T, out=self._rays[:, 3:])
        hits = self.raycaster.cast(self._rays)
        cos = np.abs(np.einsum("ij,ij->i", hits.normal, self._rays[:, 3:]))
        shade = (AMBIENT + DIFFUSE * cos * self._inv_norm) * np.float32(255.0)
        rgb = (np.take(self._albedo, hits.triangle, axis=0) * shade[:, None]).astype(np.uint8)
        ids = np.take(self.raycaster.triangle_instance, hits.triangle)
        depth = finish_depth(hits.t_hit, self.config, noise)
        return RenderedImages(
            rgb=rgb.reshape(h, w, 3), depth=depth.reshape(h, w), instance_ids=ids.reshape(h, w)
        )
