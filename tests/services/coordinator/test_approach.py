"""The ApproachPoseAdjustor: a safe free cell near the node, in sight of objects, facing the node."""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.approach import approach_pose
from sage.services.coordinator.obstacles import ObstacleField

RES = 0.05
GEOMETRY = GridGeometry(100, 100, RES, 0.0, 0.0)


def field_for(grid: np.ndarray) -> np.ndarray:
    field = ObstacleField(horizon_m=0.7)
    field.update(grid, GEOMETRY)
    assert field.distance_m is not None
    return field.distance_m


def test_object_approach_stops_on_the_near_side_facing_the_object():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[45:55, 60:70] = 100  # a bed, 0.5 m x 0.5 m, centred at (3.25, 2.5)
    target, robot = (3.25, 2.5), (0.5, 2.5)
    pose = approach_pose(grid, GEOMETRY, field_for(grid), target, robot, 0.6, 1.0, 0.25, "robot", True, 0.4)
    assert pose is not None
    assert 0.6 <= math.dist((pose.x_m, pose.y_m), target) <= 1.0
    assert pose.x_m < 3.0  # the side of the robot
    assert abs(math.atan2(target[1] - pose.y_m, target[0] - pose.x_m) - pose.yaw_rad) < 1e-12


def test_cells_without_clearance_or_sight_are_rejected():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[:, 50] = 100  # a wall at x = 2.50 to 2.55 m
    grid[50, 52] = 100  # a small object just behind it, centred at (2.625, 2.525)
    target = (2.625, 2.525)
    # Seen from the robot's side (x < 2.5) the wall, 0.075 m before the target, blocks every line of
    # sight (only the last 0.06 m are ignored as the object's own cell): the pose is on the far side.
    pose = approach_pose(
        grid, GEOMETRY, field_for(grid), target, (0.5, 2.5), 0.6, 1.0, 0.25, "robot", True, 0.06
    )
    assert pose is not None and pose.x_m > 2.65
    enclosed = np.full(GEOMETRY.shape, 100, dtype=np.int8)
    enclosed[45:55, 45:55] = 0  # 0.5 m square: no cell has 0.25 m clearance
    distance = field_for(enclosed)
    assert (
        approach_pose(
            enclosed, GEOMETRY, distance, (2.5, 2.5), (2.5, 2.5), 0.6, 1.0, 0.25, "robot", True, 0.3
        )
        is None
    )


def test_frontier_goals_move_to_the_nearest_safe_cell():
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[:, 60] = 100
    target = (3.0, 2.5)  # 0.025 m from the wall: no clearance there
    pose = approach_pose(
        grid, GEOMETRY, field_for(grid), target, (0.5, 2.5), 0.0, 1.5, 0.25, "target", False, 0.0
    )
    assert pose is not None
    # The wall cell's centre is x = 3.025; the nearest cell with 0.25 m clearance (centre to centre) is
    # 5 cells to its left, x = 2.775, on either of the two rows that touch y = 2.5.
    assert (
        math.isclose(pose.x_m, 2.775, abs_tol=1e-9)
        and min(abs(pose.y_m - 2.475), abs(pose.y_m - 2.525)) < 1e-9
    )
