"""Grid distances and shortest paths against brute force on small grids."""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np
import pytest

from sage.services.sim.navgrid import (
    GridGraph,
    clearance_m,
    components,
    navigable_mask,
    near_mask,
    trace_path,
)


def brute_force(cost: np.ndarray, sources: list[tuple[int, int]], res: float) -> np.ndarray:
    """Textbook Dijkstra over 8 neighbours, diagonals only past two traversable cells."""
    h, w = cost.shape
    dist = np.full((h, w), np.inf)
    heap = []
    for s in sources:
        dist[s] = 0.0
        heap.append((0.0, s))
    heapq.heapify(heap)
    while heap:
        d, (y, x) = heapq.heappop(heap)
        if d > dist[y, x]:
            continue
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                ny, nx = y + dy, x + dx
                if (dy, dx) == (0, 0) or not (0 <= ny < h and 0 <= nx < w):
                    continue
                if not np.isfinite(cost[ny, nx]) or not np.isfinite(cost[y, x]):
                    continue
                if dy and dx and not (np.isfinite(cost[y + dy, x]) and np.isfinite(cost[y, x + dx])):
                    continue
                nd = d + math.hypot(dy, dx) * res * 0.5 * (cost[y, x] + cost[ny, nx])
                if nd < dist[ny, nx] - 1e-12:
                    dist[ny, nx] = nd
                    heapq.heappush(heap, (nd, (ny, nx)))
    return dist


@pytest.mark.parametrize("seed", range(8))
def test_geodesic_distances_equal_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = rng.integers(5, 16, size=2)
    free = rng.random((h, w)) > 0.3
    cost = (
        np.where(free, 1.0, np.inf)
        if seed % 2 == 0
        else np.where(free, rng.uniform(1.0, 4.0, (h, w)), np.inf)
    )
    cells = np.argwhere(free)
    picks = rng.choice(len(cells), size=min(3, len(cells)), replace=False)
    sources = [(int(cells[i][0]), int(cells[i][1])) for i in picks]
    flat = [y * w + x for y, x in sources]
    ours, _ = GridGraph((int(h), int(w))).shortest(cost, np.array(flat), 0.05)
    np.testing.assert_allclose(ours, brute_force(cost, sources, 0.05), rtol=1e-9, atol=1e-12)


def test_paths_follow_predecessors_and_cost_what_the_field_says() -> None:
    cost = np.ones((7, 9))
    cost[1:6, 4] = np.inf  # a wall with gaps at the top and bottom rows
    graph = GridGraph(cost.shape)
    start, goal = 3 * 9 + 0, 3 * 9 + 8
    dist, pred = graph.shortest(cost, np.array([start]), 1.0, predecessors=True)
    assert pred is not None
    path = trace_path(pred, goal, start)
    assert path[0] == start and path[-1] == goal
    steps = [math.hypot(*np.subtract(divmod(a, 9), divmod(b, 9))) for a, b in itertools.pairwise(path)]
    assert sum(steps) == pytest.approx(dist.flat[goal])
    assert all(cost.flat[c] == 1.0 for c in path)


def test_no_squeezing_between_diagonal_obstacles() -> None:
    cost = np.array([[1.0, np.inf], [np.inf, 1.0]])
    dist, _ = GridGraph(cost.shape).shortest(cost, np.array([0]), 1.0)
    assert math.isinf(dist[1, 1])


def test_shortest_refuses_wrong_shapes_and_many_sources_with_predecessors() -> None:
    graph = GridGraph((4, 4))
    with pytest.raises(ValueError, match="shape"):
        graph.shortest(np.ones((3, 3)), np.array([0]), 1.0)
    with pytest.raises(ValueError, match="exactly one source"):
        graph.shortest(np.ones((4, 4)), np.array([0, 1]), 1.0, predecessors=True)


def test_clearance_navigable_and_near() -> None:
    obstacles = np.zeros((11, 11), dtype=bool)
    obstacles[5, 5] = True
    clearance = clearance_m(obstacles, 0.1)
    assert clearance[5, 5] == 0.0
    assert clearance[5, 8] == pytest.approx(0.25)  # three cells to the centre, half a cell to the edge
    inside = np.ones_like(obstacles)
    nav = navigable_mask(obstacles, inside, 0.2, 0.1)
    assert not nav[5, 7] and nav[5, 8]
    assert near_mask(obstacles, 0.2, 0.1).sum() == 13  # cells with centres within two cells
    labels, count = components(nav)
    assert count == 1 and labels[0, 0] == 1
    assert np.isinf(clearance_m(np.zeros((3, 3), dtype=bool), 0.1)).all()
