"""The baselines' frontier rankings: path distance on the inflated map (nearest) and value alone (VLFM)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.grid import FREE, OCCUPIED, GridGeometry
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.geodesic import PathDistance, path_distance_field
from sage.services.coordinator.world import SearchWorld

RES = 0.1


def test_path_distance_goes_round_a_wall_without_cutting_corners() -> None:
    """A 10 x 10 grid, a wall in column 5 over rows 0 to 7, from (0, 0) to (0, 9). A diagonal may not
    pass the wall's end, so the path is (0, 0) -> (8, 4): 4 diagonal + 4 straight moves; (8, 4) ->
    (8, 6): 2 straight; (8, 6) -> (0, 9): 3 diagonal + 5 straight. 7 sqrt 2 + 11 cells."""
    free = np.ones((10, 10), dtype=bool)
    free[0:8, 5] = False
    field = path_distance_field(free, (0, 0), RES)
    expected = RES * (7 * math.sqrt(2) + 11)
    assert field[0, 9] == pytest.approx(expected)
    assert field[0, 4] == pytest.approx(4 * RES)
    assert np.isinf(field[0, 5])  # the wall itself


def test_the_nearest_frontier_is_nearest_along_a_path() -> None:
    """Behind a wall 1 m away straight-line but 9 m round it, against one 4 m away in the open."""
    geometry = GridGeometry(60, 120, RES, 0.0, 0.0)
    occupancy = np.full(geometry.shape, FREE, dtype=np.int8)
    occupancy[:, 30] = OCCUPIED
    occupancy[55:, 30] = FREE  # the way round, near the top
    distance = np.full(geometry.shape, 10.0, dtype=np.float32)
    distance[:, 29:32] = 0.0
    distance[55:, 29:32] = 10.0
    paths = PathDistance()
    targets = np.array([[3.5, 1.0], [2.5, 5.0]])  # behind the wall at x 3.0; in the open
    cost = paths.costs(occupancy, 1, distance, geometry, 0.25, (2.5, 1.0), targets, 0.0)
    assert cost[0] > cost[1] > 3.5
    assert cost[1] == pytest.approx(4.0, abs=0.15)


def test_the_path_field_follows_the_robot_and_the_map() -> None:
    """Reused while the robot stays within REFRESH_M of its source and the map is the same version."""
    geometry = GridGeometry(20, 100, RES, 0.0, 0.0)
    occupancy = np.full(geometry.shape, FREE, dtype=np.int8)
    distance = np.full(geometry.shape, 10.0, dtype=np.float32)
    paths = PathDistance()
    target = np.array([[9.05, 1.05]])
    first = paths.costs(occupancy, 1, distance, geometry, 0.25, (1.05, 1.05), target, 0.0)[0]
    assert first == pytest.approx(8.0)
    assert paths.costs(occupancy, 1, distance, geometry, 0.25, (1.2, 1.05), target, 0.0)[0] == first
    assert paths.costs(occupancy, 1, distance, geometry, 0.25, (2.05, 1.05), target, 0.0)[0] == pytest.approx(
        7.0
    )
    occupancy[:, 50] = OCCUPIED  # a new map version with a wall: unreachable
    distance[:, 48:53] = 0.0
    assert np.isinf(paths.costs(occupancy, 2, distance, geometry, 0.25, (2.05, 1.05), target, 0.0)[0])


def _room(ranking: str) -> SearchWorld:
    grid = np.zeros((120, 240), dtype=np.int8)
    grid[:2, :] = grid[-2:, :] = grid[:, :2] = grid[:, -2:] = 100
    config = CoordinatorConfig.model_validate({"frontiers": {"ranking": ranking}})
    world = SearchWorld(config)
    world.set_occupancy(grid, 0.05, (0.0, 0.0))
    world.set_pose(1.0, 3.0, 0.0)
    world.reset_task(n_channels=1)
    return world


@pytest.mark.parametrize("ranking", ["value", "nearest"])
def test_baseline_rankings_order_the_candidates(ranking: str) -> None:
    world = _room(ranking)
    t = 0.0
    for _ in range(10):
        t += 0.1
        world.add_similarity(np.array([0.4]), 1.0, 3.0, 0.0, observing=False)
        world.update(t)
    frontiers = [n for n in world.candidates if n.source == "frontier"]
    assert frontiers
    raw = {f.node_id: f for f in world.frontier_nodes}
    if ranking == "value":  # the pooled value itself, no floor, proximity or costmap weight
        assert all(n.score == raw[n.node_id].score for n in frontiers)
    else:
        dist = [1.0 / n.score - 1.0 for n in frontiers]  # nearest first, along the path
        assert dist == sorted(dist)
        straight = [math.hypot(n.xy[0] - 1.0, n.xy[1] - 3.0) for n in frontiers]
        assert all(d >= s - 1.5 - 0.1 for d, s in zip(dist, straight, strict=True))
