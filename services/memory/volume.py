"""The TSDF volume: an Open3D VoxelBlockGrid that never allocates past its block budget.

The grid holds ``tsdf`` (signed distance over the truncation distance, in [-1, 1]) and ``weight``
per voxel, both float32: Open3D 0.20 integrates without a colour attribute only with a float32
weight, so 8 bytes per voxel is the floor of this geometry. Colour is not stored; the memory needs
geometry and semantics, not appearance.

Two details of Open3D shape this class. Its hash map grows (doubling its memory) whenever
``size + len(keys) > capacity`` on activation, even when every key already exists, so the map is
created with ``block_count + integration_chunk_blocks`` slots and each integrate call gets at most
``integration_chunk_blocks`` blocks: the budget is enforced here, and the map never rehashes.
And ``integrate`` samples the depth pixel ``floor(u)`` for a voxel projecting to ``u``, i.e. pixel
centres at ``u + 0.5``, the project's convention (docs/architecture.md), so ``K`` is passed unchanged.

Voxel ``(i, j, k)`` (global integer coordinates) sits at ``(i, j, k) * voxel_size_m``; a point belongs
to the voxel whose centre is nearest. Within a block, voxel ``(x, y, z)`` has the local index
``x + r * y + r^2 * z`` and the flat index ``buf * r^3 + local``, as in Open3D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
import open3d.core as o3c

from sage.services.memory.config import TsdfConfig

BYTES_PER_VOXEL = 8  # float32 tsdf + float32 weight
BYTES_PER_KEY = 12  # int32 x 3 block coordinate


@dataclass(frozen=True)
class VolumeIntegration:
    """What one integration did to the volume."""

    blocks_touched: int
    blocks_new: int
    blocks_dropped: int


class TsdfVolume:
    """A budgeted VoxelBlockGrid with vectorised point-to-voxel lookups."""

    def __init__(self, config: TsdfConfig, device: str) -> None:
        self._config = config
        self._device = o3c.Device(device)
        self.res = int(config.block_resolution_voxels)
        self.voxels_per_block = self.res**3
        self.voxel_size = float(config.voxel_size_m)
        self.block_size = self.voxel_size * self.res
        self.budget = int(config.block_count)
        self.capacity = self.budget + int(config.integration_chunk_blocks)
        self._grid = self._new_grid()

    def _new_grid(self) -> o3d.t.geometry.VoxelBlockGrid:
        try:
            return o3d.t.geometry.VoxelBlockGrid(
                ("tsdf", "weight"),
                (o3c.float32, o3c.float32),
                (o3c.SizeVector([1]), o3c.SizeVector([1])),
                self.voxel_size,
                self.res,
                self.capacity,
                self._device,
            )
        except RuntimeError as exc:
            raise ValueError(f"cannot create the TSDF volume on {self._device}: {exc}") from exc

    @property
    def device(self) -> str:
        return str(self._device)

    @property
    def blocks_used(self) -> int:
        return int(self._grid.hashmap().size())

    @property
    def hash_capacity(self) -> int:
        """Blocks the Open3D hash map has room for (stays ``capacity``: the map never rehashes)."""
        return int(self._grid.hashmap().capacity())

    @property
    def bytes_per_block(self) -> int:
        return self.voxels_per_block * BYTES_PER_VOXEL + BYTES_PER_KEY

    @property
    def bytes_held(self) -> int:
        """Bytes of the hash map's key and value buffers (reserved for the whole capacity)."""
        return self.capacity * self.bytes_per_block

    def clear(self) -> None:
        self._grid = self._new_grid()

    def integrate(self, depth_m: np.ndarray, K: np.ndarray, T_cam_map: np.ndarray) -> VolumeIntegration:
        """Fuse one depth image (metres, 0 = no return) seen from ``T_cam_map`` (map to camera)."""
        cfg = self._config
        depth = o3d.t.geometry.Image(o3c.Tensor.from_numpy(np.ascontiguousarray(depth_m, dtype=np.float32)))
        intrinsic = o3c.Tensor.from_numpy(np.ascontiguousarray(K, dtype=np.float64))
        extrinsic = o3c.Tensor.from_numpy(np.ascontiguousarray(T_cam_map, dtype=np.float64))
        coords = self._grid.compute_unique_block_coordinates(
            depth, intrinsic, extrinsic, 1.0, cfg.depth_max_m, cfg.truncation_voxels
        ).numpy()
        coords = coords[np.lexsort(coords.T[::-1])]
        _, found = self._find(coords)
        room = self.budget - self.blocks_used
        new = np.flatnonzero(~found)
        dropped = 0
        if new.size > room:
            camera = -T_cam_map[:3, :3].T @ T_cam_map[:3, 3]
            centres = (coords[new] + 0.5) * self.block_size
            order = np.argsort(np.linalg.norm(centres - camera, axis=1), kind="stable")
            keep = np.zeros(len(coords), bool)
            keep[found] = True
            keep[new[order[: max(room, 0)]]] = True
            dropped = int(new.size - max(room, 0))
            coords = coords[keep]
        chunk = int(cfg.integration_chunk_blocks)
        for start in range(0, len(coords), chunk):
            part = o3c.Tensor.from_numpy(np.ascontiguousarray(coords[start : start + chunk]))
            self._grid.integrate(
                part, depth, intrinsic, extrinsic, 1.0, cfg.depth_max_m, cfg.truncation_voxels
            )
        return VolumeIntegration(len(coords), int(new.size) - dropped, dropped)

    def _find(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(keys) == 0:
            return np.zeros(0, np.int64), np.zeros(0, bool)
        buf, found = self._grid.hashmap().find(
            o3c.Tensor.from_numpy(np.ascontiguousarray(keys, dtype=np.int32))
        )
        return buf.numpy().astype(np.int64), found.numpy().astype(bool)

    def locate(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For map-frame points (N, 3): the buffer index and local index of the nearest voxel, and
        whether that voxel's block is allocated (buffer and local index are 0 where it is not)."""
        voxel = np.rint(points / self.voxel_size).astype(np.int64)
        key = np.floor_divide(voxel, self.res)
        local_xyz = voxel - key * self.res
        local = local_xyz[:, 0] + self.res * (local_xyz[:, 1] + self.res * local_xyz[:, 2])
        buf, ok = self._find(key)
        return np.where(ok, buf, 0), np.where(ok, local, 0), ok

    def voxel_centres(self, buf: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Map-frame centres (N, 3) of voxels given by buffer and local index."""
        keys = self.keys_of(buf)
        r = self.res
        local_xyz = np.stack([local % r, (local // r) % r, local // (r * r)], axis=1)
        return (keys.astype(np.int64) * r + local_xyz) * self.voxel_size

    def keys_of(self, buf: np.ndarray) -> np.ndarray:
        return self._grid.hashmap().key_tensor().numpy()[buf]

    def is_surface(self, buf: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Observed voxels within one voxel of the zero crossing (their centres lie on the surface)."""
        flat = buf * self.voxels_per_block + local
        tsdf = self._flat("tsdf")[flat]
        weight = self._flat("weight")[flat]
        return (weight > 0.0) & (np.abs(tsdf) * self._config.truncation_voxels <= 1.0)

    def surface_points(self) -> np.ndarray:
        """Centres of all surface voxels (for inspection and tests; the query path does not use it)."""
        buf = self.active_buffers()
        if buf.size == 0:
            return np.zeros((0, 3))
        b = np.repeat(buf, self.voxels_per_block)
        local = np.tile(np.arange(self.voxels_per_block), buf.size)
        keep = self.is_surface(b, local)
        return self.voxel_centres(b[keep], local[keep])

    def active_buffers(self) -> np.ndarray:
        """Buffer indices of allocated blocks, ordered by block coordinate (deterministic)."""
        buf = self._grid.hashmap().active_buf_indices().numpy().astype(np.int64)
        keys = self.keys_of(buf)
        return buf[np.lexsort(keys.T[::-1])]

    def _flat(self, name: str) -> np.ndarray:
        return self._grid.attribute(name).numpy().reshape(-1)

    def export_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(buffer indices, keys (n, 3) int32, tsdf (n, r^3), weight (n, r^3)) of all blocks, by key."""
        buf = self.active_buffers()
        v = self.voxels_per_block
        tsdf = self._flat("tsdf").reshape(-1, v)[buf]
        weight = self._flat("weight").reshape(-1, v)[buf]
        return buf, self.keys_of(buf).astype(np.int32), tsdf, weight

    def import_blocks(self, keys: np.ndarray, tsdf: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """Replace the volume by these blocks; returns their buffer indices."""
        if len(keys) > self.budget:
            raise ValueError(f"{len(keys)} blocks do not fit the block budget of {self.budget}")
        self.clear()
        if len(keys) == 0:
            return np.zeros(0, np.int64)
        buf_t, ok = self._grid.hashmap().activate(
            o3c.Tensor.from_numpy(np.ascontiguousarray(keys, dtype=np.int32))
        )
        if not ok.numpy().all():
            raise ValueError("the block coordinates contain duplicates")
        buf = buf_t.numpy().astype(np.int64)
        v = self.voxels_per_block
        self._flat("tsdf").reshape(-1, v)[buf] = tsdf
        self._flat("weight").reshape(-1, v)[buf] = weight
        return buf
