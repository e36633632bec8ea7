"""One Open3D ray-casting scene per simulator scene, shared by the camera and the lidar.

All walls, object parts, floors and ceilings are merged into one triangle mesh, built once. Each
triangle's instance id and albedo sit in arrays indexed by Open3D's primitive id, so turning a hit
into an instance id or a colour is one vectorised array index.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from sage.common.scene import MeshData, Scene
from sage.services.sim.geometry import scene_solids, solid_triangles, triangulate_polygon

CEILING_COLOR_RGB = (0.95, 0.95, 0.93)


@dataclass(frozen=True)
class RayHits:
    """First hits of N rays.

    ``t_hit`` is the distance in units of each ray's direction length (inf: no hit); ``triangle``
    indexes the lookup arrays, with ``num_triangles`` (the no-hit entry) where nothing was hit.
    """

    t_hit: np.ndarray
    triangle: np.ndarray
    normal: np.ndarray


class SceneRaycaster:
    """The scene's triangles in an Open3D ``RaycastingScene`` with per-triangle lookups."""

    def __init__(self, scene: Scene, meshes: Mapping[str, MeshData] | None = None, threads: int = 0) -> None:
        vertices: list[np.ndarray] = []
        triangles: list[np.ndarray] = []
        instance: list[np.ndarray] = []
        albedo: list[np.ndarray] = []
        count = 0

        def add(v: np.ndarray, t: np.ndarray, instance_id: int, color: tuple[float, float, float]) -> None:
            nonlocal count
            vertices.append(v)
            triangles.append(t + count)
            instance.append(np.full(len(t), instance_id, dtype=np.int32))
            albedo.append(np.tile(np.asarray(color, dtype=np.float32), (len(t), 1)))
            count += len(v)

        for room in scene.rooms:
            flat = np.asarray(room.polygon_xy, dtype=np.float64)
            tris = triangulate_polygon(room.polygon_xy)
            add(np.column_stack([flat, np.zeros(len(flat))]), tris, 0, room.floor_color_rgb)
            if scene.ceiling:
                top = np.column_stack([flat, np.full(len(flat), scene.wall_height_m)])
                add(top, tris[:, ::-1], 0, CEILING_COLOR_RGB)
        for solid in scene_solids(scene, meshes):
            v, t = solid_triangles(solid)
            add(v, t, solid.instance_id, solid.color_rgb)
        # one extra entry at the end answers for rays that hit nothing: instance 0, black
        instance.append(np.zeros(1, dtype=np.int32))
        albedo.append(np.zeros((1, 3), dtype=np.float32))
        self.triangle_instance = np.concatenate(instance)
        self.triangle_albedo = np.concatenate(albedo)
        self.threads = threads
        # kept on the instance: Open3D may read the buffers after add_triangles returns (and the
        # rasteriser draws the same mesh)
        self.vertices = np.concatenate(vertices).astype(np.float32)
        self.triangles = np.concatenate(triangles).astype(np.uint32)
        self._scene = o3d.t.geometry.RaycastingScene(nthreads=threads)
        self._scene.add_triangles(
            o3d.core.Tensor.from_numpy(self.vertices), o3d.core.Tensor.from_numpy(self.triangles)
        )

    @property
    def num_triangles(self) -> int:
        return int(self.triangle_instance.size) - 1

    def cast(self, rays: np.ndarray) -> RayHits:
        """Cast ``rays`` (N x 6 float32: origin, direction) and return their first hits."""
        if rays.dtype != np.float32 or rays.ndim != 2 or rays.shape[1] != 6:
            raise ValueError(f"rays must be an N x 6 float32 array, got {rays.dtype} {rays.shape}")
        out = self._scene.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=self.threads)
        # Open3D marks a miss with the largest uint32, so clipping maps every miss to the no-hit entry
        triangle = np.minimum(out["primitive_ids"].numpy(), np.uint32(self.num_triangles))
        return RayHits(t_hit=out["t_hit"].numpy(), triangle=triangle, normal=out["primitive_normals"].numpy())
