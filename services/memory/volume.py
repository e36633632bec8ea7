"""The TSDF volume: Open3D's TSDF integration over a compact block store that never exceeds its budget.

Open3D 0.20's ``VoxelBlockGrid`` integrates without a colour attribute only with float32 ``tsdf`` and
float32 ``weight`` (a uint16 weight needs a colour attribute, which costs more than it saves), i.e. 8
bytes per voxel. The memory keeps its blocks at 4 bytes per voxel instead: an Open3D hash map (block
coordinate to buffer index, on the host, whatever the integration device) holds per block the TSDF as int16 (signed distance over the
truncation distance, in [-1, 1], in steps of 1/32767) and the weight as uint16 (Open3D adds 1 per
observation, so weights are whole numbers; they saturate at 65535). Each keyframe, the blocks it
touches are copied into a small scratch ``VoxelBlockGrid`` on the configured device, fused there by
Open3D's own ``integrate`` and written back. Copying costs a few milliseconds per keyframe; the
quantisation step (3e-5 of the truncation distance) is far below the sensor noise. Colour is not
stored; the memory needs geometry and semantics, not appearance.

Two details of Open3D shape this class. Its hash map grows (doubling its memory) whenever
``size + len(keys) > capacity`` on activation, even when every key already exists, so the store
activates only new blocks that fit the budget, and the scratch grid gets at most
``integration_chunk_blocks`` blocks at a time into twice that capacity: neither ever rehashes.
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

TSDF_STEPS = 32767.0  # int16 steps per unit of normalised TSDF
MAX_WEIGHT = np.iinfo(np.uint16).max
BYTES_PER_VOXEL = 4  # int16 tsdf + uint16 weight
BYTES_PER_KEY = 12  # int32 x 3 block coordinate


@dataclass(frozen=True)
class VolumeIntegration:
    """What one integration did to the volume."""

    blocks_touched: int
    blocks_new: int
    blocks_dropped: int


class TsdfVolume:
    """A budgeted compact block store, fused by Open3D, with vectorised point-to-voxel lookups."""

    def __init__(self, config: TsdfConfig, device: str) -> None:
        self._config = config
        self._device = o3c.Device(device)
        self._on_cpu = self._device.get_type() == o3c.Device.DeviceType.CPU
        self.res = int(config.block_resolution_voxels)
        self.voxels_per_block = self.res**3
        self.voxel_size = float(config.voxel_size_m)
        self.block_size = self.voxel_size * self.res
        self.budget = int(config.block_count)
        self.capacity = self.budget
        self._chunk = int(config.integration_chunk_blocks)
        self._scratch = self._new_scratch()
        self._store = self._new_store()

    def _new_scratch(self) -> o3d.t.geometry.VoxelBlockGrid:
        try:
            return o3d.t.geometry.VoxelBlockGrid(
                ("tsdf", "weight"),
                (o3c.float32, o3c.float32),
                (o3c.SizeVector([1]), o3c.SizeVector([1])),
                self.voxel_size,
                self.res,
                2 * self._chunk,
                self._device,
            )
        except RuntimeError as exc:
            raise ValueError(f"cannot create the TSDF volume on {self._device}: {exc}") from exc

    def _new_store(self) -> o3c.HashMap:
        v = self.voxels_per_block
        store = o3c.HashMap(
            self.capacity,
            o3c.int32,
            o3c.SizeVector([3]),
            [o3c.int16, o3c.uint16],
            [o3c.SizeVector([v]), o3c.SizeVector([v])],
            o3c.Device("CPU:0"),
        )
        self._tsdf = store.value_tensor(0).numpy()  # views of the store's buffers
        self._weight = store.value_tensor(1).numpy()
        return store

    @property
    def device(self) -> str:
        return str(self._device)

    @property
    def blocks_used(self) -> int:
        return int(self._store.size())

    @property
    def hash_capacity(self) -> int:
        """Blocks the store's hash map has room for (stays ``capacity``: the map never rehashes)."""
        return int(self._store.capacity())

    @property
    def bytes_per_block(self) -> int:
        return self.voxels_per_block * BYTES_PER_VOXEL + BYTES_PER_KEY

    @property
    def bytes_held(self) -> int:
        """Bytes of the blocks in use (the store reserves ``capacity`` blocks at start)."""
        return self.blocks_used * self.bytes_per_block

    def clear(self) -> None:
        self._store = self._new_store()

    def integrate(self, depth_m: np.ndarray, K: np.ndarray, T_cam_map: np.ndarray) -> VolumeIntegration:
        """Fuse one depth image (metres, 0 = no return) seen from ``T_cam_map`` (map to camera)."""
        cfg = self._config
        depth = o3d.t.geometry.Image(self._on_device(depth_m.astype(np.float32, copy=False)))
        intrinsic = o3c.Tensor.from_numpy(np.ascontiguousarray(K, dtype=np.float64))
        extrinsic = o3c.Tensor.from_numpy(np.ascontiguousarray(T_cam_map, dtype=np.float64))
        coords = self._scratch.compute_unique_block_coordinates(
            depth, intrinsic, extrinsic, 1.0, cfg.depth_max_m, cfg.truncation_voxels
        )
        coords = coords.cpu().numpy()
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
        self._activate(coords[~self._find(coords)[1]])
        for start in range(0, len(coords), self._chunk):
            self._fuse(np.ascontiguousarray(coords[start : start + self._chunk]), depth, intrinsic, extrinsic)
        return VolumeIntegration(len(coords), int(new.size) - dropped, dropped)

    def _activate(self, keys: np.ndarray) -> np.ndarray:
        """Allocate empty (unobserved) blocks ``keys`` in the store; returns their buffer indices."""
        if len(keys) == 0:
            return np.zeros(0, np.int64)
        buf_t, ok = self._store.activate(o3c.Tensor.from_numpy(np.ascontiguousarray(keys, dtype=np.int32)))
        if not ok.numpy().all():
            raise ValueError("the block coordinates contain duplicates")
        buf = buf_t.numpy().astype(np.int64)
        self._tsdf[buf] = 0
        self._weight[buf] = 0
        return buf

    def _fuse(
        self, keys: np.ndarray, depth: o3d.t.geometry.Image, intrinsic: o3c.Tensor, extrinsic: o3c.Tensor
    ) -> None:
        """Open3D's integration of allocated blocks ``keys``: store to scratch grid, integrate, back."""
        cfg = self._config
        buf, _ = self._find(keys)
        keys_t = o3c.Tensor.from_numpy(keys).to(self._device)
        table = self._scratch.hashmap()
        rows, _ = table.activate(keys_t)
        rows = rows.to(o3c.int64)
        self._set_rows("tsdf", rows, self._tsdf[buf] / np.float32(TSDF_STEPS))
        self._set_rows("weight", rows, self._weight[buf].astype(np.float32))
        self._scratch.integrate(
            keys_t, depth, intrinsic, extrinsic, 1.0, cfg.depth_max_m, cfg.truncation_voxels
        )
        self._tsdf[buf] = _quantise_tsdf(self._get_rows("tsdf", rows))
        self._weight[buf] = np.minimum(self._get_rows("weight", rows), MAX_WEIGHT).astype(np.uint16)
        table.erase(keys_t)

    def _scratch_table(self, name: str) -> o3c.Tensor:
        """The scratch grid's attribute ``name`` as a (capacity, r^3) view."""
        values = self._scratch.attribute(name)
        return values.reshape(o3c.SizeVector([values.shape[0], self.voxels_per_block]))

    def _set_rows(self, name: str, rows: o3c.Tensor, values: np.ndarray) -> None:
        table = self._scratch_table(name)
        if self._on_cpu:  # Open3D's CPU tensor indexing is element-wise, 10x to 30x slower than numpy's
            table.numpy()[rows.numpy()] = values
        else:
            table[rows] = self._on_device(values)

    def _get_rows(self, name: str, rows: o3c.Tensor) -> np.ndarray:
        table = self._scratch_table(name)
        return table.numpy()[rows.numpy()] if self._on_cpu else table[rows].cpu().numpy()

    def _on_device(self, values: np.ndarray) -> o3c.Tensor:
        return o3c.Tensor.from_numpy(np.ascontiguousarray(values)).to(self._device)

    def _find(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if len(keys) == 0:
            return np.zeros(0, np.int64), np.zeros(0, bool)
        buf, found = self._store.find(o3c.Tensor.from_numpy(np.ascontiguousarray(keys, dtype=np.int32)))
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
        return self._store.key_tensor().numpy()[buf]

    def is_surface(self, buf: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Observed voxels within one voxel of the zero crossing (their centres lie on the surface)."""
        tsdf = self._tsdf[buf, local] / np.float32(TSDF_STEPS)
        weight = self._weight[buf, local]
        return (weight > 0) & (np.abs(tsdf) * self._config.truncation_voxels <= 1.0)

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
        buf = self._store.active_buf_indices().numpy().astype(np.int64)
        keys = self.keys_of(buf)
        return buf[np.lexsort(keys.T[::-1])]

    def export_blocks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(buffer indices, keys (n, 3) int32, tsdf (n, r^3), weight (n, r^3)) of all blocks, by key.

        TSDF and weight are float32, the snapshot format's (the values are the stored ones exactly)."""
        buf = self.active_buffers()
        tsdf = self._tsdf[buf] / np.float32(TSDF_STEPS)
        return buf, self.keys_of(buf).astype(np.int32), tsdf, self._weight[buf].astype(np.float32)

    def import_blocks(self, keys: np.ndarray, tsdf: np.ndarray, weight: np.ndarray) -> np.ndarray:
        """Replace the volume by these blocks; returns their buffer indices."""
        if len(keys) > self.budget:
            raise ValueError(f"{len(keys)} blocks do not fit the block budget of {self.budget}")
        self.clear()
        buf = self._activate(keys)
        self._tsdf[buf] = _quantise_tsdf(tsdf)
        self._weight[buf] = np.clip(np.rint(weight), 0, MAX_WEIGHT).astype(np.uint16)
        return buf


def _quantise_tsdf(tsdf: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(tsdf, -1.0, 1.0) * TSDF_STEPS).astype(np.int16)
