"""One visibility cast per pose for every map: reach, filtering, reuse, and what it changed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.bench.coordinator import building, serpentine
from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.observations import SimilarityObservation
from sage.services.coordinator.visibility import SharedVisibility, VisibilityCaster, VisibleCells

RES = 0.05
HFOV = math.radians(79.0)


def cluttered(n: int, seed: int) -> np.ndarray:
    """Random clutter (occupied, unknown) on a free grid: many occluders, many ray hits."""
    rng = np.random.default_rng(seed)
    grid = np.zeros((n, n), dtype=np.int8)
    grid[rng.random((n, n)) < 0.01] = 100
    grid[rng.random((n, n)) < 0.1] = -1
    return grid


def as_dict(cells: VisibleCells) -> dict[tuple[int, int], tuple[float, float]]:
    keys = list(zip(cells.rows.tolist(), cells.cols.tolist(), strict=True))
    assert len(set(keys)) == len(keys), "a cell appears twice"
    return dict(zip(keys, zip(cells.range_m.tolist(), cells.bearing_rad.tolist(), strict=True), strict=True))


@pytest.mark.parametrize("seed", range(6))
def test_a_shorter_range_gives_exactly_the_cast_to_that_range(seed):
    rng = np.random.default_rng(seed)
    grid = cluttered(260, seed)
    geometry = GridGeometry(260, 260, RES, 0.0, 0.0)
    caster = VisibilityCaster(RES, 10.0)
    for _ in range(8):
        x, y = rng.uniform(0.0, 13.0, size=2)
        yaw = float(rng.uniform(-4.0, 4.0))
        full = caster.cast(grid, geometry, x, y, yaw, HFOV, 10.0)
        for range_m in (3.5, 7.0, float(rng.uniform(0.3, 9.9))):
            direct = caster.cast(grid, geometry, x, y, yaw, HFOV, range_m)
            assert as_dict(full.within(range_m)) == as_dict(direct)


def test_reach_is_the_nearest_ray_sample_for_occupied_cells_and_the_distance_otherwise():
    grid = np.zeros((80, 80), dtype=np.int8)
    grid[:, 50] = 100  # a wall 1 m ahead of a robot in column 30
    geometry = GridGeometry(80, 80, RES, 0.0, 0.0)
    cells = VisibilityCaster(RES, 3.0).cast(grid, geometry, 1.525, 2.025, 0.0, HFOV, 3.0)
    wall = cells.cols == 50
    assert wall.any() and (cells.cols <= 50).all()
    assert np.all(cells.reach_m[~wall] == cells.range_m[~wall])
    assert np.all(cells.reach_m[wall] <= cells.range_m[wall] + 0.5 * RES)
    assert cells.reach_m[0] == 0.0 and cells.range_m[0] == 0.0


def test_a_map_with_a_narrower_view_keeps_only_the_cells_inside_it():
    grid = cluttered(200, 7)
    geometry = GridGeometry(200, 200, RES, 0.0, 0.0)
    shared = SharedVisibility(RES, 10.0, HFOV)
    narrow = shared.cast(grid, geometry, 5.0, 5.0, 0.3, math.radians(70.0), 3.5)
    assert np.all(np.abs(narrow.bearing_rad) <= math.radians(35.0))
    assert np.all(narrow.reach_m <= 3.5)
    direct = VisibilityCaster(RES, 10.0).cast(grid, geometry, 5.0, 5.0, 0.3, math.radians(70.0), 3.5)
    inside = np.abs(direct.bearing_rad) <= math.radians(35.0)
    # the same cells as a direct cast, but for occupied cells hit only by rays outside the narrower view
    direct_cells = set(zip(direct.rows[inside].tolist(), direct.cols[inside].tolist(), strict=True))
    shared_cells = set(zip(narrow.rows.tolist(), narrow.cols.tolist(), strict=True))
    assert all(grid[r, c] == 100 for r, c in shared_cells ^ direct_cells)


def test_a_pose_is_cast_once_and_a_heading_off_by_rounding_reuses_it_with_its_own_bearings():
    grid = cluttered(200, 3)
    geometry = GridGeometry(200, 200, RES, 0.0, 0.0)
    shared = SharedVisibility(RES, 10.0, HFOV)
    yaw = 0.7
    shared.cast(grid, geometry, 5.0, 5.0, yaw, HFOV, 10.0)
    yaw_camera = math.atan2(math.sin(yaw), math.cos(yaw)) + 1e-15  # as T_map_cam gives it back
    again = shared.cast(grid, geometry, 5.01, 5.01, yaw_camera, HFOV, 7.0)  # same cell
    assert (shared.casts, shared.reuses) == (1, 1)
    direct = VisibilityCaster(RES, 10.0).cast(grid, geometry, 5.0, 5.0, yaw_camera, HFOV, 7.0)
    assert as_dict(again) == as_dict(direct)

    shared.cast(grid, geometry, 5.0, 5.0, yaw + 1e-6, HFOV, 10.0)  # a different heading
    shared.cast(grid, geometry, 5.3, 5.0, yaw, HFOV, 10.0)  # a different cell
    shared.cast(grid.copy(), geometry, 5.0, 5.0, yaw, HFOV, 10.0)  # another grid (even if equal)
    assert shared.casts == 4
    with pytest.raises(ValueError, match="exceeds"):
        shared.cast(grid, geometry, 5.0, 5.0, yaw, math.radians(90.0), 3.0)
    with pytest.raises(ValueError, match="exceeds"):
        shared.cast(grid, geometry, 5.0, 5.0, yaw, HFOV, 12.0)


def test_the_coordinator_casts_once_per_pose_for_all_its_maps():
    core = CoordinatorCore(CoordinatorConfig())
    grid = building(20.0, 0)
    core.on_occupancy(grid, RES, (0.0, 0.0))
    core.start_task("t", "bed", "a door leading to a bedroom", time_limit_s=1e6, now_s=0.0)
    poses = serpentine(20.0, 30, 0.5, 0.1)
    rng = np.random.default_rng(0)
    for i, (x, y, yaw) in enumerate(poses):
        now = round((i + 1) * 0.1, 6)
        core.on_pose(x, y, yaw, now)
        if i % 5 == 0:  # the map is published again, unchanged: the casts made on it stay valid
            core.on_occupancy(grid, RES, (0.0, 0.0))
        core.on_similarity(SimilarityObservation.facing(rng.uniform(0.2, 0.4, size=2), x, y, yaw, now))
        core.tick(now)
    shared = core.world.visibility()
    # value map, exploration map and relevance maps: one cast per pose, the other two reuse it
    assert shared.casts == len(poses)
    assert shared.reuses >= len(poses)


def test_against_the_separate_casts_it_replaced_few_cells_differ():
    """The exploration (7 m) and relevance (3.5 m) maps now use the 10 m cast's rays, one cell wide at
    10 m instead of at their own range: a finer fan, which changes a few cells at occlusion edges."""
    grid = building(20.0, 0)
    geometry = GridGeometry(400, 400, RES, 0.0, 0.0)
    shared = SharedVisibility(RES, 10.0, HFOV)
    own = VisibilityCaster(RES, 7.0)
    differ = total = 0
    for x, y, yaw in serpentine(20.0, 300, 0.5, 0.1)[::10]:
        a = as_dict(shared.cast(grid, geometry, x, y, yaw, HFOV, 7.0))
        b = as_dict(own.cast(grid, geometry, x, y, yaw, HFOV, 7.0))
        differ += len(a.keys() ^ b.keys())
        total += len(a.keys() | b.keys())
        assert all(a[k] == b[k] for k in a.keys() & b.keys())
    assert 0 < differ < 0.01 * total
