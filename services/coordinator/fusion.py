"""The semantic fusion strategy (thesis section 3.5): exploration-memory weighting (eqs. 26 to 32) and
multi-source detection fusion by weighted Noisy-OR (eqs. 33 to 38).

Every function is vectorised over nodes. Which sources take part in the Noisy-OR depends on the fusion
variant (the E4 ablation) and on which sources are alive right now (DESIGN.md rule 7): a source that is
dropped contributes a factor of one, i.e. the product runs over the remaining sources.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from sage.common.geometry.grid import UNKNOWN, GridGeometry

from .config import CostmapConfig, FusionConfig, FusionVariant
from .grid import disk_cells
from .obstacles import inflation_cost

SOURCES_OF_VARIANT: dict[FusionVariant, frozenset[str]] = {
    "detector": frozenset({"det"}),
    "detector+map": frozenset({"det", "map"}),
    "detector+memory": frozenset({"det", "mem"}),
    "all": frozenset({"det", "map", "mem"}),
}


def node_distance(node_xy: np.ndarray, robot_xy: np.ndarray) -> np.ndarray:
    """Thesis eq. 26: d_i = ||x_i - x_r||, planar distance from the robot to each node."""
    return np.hypot(node_xy[:, 0] - robot_xy[0], node_xy[:, 1] - robot_xy[1])


def proximity_weight(distance_m: np.ndarray, alpha_prox: float, r_prox_m: float) -> np.ndarray:
    """Thesis eq. 27: w_prox = 1 + alpha_prox exp(-1/2 (d_i / r_prox)^2), a gentle bonus for nearby nodes."""
    return 1.0 + alpha_prox * np.exp(-0.5 * np.square(distance_m / r_prox_m))


def aggregated_cost(
    node_xy: np.ndarray,
    geometry: GridGeometry,
    occupancy: np.ndarray,
    obstacle_distance_m: np.ndarray,
    robot_radius_m: float,
    costmap: CostmapConfig,
    r_cost_m: float,
    sigma_cost_m: float,
) -> np.ndarray:
    """Thesis eqs. 28 and 29: Gaussian-weighted mean of costmap values within r_cost of each node.

    The costmap value c_j is the Nav2-style inflation cost of :func:`inflation_cost`, already normalised
    to [0, 1], so the result is the normalised cost c_hat of eq. 30. Unknown cells carry no cost
    information and are left out of both sums (as in the author's code); a node with no known cell
    around it gets cost 0.
    """
    if node_xy.shape[0] == 0:
        return np.zeros(0)
    rows, cols, valid, dist = disk_cells(geometry, node_xy, r_cost_m)
    flat = rows * geometry.cols + cols  # 1D takes: several times faster than 2D indexing
    known = valid & (occupancy.reshape(-1)[flat] != UNKNOWN)
    cost = inflation_cost(
        obstacle_distance_m.reshape(-1)[flat],
        robot_radius_m,
        costmap.inflation_radius_m,
        costmap.cost_scaling_factor_per_m,
    )
    weight = np.where(known, np.exp(-np.square(dist) / (2.0 * sigma_cost_m**2)), 0.0)
    total = weight.sum(axis=1)
    return np.where(total > 0.0, (cost * weight).sum(axis=1) / np.maximum(total, 1e-12), 0.0)


class NodeCosts:
    """:func:`aggregated_cost` of the node positions asked about since the SLAM grid last changed.

    The cost reads a disk of cells around each node, and it depends on nothing but the node's position, the
    grid and the obstacle distances made from it (and the coordinator's configuration, fixed for the
    life of a core). Between grid updates most frontier centroids stay where they were (they move only where the
    map grew), so each tick computes the new positions only. A row of :func:`aggregated_cost` does not
    depend on the others, so a cost is the same whether it was computed alone or among other nodes.
    """

    def __init__(self) -> None:
        self._cost: dict[tuple[float, float], float] = {}

    def clear(self) -> None:
        """Forget every cost: the grid, or its costmap, changed."""
        self._cost = {}

    def costs(self, node_xy: np.ndarray, compute: Callable[[np.ndarray], np.ndarray]) -> np.ndarray:
        """The cost of each of N nodes, ``compute`` called on the ones not known; only these N are kept."""
        keys: list[tuple[float, float]] = [(x, y) for x, y in node_xy.tolist()]
        cost = self._cost
        missing = [i for i, key in enumerate(keys) if key not in cost]
        if missing:
            cost.update(zip([keys[i] for i in missing], compute(node_xy[missing]).tolist(), strict=True))
        values = [cost[key] for key in keys]
        self._cost = dict(zip(keys, values, strict=True))
        return np.array(values, dtype=np.float64)


def cost_weight(normalised_cost: np.ndarray, lambda_cost: float, min_weight: float) -> np.ndarray:
    """Thesis eq. 30: w_cost = max(0.3, 1 - lambda_cost c_hat), a penalty that never fully suppresses."""
    return np.maximum(min_weight, 1.0 - lambda_cost * normalised_cost)


def exploration_scores(score: np.ndarray, beta: float, w_prox: np.ndarray, w_cost: np.ndarray) -> np.ndarray:
    """Thesis eq. 31: s_explore = s beta w_prox w_cost for frontier nodes."""
    return score * beta * w_prox * w_cost


def memory_scores(score: np.ndarray, beta: float) -> np.ndarray:
    """Thesis eq. 32: s_memory = (1 - beta) s for memory nodes."""
    return (1.0 - beta) * score


def noisy_or(scores: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Thesis eqs. 33 and 34: s_fused = 1 - prod_k (1 - lambda_k s_k), over the columns of (N, K) scores."""
    return 1.0 - np.prod(1.0 - np.asarray(weights)[None, :] * scores, axis=1)


def memory_support(
    detection_xy: np.ndarray,
    memory_xy: np.ndarray,
    memory_scores_: np.ndarray,
    sigma_m: float,
    cutoff_sigmas: float,
) -> np.ndarray:
    """Thesis eq. 37: s_mem, the Gaussian-kernel weighted mean score of memory nodes near each detection.

    N_memory is taken as the memory nodes within ``cutoff_sigmas * sigma_m`` of the detection (their
    kernel weight is above exp(-cutoff^2 / 2), 1.1 % for 3 sigma). Without the cutoff the normalisation
    of eq. 37 would give a single memory node on the far side of the building its full score; a
    detection with no memory node in range gets s_mem = 0.
    """
    n = detection_xy.shape[0]
    if n == 0 or memory_xy.shape[0] == 0:
        return np.zeros(n)
    d2 = np.square(detection_xy[:, None, 0] - memory_xy[None, :, 0]) + np.square(
        detection_xy[:, None, 1] - memory_xy[None, :, 1]
    )
    kernel = np.exp(-d2 / (2.0 * sigma_m**2))
    kernel[d2 > (cutoff_sigmas * sigma_m) ** 2] = 0.0
    total = kernel.sum(axis=1)
    return np.where(
        total > 0.0, (kernel * memory_scores_[None, :]).sum(axis=1) / np.maximum(total, 1e-300), 0.0
    )


def source_weights(config: FusionConfig, alive: dict[str, bool]) -> np.ndarray:
    """(lambda_det, lambda_map, lambda_mem) for eq. 34, zero for terms the variant or liveness drops.

    The value map term needs the scorer alive, the memory term the memory; the detector term is always
    present (without a detection there is nothing to fuse).
    """
    used = SOURCES_OF_VARIANT[config.variant]
    return np.array(
        [
            config.lambda_det,
            config.lambda_map if ("map" in used and alive.get("scorer", False)) else 0.0,
            config.lambda_mem if ("mem" in used and alive.get("memory", False)) else 0.0,
        ]
    )
