"""Vectorised ray casting: the field of view, the range, occlusion and the grid border."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.visibility import VisibilityCaster

RES = 0.1
GEOMETRY = GridGeometry(60, 60, RES, 0.0, 0.0)


def seen(cells) -> set[tuple[int, int]]:
    return set(zip(cells.rows.tolist(), cells.cols.tolist(), strict=True))


@pytest.mark.parametrize("yaw", [0.0, 1.0, math.pi - 0.1, -2.5])
def test_empty_grid_gives_exactly_the_sector(yaw):
    caster = VisibilityCaster(RES, 3.0)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    cells = caster.cast(grid, GEOMETRY, 3.05, 3.05, yaw, math.radians(79.0), 2.5)
    # Brute force over the grid: cells whose centre is within range and within +-39.5 deg of yaw.
    rows, cols = np.mgrid[0:60, 0:60]
    dr, dc = rows - 30, cols - 30
    dist = np.hypot(dr, dc) * RES
    bearing = np.abs(wrap_angle(np.arctan2(dr, dc) - yaw))
    inside = (dist <= 2.5) & (bearing <= math.radians(39.5)) & (dist > 0)
    expected = set(zip(rows[inside].tolist(), cols[inside].tolist(), strict=True)) | {(30, 30)}
    assert seen(cells) == expected
    assert cells.count == len(expected)  # no duplicates
    assert cells.range_m.max() <= 2.5 + 1e-9
    assert np.abs(cells.bearing_rad).max() <= math.radians(39.5) + 1e-9


def test_a_wall_hides_what_is_behind_it():
    caster = VisibilityCaster(RES, 5.0)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[:, 40] = 100
    cells = caster.cast(grid, GEOMETRY, 1.05, 3.05, 0.0, math.radians(79.0), 5.0)
    visible = seen(cells)
    assert all(c <= 40 for _, c in visible)  # nothing behind the wall
    assert (30, 40) in visible  # the wall cell straight ahead is seen
    assert (30, 39) in visible
    assert cells.range_m[0] == 0.0 and (cells.rows[0], cells.cols[0]) == (30, 10)


def test_rays_stop_at_the_grid_border_and_outside_poses_see_nothing():
    caster = VisibilityCaster(RES, 5.0)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    cells = caster.cast(grid, GEOMETRY, 5.85, 3.05, 0.0, math.radians(79.0), 5.0)
    assert cells.cols.max() == 59
    assert caster.cast(grid, GEOMETRY, -1.0, 3.0, 0.0, math.radians(79.0), 5.0).count == 0


def test_the_sensor_cell_itself_does_not_block():
    caster = VisibilityCaster(RES, 3.0)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    grid[30, 30] = 100  # the robot stands on a cell the SLAM map calls occupied
    cells = caster.cast(grid, GEOMETRY, 3.05, 3.05, 0.0, math.radians(60.0), 2.0)
    assert (30, 45) in seen(cells)


def test_range_and_resolution_are_checked():
    caster = VisibilityCaster(RES, 3.0)
    grid = np.zeros(GEOMETRY.shape, dtype=np.int8)
    with pytest.raises(ValueError, match="exceeds"):
        caster.cast(grid, GEOMETRY, 3.0, 3.0, 0.0, 1.0, 4.0)
    with pytest.raises(ValueError, match="resolution"):
        caster.cast(grid, GridGeometry(60, 60, 0.05, 0.0, 0.0), 3.0, 3.0, 0.0, 1.0, 2.0)
