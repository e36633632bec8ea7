"""2D lidar ranges and the log-odds mapper: seen space free or occupied, unseen space unknown."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry
from sage.common.scene import Scene
from sage.services.sim.config import LidarConfig, MappingConfig
from sage.services.sim.lidar import Lidar2D
from sage.services.sim.mapping import LogOddsMapper
from sage.services.sim.raycast import SceneRaycaster


@pytest.fixture
def room_with_box(room_scene, make_box):
    """Room 6 x 4 m (inner wall surfaces at x 0.05 / 5.95, y 0.05 / 3.95), a 0.4 m box at (4.5, 2)."""
    return room_scene(width=6.0, height=4.0, objects=[make_box(1, 4.5, 2.0, (0.4, 0.4, 1.0))])


def _grid(scene: Scene) -> GridGeometry:
    lo, hi = scene.bounds_xy()
    return GridGeometry.covering(lo, hi, 0.05, 1.0)


def _beam(lidar: Lidar2D, angle: float) -> int:
    return int(np.argmin(np.abs(np.angle(np.exp(1j * (lidar.angles - angle))))))


def test_ranges_match_the_walls(room_scene) -> None:
    lidar = Lidar2D(SceneRaycaster(room_scene()), LidarConfig())
    ranges = lidar.scan((3.0, 2.0, 0.0))
    assert ranges.shape == (360,) and ranges.dtype == np.float32
    assert ranges[_beam(lidar, 0.0)] == pytest.approx(2.95, abs=1e-4)
    assert ranges[_beam(lidar, math.pi / 2)] == pytest.approx(1.95, abs=1e-4)
    turned = lidar.scan((3.0, 2.0, math.pi / 2))
    assert turned[_beam(lidar, 0.0)] == pytest.approx(1.95, abs=1e-4)


def test_no_return_beyond_range_is_inf(room_scene) -> None:
    lidar = Lidar2D(SceneRaycaster(room_scene()), LidarConfig(max_range_m=2.0))
    ranges = lidar.scan((3.0, 2.0, 0.0))
    assert math.isinf(ranges[_beam(lidar, 0.0)])
    assert ranges[_beam(lidar, math.pi / 2)] == pytest.approx(1.95, abs=1e-4)


def _mapped(scene, pose, lidar_config: LidarConfig | None = None) -> tuple[np.ndarray, GridGeometry]:
    lidar = Lidar2D(SceneRaycaster(scene), lidar_config or LidarConfig())
    grid = _grid(scene)
    mapper = LogOddsMapper(grid, MappingConfig())
    mapper.integrate(lidar.scan(pose), lidar.angles, pose, lidar.config.max_range_m)
    return mapper.occupancy(), grid


def _at(occupancy: np.ndarray, grid: GridGeometry, x: float, y: float) -> int:
    iy, ix = grid.to_cell(x, y)
    return int(occupancy[iy, ix])


def test_one_scan_marks_seen_space_and_leaves_the_rest_unknown(room_with_box) -> None:
    occupancy, grid = _mapped(room_with_box, (2.0, 2.0, 0.0))
    assert occupancy.dtype == np.int8 and set(np.unique(occupancy)) <= {UNKNOWN, FREE, OCCUPIED}
    assert _at(occupancy, grid, 2.0, 2.0) == FREE  # under the robot
    assert _at(occupancy, grid, 3.5, 2.0) == FREE  # between robot and box
    assert _at(occupancy, grid, 1.0, 3.0) == FREE
    assert _at(occupancy, grid, 4.31, 2.0) == OCCUPIED  # the box's near face (x = 4.3)
    assert _at(occupancy, grid, 0.01, 2.0) == OCCUPIED  # the wall's inner surface (x = 0.05)
    assert _at(occupancy, grid, 5.5, 2.0) == UNKNOWN  # in the box's shadow
    assert _at(occupancy, grid, -0.5, 2.0) == UNKNOWN  # outside the walls
    assert _at(occupancy, grid, 3.0, 5.0) == UNKNOWN


def test_the_map_fills_in_from_a_second_view(room_with_box) -> None:
    lidar = Lidar2D(SceneRaycaster(room_with_box), LidarConfig())
    grid = _grid(room_with_box)
    mapper = LogOddsMapper(grid, MappingConfig())
    for pose in ((2.0, 2.0, 0.0), (5.5, 3.0, 0.0)):
        mapper.integrate(lidar.scan(pose), lidar.angles, pose, 10.0)
    occupancy = mapper.occupancy()
    assert _at(occupancy, grid, 5.5, 2.0) == FREE
    assert _at(occupancy, grid, 4.69, 2.0) == OCCUPIED  # the box's far face, now seen
    assert mapper.scans == 2
    mapper.reset()
    assert (mapper.occupancy() == UNKNOWN).all() and mapper.scans == 0


def test_log_odds_stay_clamped(room_scene) -> None:
    lidar = Lidar2D(SceneRaycaster(room_scene()), LidarConfig())
    grid = _grid(room_scene())
    config = MappingConfig()
    mapper = LogOddsMapper(grid, config)
    for _ in range(20):
        mapper.integrate(lidar.scan((3.0, 2.0, 0.0)), lidar.angles, (3.0, 2.0, 0.0), 10.0)
    assert mapper.log_odds.max() == pytest.approx(config.log_odds_max)
    assert mapper.log_odds.min() == pytest.approx(config.log_odds_min)


def test_bad_scans_are_refused(room_scene) -> None:
    grid = _grid(room_scene())
    mapper = LogOddsMapper(grid, MappingConfig())
    with pytest.raises(ValueError, match="equal-length"):
        mapper.integrate(np.ones(3), np.zeros(4), (0.0, 0.0, 0.0), 10.0)
    with pytest.raises(ValueError, match="must not be NaN"):
        mapper.integrate(np.array([np.nan]), np.zeros(1), (0.0, 0.0, 0.0), 10.0)


def test_mapping_config_is_checked() -> None:
    with pytest.raises(ValueError, match="within \\[log_odds_min, log_odds_max\\]"):
        MappingConfig(log_odds_hit=5.0, log_odds_max=3.0)
