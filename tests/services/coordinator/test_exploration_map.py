"""The exploration map: values, incremental casting versus a rebuild, resets, grid changes, inflation."""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import ExplorationMapConfig
from sage.services.coordinator.exploration_map import ExplorationMap, explored_values, inflated_values
from sage.services.coordinator.obstacles import ObstacleField
from sage.services.coordinator.visibility import VisibilityCaster

RES = 0.05
GEOMETRY = GridGeometry(120, 160, RES, 0.0, 0.0)
CASTER = VisibilityCaster(RES, 7.0)


def cluttered_grid(seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[:2, :] = grid[-2:, :] = grid[:, :2] = grid[:, -2:] = 100
    for _ in range(25):
        r, c = rng.integers(5, 110), rng.integers(5, 150)
        grid[r : r + 6, c : c + 4] = 100
    grid[60:80, 100:110] = -1  # a patch the lidar never mapped
    return grid


def new_map(**overrides: object) -> ExplorationMap:
    emap = ExplorationMap(ExplorationMapConfig(**overrides), 79.0)  # type: ignore[arg-type]
    emap.set_geometry(GEOMETRY)
    return emap


def test_values_come_from_the_slam_grid_where_the_camera_looked():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[:, 100] = 100
    grid[50:70, 60:70] = -1
    emap = new_map(footprint_radius_m=0.0)
    emap.record_pose(1.025, 3.025, 0.0)  # cell (60, 20), looking along +x
    emap.cast_pending(grid, CASTER)
    explored = emap.grid(grid)
    assert explored[60, 40] == 0  # free and in view
    assert explored[60, 100] == 100  # the wall the rays stopped at
    assert explored[60, 120] == -1  # behind the wall
    assert explored[60, 65] == -1  # in view, but unknown in the SLAM map
    assert explored[60, 10] == -1  # behind the camera
    assert explored[60, 20] == 0  # the camera's own cell


def test_the_footprint_around_each_pose_counts_as_explored():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    emap = new_map(footprint_radius_m=0.5)
    emap.record_pose(3.025, 3.025, 0.0)
    emap.cast_pending(grid, CASTER)
    explored = emap.grid(grid)
    assert explored[60, 52] == 0  # 0.4 m behind the camera
    assert explored[60, 48] == -1  # 0.6 m behind


def test_incremental_casting_equals_a_rebuild_from_the_recorded_poses():
    grid = cluttered_grid()
    emap = new_map()
    rng = np.random.default_rng(0)
    for _ in range(30):
        emap.record_pose(rng.uniform(0.5, 7.5), rng.uniform(0.5, 5.5), rng.uniform(-math.pi, math.pi))
        emap.cast_pending(grid, CASTER)  # one pose at a time, as the ticks come
    incremental = emap.grid(grid).copy()
    box = emap.seen_box
    emap.rebuild(grid, CASTER)
    assert np.array_equal(emap.grid(grid), incremental)
    assert emap.seen_box == box
    assert (incremental == 0).sum() > 1000


def test_reset_clears_poses_and_map():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    emap = new_map()
    emap.record_pose(2.0, 2.0, 0.0)
    emap.cast_pending(grid, CASTER)
    emap.take_changed()
    seen_box = emap.seen_box
    emap.reset()
    assert emap.poses == [] and emap.seen_box is None
    assert (emap.grid(grid) == -1).all()
    assert emap.take_changed() == seen_box  # where frontiers have to be redone
    assert emap.take_changed() is None


def test_changed_boxes_cover_every_newly_seen_cell():
    grid = cluttered_grid()
    emap = new_map()
    emap.take_changed()
    before = emap.seen.copy() if emap.seen is not None else None
    emap.record_pose(2.0, 3.0, 0.4)
    emap.record_pose(4.0, 3.0, -2.0)
    emap.cast_pending(grid, CASTER)
    box = emap.take_changed()
    assert box is not None and before is not None and emap.seen is not None
    r0, r1, c0, c1 = box
    outside = emap.seen.copy()
    outside[r0 : r1 + 1, c0 : c1 + 1] = before[r0 : r1 + 1, c0 : c1 + 1]
    assert np.array_equal(outside, before)


def test_poses_are_recorded_only_after_enough_motion():
    emap = new_map(pose_min_translation_m=0.05, pose_min_rotation_deg=5.0)
    assert emap.record_pose(1.0, 1.0, 0.0)
    assert not emap.record_pose(1.03, 1.0, 0.05)  # 3 cm, 2.9 deg
    assert emap.record_pose(1.06, 1.0, 0.0)  # 6 cm from the last recorded pose
    assert emap.record_pose(1.06, 1.0, math.radians(6.0))
    assert len(emap.poses) == 3


def test_a_growing_slam_grid_keeps_what_was_seen():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    emap = new_map()
    emap.record_pose(2.0, 2.0, 0.3)
    emap.cast_pending(grid, CASTER)
    before = emap.grid(grid)
    # 10 more cells on the left and 20 below: origin moves by (-0.5, -1.0) m.
    grown = GridGeometry(GEOMETRY.rows + 20, GEOMETRY.cols + 10, RES, -0.5, -1.0)
    emap.set_geometry(grown)
    bigger = np.zeros(grown.shape, dtype=np.int8)
    after = emap.grid(bigger)
    assert np.array_equal(after[20:, 10:], before)
    assert (after[:20, :] == -1).all() and (after[:, :10] == -1).all()
    assert emap.seen_box is not None and emap.seen_box[0] >= 20


def test_inflation_closes_passages_narrower_than_the_robot():
    grid = np.zeros((60, 60), dtype=np.int8)
    grid[:, 10] = 100
    grid[:, 19] = 100  # 8 free cells (0.40 m) between the two walls
    grid[:, 40] = 100  # 1.0 m free to the next wall
    geometry = GridGeometry(60, 60, RES, 0.0, 0.0)
    field = ObstacleField(horizon_m=0.6)
    field.update(grid, geometry)
    assert field.distance_m is not None
    explored = explored_values(grid, np.ones(grid.shape, dtype=bool))
    inflated = inflated_values(explored, field.distance_m, inflation_radius_m=0.25)
    assert (inflated[:, 11:19] == 100).all()  # every cell of the narrow passage is within 0.25 m of a wall
    assert (inflated[:, 25:35] == 0).all()  # the middle of the wide one stays free
    assert (explored[:, 11:19] == 0).all()  # the exploration map itself is untouched
