"""The distance-to-obstacle field and the Nav2-style inflation cost derived from it."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.obstacles import ObstacleField, inflation_cost


def test_inflation_cost_follows_nav2():
    d = np.array([0.0, 0.18, 0.28, 0.55, 0.56])
    # 1 inside the radius, 252/253 exp(-3 (d - 0.18)) out to 0.55 m, 0 beyond.
    expected = [1.0, 1.0, 252 / 253 * np.exp(-0.3), 252 / 253 * np.exp(-3 * 0.37), 0.0]
    assert inflation_cost(d, 0.18, 0.55, 3.0).tolist() == pytest.approx(expected)


def test_obstacle_field_is_updated_only_where_the_map_changed():
    geometry = GridGeometry(40, 40, 0.05, 0.0, 0.0)
    grid = np.zeros((40, 40), dtype=np.int8)
    grid[20, 20] = 100
    field = ObstacleField(horizon_m=0.3)
    assert field.update(grid, geometry) == (0, 39, 0, 39)
    assert field.distance_m is not None
    assert field.distance_m[20, 23] == pytest.approx(0.15)
    assert field.distance_m[0, 0] == pytest.approx(0.3)  # clamped at the horizon
    assert field.update(grid, geometry) is None
    grid[5, 5] = 100
    box = field.update(grid, geometry)
    assert box is not None and box[0] <= 5 <= box[1] and box[1] < 20
    assert field.distance_m[5, 7] == pytest.approx(0.1)
    assert field.distance_m[20, 23] == pytest.approx(0.15)


def test_obstacle_field_follows_a_growing_grid():
    small = GridGeometry(20, 20, 0.05, 0.0, 0.0)
    grid = np.zeros((20, 20), dtype=np.int8)
    grid[10, 10] = 100
    field = ObstacleField(horizon_m=0.3)
    field.update(grid, small)
    # The SLAM grid grows by 10 cells to the left and below: same obstacle, new indices.
    grown = GridGeometry(30, 30, 0.05, -0.5, -0.5)
    bigger = np.zeros((30, 30), dtype=np.int8)
    bigger[20, 20] = 100
    field.update(bigger, grown)
    assert field.distance_m is not None
    assert field.distance_m[20, 23] == pytest.approx(0.15)
    assert field.distance_m[0, 0] == pytest.approx(0.3)
