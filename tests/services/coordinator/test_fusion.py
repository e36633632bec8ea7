"""Exploration-memory weighting (eqs. 26 to 32) and weighted Noisy-OR fusion (eqs. 33 to 38), by hand."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import CostmapConfig, FusionConfig
from sage.services.coordinator.fusion import (
    NodeCosts,
    aggregated_cost,
    cost_weight,
    exploration_scores,
    memory_scores,
    memory_support,
    node_distance,
    noisy_or,
    proximity_weight,
    source_weights,
)

ALL_ALIVE = {"scorer": True, "detector": True, "memory": True}


def test_eq26_eq27_proximity_weight():
    d = node_distance(np.array([[0.0, 0.0], [3.0, 4.0], [6.0, 8.0]]), np.array([0.0, 0.0]))
    assert d.tolist() == pytest.approx([0.0, 5.0, 10.0])
    # 1 + 0.2 exp(-d^2 / (2 * 5^2)): 1.2 at the robot, 1 + 0.2 e^-0.5 = 1.121306 at 5 m, 1 + 0.2 e^-2 = 1.027067.
    assert proximity_weight(d, 0.2, 5.0).tolist() == pytest.approx([1.2, 1.121306, 1.027067], rel=1e-6)


def test_eq28_to_eq30_costmap_weight():
    geometry = GridGeometry(5, 5, 0.1, 0.0, 0.0)
    occupancy = np.zeros((5, 5), dtype=np.int8)
    distance = np.full((5, 5), 1.0, dtype=np.float32)  # far from obstacles: cost 0
    distance[2, 2] = 0.1  # inside the robot radius (0.18 m): cost 1
    costmap = CostmapConfig()
    node = np.array([[0.25, 0.25]])  # centre of cell (2, 2)
    # r_cost = 0.1 m takes the centre and its four neighbours; sigma_c = 0.25 m gives the neighbours the
    # weight exp(-0.01 / 0.125) = 0.923116, so c_hat = 1 / (1 + 4 * 0.923116) = 0.213108.
    c_hat = aggregated_cost(node, geometry, occupancy, distance, 0.18, costmap, 0.1, 0.25)
    assert c_hat.tolist() == pytest.approx([0.213108], rel=1e-5)
    # Eq. 30: max(0.3, 1 - 1.0 * 0.213108) = 0.786892.
    assert cost_weight(c_hat, 1.0, 0.3).tolist() == pytest.approx([0.786892], rel=1e-5)
    assert cost_weight(np.array([0.0, 0.9]), 1.0, 0.3).tolist() == pytest.approx([1.0, 0.3])
    # An unknown neighbour carries no cost information: 1 / (1 + 3 * 0.923116) = 0.265298.
    occupancy[2, 3] = -1
    c_hat = aggregated_cost(node, geometry, occupancy, distance, 0.18, costmap, 0.1, 0.25)
    assert c_hat.tolist() == pytest.approx([0.265298], rel=1e-5)


def test_node_costs_compute_only_new_positions_and_equal_a_full_computation():
    geometry = GridGeometry(60, 60, 0.05, 0.0, 0.0)
    rng = np.random.default_rng(3)
    occupancy = np.where(rng.random((60, 60)) < 0.1, 100, 0).astype(np.int8)
    occupancy[rng.random((60, 60)) < 0.1] = -1
    distance = rng.uniform(0.0, 1.0, (60, 60)).astype(np.float32)
    asked: list[int] = []

    def compute(xy: np.ndarray) -> np.ndarray:
        asked.append(xy.shape[0])
        return aggregated_cost(xy, geometry, occupancy, distance, 0.18, CostmapConfig(), 0.5, 0.25)

    memo = NodeCosts()
    points = rng.uniform(0.0, 3.0, (30, 2))
    first, second = points[:20], np.concatenate([points[10:], points[:3]])  # 13 known, 10 new
    for xy in (first, second, second):
        np.testing.assert_array_equal(memo.costs(xy, compute), compute(xy))  # the same bits
        asked.pop()
    assert asked == [20, 10]  # the third call knew every position
    memo.clear()
    memo.costs(first[:4], compute)
    assert asked[-1] == 4
    assert memo.costs(np.zeros((0, 2)), compute).shape == (0,)


def test_eq31_eq32_beta_weighting():
    # s = 0.5, beta = 0.6, w_prox = 1.2, w_cost = 0.786892: 0.5 * 0.6 * 1.2 * 0.786892 = 0.283281.
    assert exploration_scores(
        np.array([0.5]), 0.6, np.array([1.2]), np.array([0.786892])
    ).tolist() == pytest.approx([0.283281], rel=1e-5)
    # Memory: (1 - 0.6) * 0.9 = 0.36. Beta = 1 ignores memory, beta = 0 ignores frontiers.
    assert memory_scores(np.array([0.9]), 0.6).tolist() == pytest.approx([0.36])
    assert memory_scores(np.array([0.9]), 1.0).tolist() == [0.0]
    assert exploration_scores(np.array([0.9]), 0.0, np.array([1.2]), np.array([1.0])).tolist() == [0.0]


def test_eq33_eq34_weighted_noisy_or():
    scores = np.array([[0.7, 0.3, 0.5], [0.0, 0.0, 0.0]])
    # 1 - (1 - 0.7)(1 - 0.3)(1 - 0.5) = 1 - 0.3 * 0.7 * 0.5 = 0.895
    assert noisy_or(scores, np.array([1.0, 1.0, 1.0])).tolist() == pytest.approx([0.895, 0.0])
    # lambda_map = 0.5: 1 - 0.3 * (1 - 0.15) * 0.5 = 0.8725
    assert noisy_or(scores, np.array([1.0, 0.5, 1.0])).tolist() == pytest.approx([0.8725, 0.0])
    # A dropped term (lambda 0) leaves the detector alone: 1 - 0.3 = 0.7
    assert noisy_or(scores, np.array([1.0, 0.0, 0.0])).tolist() == pytest.approx([0.7, 0.0])


def test_eq37_memory_support():
    detection = np.array([[0.0, 0.0], [10.0, 10.0]])
    memory = np.array([[0.5, 0.0], [0.0, 1.0], [3.0, 0.0]])
    scores = np.array([0.8, 0.2, 1.0])
    # sigma_m = 0.5: weights exp(-0.25 / 0.5) = 0.606531 and exp(-1 / 0.5) = 0.135335; the node 3 m away
    # is beyond 3 sigma (1.5 m) and not in N_memory. (0.8 * 0.606531 + 0.2 * 0.135335) / 0.741866 = 0.690545.
    # The second detection has no memory node in range: s_mem = 0.
    assert memory_support(detection, memory, scores, 0.5, 3.0).tolist() == pytest.approx(
        [0.690545, 0.0], rel=1e-5
    )
    assert memory_support(detection, np.zeros((0, 2)), np.zeros(0), 0.5, 3.0).tolist() == [0.0, 0.0]


@pytest.mark.parametrize(
    ("variant", "alive", "expected"),
    [
        ("all", ALL_ALIVE, [1.0, 1.0, 1.0]),
        ("detector", ALL_ALIVE, [1.0, 0.0, 0.0]),
        ("detector+map", ALL_ALIVE, [1.0, 1.0, 0.0]),
        ("detector+memory", ALL_ALIVE, [1.0, 0.0, 1.0]),
        ("all", {**ALL_ALIVE, "memory": False}, [1.0, 1.0, 0.0]),
        ("all", {**ALL_ALIVE, "scorer": False}, [1.0, 0.0, 1.0]),
    ],
)
def test_variants_and_dead_sources_drop_terms(variant, alive, expected):
    assert source_weights(FusionConfig(variant=variant), alive).tolist() == expected
