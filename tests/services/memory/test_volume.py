"""The TSDF volume: reconstruction accuracy on a known room, the block budget, lookups and import/export."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from sage.services.memory.config import TsdfConfig
from sage.services.memory.volume import TsdfVolume

from .conftest import SyntheticRoom, furnished_room, survey_poses

WIDTH, HEIGHT = 320, 240


def _observed_points(room: SyntheticRoom, poses: list[np.ndarray], K: np.ndarray) -> np.ndarray:
    """True surface points seen by the cameras (the rendered depth lifted to the map frame)."""
    out = []
    for T in poses:
        _, depth, _ = room.render(T, K, WIDTH, HEIGHT)
        rows, cols = np.nonzero((depth > 0) & (depth <= 5.0))
        d = depth[rows, cols]
        cam = np.stack(
            [(cols + 0.5 - K[0, 2]) / K[0, 0] * d, (rows + 0.5 - K[1, 2]) / K[1, 1] * d, d], axis=1
        )
        out.append(cam @ T[:3, :3].T + T[:3, 3])
    return np.concatenate(out)


def _distance_to_box_room(points: np.ndarray, room: SyntheticRoom) -> np.ndarray:
    """Distance of each point to the nearest surface of the room and its box objects."""
    lo, hi = room.room_lower, room.room_upper
    walls = np.min(np.stack([points - lo, hi - points], axis=0), axis=0).min(axis=1)
    best = np.abs(walls)
    for box in room.objects:
        b_lo, b_hi = np.array(box.lower), np.array(box.upper)
        outside = np.maximum(np.maximum(b_lo - points, points - b_hi), 0.0)
        inside = np.minimum(points - b_lo, b_hi - points).min(axis=1)
        distance = np.where((outside > 0).any(axis=1), np.linalg.norm(outside, axis=1), np.abs(inside))
        best = np.minimum(best, distance)
    return best


@pytest.mark.parametrize("voxel_size_m", [0.05, 0.03])
def test_known_room_is_reconstructed_within_a_voxel(voxel_size_m: float) -> None:
    room = furnished_room()
    K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
    volume = TsdfVolume(TsdfConfig(voxel_size_m=voxel_size_m, block_count=20_000), "CPU:0")
    poses = survey_poses()
    for T in poses:
        _, depth, _ = room.render(T, K, WIDTH, HEIGHT)
        depth[depth > 5.0] = 0.0
        volume.integrate(depth, K, np.linalg.inv(T))
    surface = volume.surface_points()
    assert len(surface) > 10_000
    # accuracy: surface voxel centres lie within a voxel of the true geometry; the few that do not sit
    # in narrow gaps seen only at grazing angles (behind the bed), and even those stay within the
    # truncation distance
    error = _distance_to_box_room(surface, room)
    assert np.median(error) <= 0.5 * voxel_size_m
    assert np.percentile(error, 99) <= voxel_size_m
    assert error.max() <= 4.0 * voxel_size_m + 1e-9
    # completeness: what the cameras saw has a surface voxel within a voxel
    seen = _observed_points(room, poses[::3], K)
    gap, _ = cKDTree(surface).query(seen)
    assert np.mean(gap <= voxel_size_m) >= 0.98


def test_block_budget_is_never_exceeded_and_the_map_does_not_grow() -> None:
    room = furnished_room()
    K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
    volume = TsdfVolume(TsdfConfig(block_count=200, integration_chunk_blocks=64), "CPU:0")
    capacity = volume.hash_capacity
    dropped = 0
    for T in survey_poses()[:8]:
        _, depth, _ = room.render(T, K, WIDTH, HEIGHT)
        result = volume.integrate(depth, K, np.linalg.inv(T))
        dropped += result.blocks_dropped
        assert volume.blocks_used <= 200
    assert volume.blocks_used == 200
    assert dropped > 0
    assert volume.hash_capacity == capacity == 200


def test_locate_finds_the_nearest_voxel_of_allocated_blocks() -> None:
    volume = TsdfVolume(TsdfConfig(voxel_size_m=0.05, block_count=64), "CPU:0")
    keys = np.array([[0, 0, 0], [-1, 2, 3]], np.int32)
    volume.import_blocks(keys, np.zeros((2, 512), np.float32), np.zeros((2, 512), np.float32))
    rng = np.random.default_rng(0)
    inside = np.concatenate(
        [rng.uniform(0.0, 0.37, (50, 3)), rng.uniform([-0.4, 0.8, 1.2], [-0.03, 1.17, 1.57], (50, 3))]
    )
    buf, local, ok = volume.locate(inside)
    assert ok.all()
    centres = volume.voxel_centres(buf, local)
    assert np.abs(centres - inside).max() <= 0.025 + 1e-9
    _, _, ok = volume.locate(np.array([[5.0, 5.0, 5.0]]))
    assert not ok.any()


def test_blocks_export_and_import_round_trip() -> None:
    room = furnished_room()
    K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
    volume = TsdfVolume(TsdfConfig(block_count=5_000), "CPU:0")
    for T in survey_poses()[:4]:
        _, depth, _ = room.render(T, K, WIDTH, HEIGHT)
        volume.integrate(depth, K, np.linalg.inv(T))
    _, keys, tsdf, weight = volume.export_blocks()
    copy = TsdfVolume(TsdfConfig(block_count=5_000), "CPU:0")
    copy.import_blocks(keys, tsdf, weight)
    _, keys2, tsdf2, weight2 = copy.export_blocks()
    np.testing.assert_array_equal(keys, keys2)
    np.testing.assert_array_equal(tsdf, tsdf2)
    np.testing.assert_array_equal(weight, weight2)
    np.testing.assert_array_equal(volume.surface_points(), copy.surface_points())


def test_import_beyond_the_budget_is_refused() -> None:
    volume = TsdfVolume(TsdfConfig(block_count=16), "CPU:0")
    keys = np.stack([np.arange(17), np.zeros(17), np.zeros(17)], axis=1).astype(np.int32)
    with pytest.raises(ValueError, match="block budget"):
        volume.import_blocks(keys, np.zeros((17, 512), np.float32), np.zeros((17, 512), np.float32))


def test_unknown_device_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="cannot create the TSDF volume on CUDA:0"):
        TsdfVolume(TsdfConfig(), "CUDA:0")


def test_the_compact_store_holds_what_open3ds_float32_grid_fuses() -> None:
    """Open3D integrates; the store keeps its TSDF to 1/32767 and its weights exactly, at 4 B a voxel."""
    import open3d as o3d
    import open3d.core as o3c

    room = furnished_room()
    K = SyntheticRoom.intrinsics(WIDTH, HEIGHT)
    config = TsdfConfig(block_count=5_000)
    volume = TsdfVolume(config, "CPU:0")
    grid = o3d.t.geometry.VoxelBlockGrid(
        ("tsdf", "weight"), (o3c.float32, o3c.float32), ((1,), (1,)), config.voxel_size_m, 8, 20_000
    )
    for T in survey_poses()[:6]:
        _, depth, _ = room.render(T, K, WIDTH, HEIGHT)
        extrinsic = np.linalg.inv(T)
        volume.integrate(depth, K, extrinsic)
        args = (o3d.t.geometry.Image(o3c.Tensor(depth)), o3c.Tensor(K), o3c.Tensor(extrinsic), 1.0, 5.0, 4.0)
        grid.integrate(grid.compute_unique_block_coordinates(*args), *args)
    _, keys, tsdf, weight = volume.export_blocks()
    buf, found = grid.hashmap().find(o3c.Tensor(keys))
    assert found.numpy().all() and len(keys) == grid.hashmap().size()
    reference_tsdf = grid.attribute("tsdf").numpy().reshape(-1, 512)[buf.numpy()]
    reference_weight = grid.attribute("weight").numpy().reshape(-1, 512)[buf.numpy()]
    np.testing.assert_array_equal(weight, reference_weight)
    observed = reference_weight > 0
    assert np.abs(tsdf - reference_tsdf)[observed].max() <= 1.0 / 32767.0  # rounding stays within a step
    assert volume.bytes_per_block == 512 * 4 + 12 <= 3_200
    assert volume.bytes_held == len(keys) * volume.bytes_per_block
