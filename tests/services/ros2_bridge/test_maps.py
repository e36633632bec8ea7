"""OccupancyGrid to ours: origin, row-major order and values kept; rotation and bad values refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros2_bridge_msgs import occupancy_grid

from sage.services.ros2_bridge.maps import occupancy_from_ros
from sage.services.ros2_bridge.rejection import RosInputError

GRID = np.array([[0, 100, -1], [0, 0, 50]], dtype=np.int8)


def test_origin_resolution_and_row_major_cells_are_kept() -> None:
    resolution, origin, data = occupancy_from_ros(occupancy_grid(3.0, GRID, 0.05, (-1.5, 2.0)), "map")
    assert (resolution, origin) == (pytest.approx(0.05), (-1.5, 2.0))
    np.testing.assert_array_equal(data, GRID)
    # ROS: cell (ix=2, iy=1) is data[1 * width + 2]; ours: data[iy, ix] from the same origin
    assert data[1, 2] == 50


def test_a_rotated_origin_is_refused_with_its_angle() -> None:
    with pytest.raises(RosInputError, match=r"rotated by 5\.730 deg .* zero origin rotation") as exc:
        occupancy_from_ros(occupancy_grid(0.0, GRID, 0.05, (0.0, 0.0), yaw=0.1), "map")
    assert exc.value.label == "rotated"


def test_values_sizes_and_frames_that_do_not_fit_are_refused() -> None:
    bad = GRID.copy()
    bad[0, 0] = -2
    with pytest.raises(RosInputError, match=r"values span \[-2, 100\]"):
        occupancy_from_ros(occupancy_grid(0.0, bad, 0.05, (0.0, 0.0)), "map")
    short = occupancy_grid(0.0, GRID, 0.05, (0.0, 0.0))
    short.data = short.data[:-1]
    with pytest.raises(RosInputError, match="5 cells, but width x height = 6"):
        occupancy_from_ros(short, "map")
    with pytest.raises(RosInputError, match="resolution nan"):
        occupancy_from_ros(occupancy_grid(0.0, GRID, math.nan, (0.0, 0.0)), "map")
    with pytest.raises(RosInputError, match=r"map in frame 'map', expected frames\.map 'world'"):
        occupancy_from_ros(occupancy_grid(0.0, GRID, 0.05, (0.0, 0.0)), "world")
