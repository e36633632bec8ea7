"""Fixtures of the memory tests: a synthetic furnished room rendered with Open3D, and the text encoder.

The room is built here rather than taken from the simulator so that the memory's tests pin exact
geometry: an axis-aligned box room (walls offset from the voxel lattice) with box-shaped objects of
known category and centroid, rendered with ``RaycastingScene`` to RGB, depth and instance ids under the
project's camera conventions (optical frame x right, y down, z forward; pixel centres at u + 0.5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import open3d.core as o3c
import pytest

from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import TextEncoder, shared_text_encoder


@dataclass(frozen=True)
class Box:
    """An axis-aligned box object: instance id, category, min and max corners (map frame, metres)."""

    instance_id: int
    category: str
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    color: tuple[float, float, float]

    @property
    def centroid(self) -> np.ndarray:
        return (np.array(self.lower) + np.array(self.upper)) / 2.0


class SyntheticRoom:
    """A closed box room with furniture, rendered by ray casting."""

    def __init__(
        self, room_lower: Sequence[float], room_upper: Sequence[float], objects: Sequence[Box]
    ) -> None:
        self.room_lower = np.asarray(room_lower, float)
        self.room_upper = np.asarray(room_upper, float)
        self.objects = list(objects)
        self._scene = o3d.t.geometry.RaycastingScene()
        room = o3d.t.geometry.TriangleMesh.create_box(*(self.room_upper - self.room_lower))
        room.vertex.positions = room.vertex.positions + o3c.Tensor.from_numpy(
            self.room_lower[None].astype(np.float32)
        )
        self._instance_of_geometry = {int(self._scene.add_triangles(room)): 0}
        self._color_of_instance = {0: np.array([0.7, 0.7, 0.7])}
        for box in self.objects:
            mesh = o3d.t.geometry.TriangleMesh.create_box(*(np.array(box.upper) - np.array(box.lower)))
            mesh.vertex.positions = mesh.vertex.positions + o3c.Tensor.from_numpy(
                np.array([box.lower], np.float32)
            )
            self._instance_of_geometry[int(self._scene.add_triangles(mesh))] = box.instance_id
            self._color_of_instance[box.instance_id] = np.array(box.color)
        self.categories = {box.instance_id: box.category for box in self.objects}

    @staticmethod
    def intrinsics(width: int, height: int, hfov_deg: float = 79.0) -> np.ndarray:
        return pinhole_from_hfov(width, height, hfov_deg)

    @staticmethod
    def camera_pose(
        x: float, y: float, yaw_rad: float, height_m: float = 0.88, pitch_rad: float = 0.0
    ) -> np.ndarray:
        """T_map_cam of a camera at (x, y, height) looking along ``yaw`` (counter-clockwise from +x)."""
        forward = np.array(
            [
                math.cos(yaw_rad) * math.cos(pitch_rad),
                math.sin(yaw_rad) * math.cos(pitch_rad),
                -math.sin(pitch_rad),
            ]
        )
        right = np.array([math.sin(yaw_rad), -math.cos(yaw_rad), 0.0])
        down = np.cross(forward, right)
        pose = np.eye(4)
        pose[:3, 0], pose[:3, 1], pose[:3, 2], pose[:3, 3] = right, down, forward, (x, y, height_m)
        return pose

    def render(
        self, T_map_cam: np.ndarray, K: np.ndarray, width: int, height: int
    ) -> tuple[np.ndarray, np.ndarray, SimTruth]:
        """rgb uint8, depth float32 metres and the ground truth of one view."""
        u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
        directions = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T @ T_map_cam[:3, :3].T
        origins = np.broadcast_to(T_map_cam[:3, 3], directions.shape)
        rays = o3c.Tensor.from_numpy(
            np.ascontiguousarray(np.concatenate([origins, directions], axis=-1), dtype=np.float32)
        )
        hit = self._scene.cast_rays(rays)
        t = hit["t_hit"].numpy()
        geometry = hit["geometry_ids"].numpy()
        normals = hit["primitive_normals"].numpy()
        valid = np.isfinite(t)
        depth = np.where(valid, t, 0.0).astype(np.float32)
        lookup = np.zeros(max(self._instance_of_geometry) + 2, np.int32)
        for g, instance in self._instance_of_geometry.items():
            lookup[g] = instance
        instance_ids = np.where(valid, lookup[np.where(valid, geometry, len(lookup) - 1)], 0).astype(np.int32)
        colors = np.stack([self._color_of_instance[i] for i in sorted(self._color_of_instance)])
        color_index = np.searchsorted(sorted(self._color_of_instance), instance_ids)
        shade = 0.5 + 0.5 * np.abs(normals @ np.array([0.3, 0.5, 0.8]) / np.linalg.norm([0.3, 0.5, 0.8]))
        rgb = (np.clip(colors[color_index] * shade[..., None], 0, 1) * 255).astype(np.uint8)
        visible = {int(i): self.categories[int(i)] for i in np.unique(instance_ids) if i > 0}
        return rgb, depth, SimTruth(instance_ids=instance_ids, categories=visible, room_type="bedroom")


def furnished_room() -> SyntheticRoom:
    """A 6 x 5 m bedroom-living room with seven objects of six categories (two chairs)."""
    lower = (0.013, 0.027, 0.0)
    objects = [
        Box(1, "bed", (0.3, 0.3, 0.0), (2.3, 1.9, 0.55), (0.8, 0.2, 0.2)),
        Box(2, "chair", (4.2, 0.6, 0.0), (4.7, 1.1, 0.9), (0.2, 0.6, 0.2)),
        Box(3, "chair", (4.3, 3.6, 0.0), (4.8, 4.1, 0.9), (0.2, 0.5, 0.3)),
        Box(4, "table", (3.2, 2.0, 0.0), (4.4, 2.8, 0.75), (0.6, 0.4, 0.2)),
        Box(5, "sofa", (0.4, 3.7, 0.0), (2.4, 4.6, 0.8), (0.2, 0.3, 0.8)),
        Box(6, "tv", (5.75, 1.8, 0.7), (5.85, 3.0, 1.4), (0.1, 0.1, 0.1)),
        Box(7, "toilet", (2.8, 4.45, 0.0), (3.3, 4.95, 0.8), (0.9, 0.9, 0.9)),
    ]
    return SyntheticRoom(lower, (6.013, 5.027, 2.5), objects)


def survey_poses() -> list[np.ndarray]:
    """Camera poses from three standpoints, eight headings each, covering the furnished room."""
    poses = []
    for x, y in ((3.0, 2.5), (1.6, 2.6), (4.6, 2.4)):
        for k in range(8):
            poses.append(SyntheticRoom.camera_pose(x, y, k * math.pi / 4.0, pitch_rad=math.radians(15)))
    return poses


def observed_instances(
    views: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], cell_m: float = 0.05
) -> dict[int, tuple[np.ndarray, int]]:
    """Per instance: the centroid of its surface as the views saw it, and how many ``cell_m`` cells it
    covers. ``views`` are (depth, instance_ids, K, T_map_cam); surface points are counted once per cell
    so that a surface seen often does not pull the centroid."""
    cells: dict[int, list[np.ndarray]] = {}
    for depth, ids, K, T in views:
        rows, cols = np.nonzero((ids > 0) & (depth > 0) & (depth <= 5.0))
        d = depth[rows, cols]
        cam = np.stack(
            [(cols + 0.5 - K[0, 2]) / K[0, 0] * d, (rows + 0.5 - K[1, 2]) / K[1, 1] * d, d], axis=1
        )
        points = cam @ T[:3, :3].T + T[:3, 3]
        labels = ids[rows, cols]
        for instance in np.unique(labels):
            cells.setdefault(int(instance), []).append(np.round(points[labels == instance] / cell_m))
    out = {}
    for instance, parts in cells.items():
        unique = np.unique(np.concatenate(parts), axis=0)
        out[instance] = (unique.mean(axis=0) * cell_m, len(unique))
    return out


@pytest.fixture(scope="session")
def text_encoder() -> TextEncoder:
    return shared_text_encoder()


@pytest.fixture(scope="session")
def room() -> SyntheticRoom:
    return furnished_room()
