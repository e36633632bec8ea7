"""Algorithm 1 and eq. 10 on grids small enough to check by hand."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.config import FrontierConfig
from sage.services.coordinator.frontiers import FrontierTracker, frontier_mask, label_clusters, match_ids

U, F, W = -1, 0, 100  # unknown, free, wall

# Row 0 is printed last, so the picture reads like the map (y up).
GRID = np.array(
    [
        [U, U, U, U, U, U],  # row 4
        [F, F, F, U, U, U],  # row 3
        [F, F, F, F, F, U],  # row 2
        [F, F, F, F, F, U],  # row 1
        [W, W, W, W, W, W],  # row 0
    ][::-1],
    dtype=np.int8,
)


def test_frontier_cells_are_free_cells_with_an_unknown_4_neighbour():
    # Row 3: all three free cells have unknown above. Row 2: (2,3) has unknown above, (2,4) above and
    # right. Row 1: only (1,4), whose right neighbour is unknown. (2,2) touches unknown (3,3) only
    # diagonally, so it is not a frontier; cells at the array border do not see "unknown" beyond it.
    expected = {(3, 0), (3, 1), (3, 2), (2, 3), (2, 4), (1, 4)}
    assert set(zip(*np.nonzero(frontier_mask(GRID)), strict=True)) == expected


def test_one_8_connected_cluster_and_its_centroid():
    # (3,2) and (2,3) touch diagonally, so the six cells form one cluster, first met at (1,4).
    # Eq. 10: rows (3+3+3+2+2+1)/6 = 14/6, cols (0+1+2+3+4+4)/6 = 14/6.
    rows, cols, labels, clusters = label_clusters(frontier_mask(GRID), 0, 0, GRID.shape[1])
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [
        (1, 4),
        (2, 3),
        (2, 4),
        (3, 0),
        (3, 1),
        (3, 2),
    ]
    assert len(clusters) == 1 and labels.tolist() == [1] * 6
    (cluster,) = clusters
    assert cluster.size == 6 and cluster.first_cell == 1 * 6 + 4 and cluster.box == (1, 3, 0, 4)
    assert (cluster.sum_rows / 6, cluster.sum_cols / 6) == pytest.approx((14 / 6, 14 / 6))
    # a window's clusters are reported in grid indices
    shifted = label_clusters(frontier_mask(GRID), 10, 20, 40)[3][0]
    assert shifted.box == (11, 13, 20, 24) and shifted.first_cell == 11 * 40 + 24
    assert shifted.sum_rows == cluster.sum_rows + 60 and shifted.sum_cols == cluster.sum_cols + 120


def test_clusters_outside_the_size_limits_are_dropped():
    grid = np.full((10, 10), U, dtype=np.int8)  # free cells in unknown space: every one is a frontier
    grid[1, 1:4] = F  # 3 cells: below N_min
    grid[5, 0:7] = F  # 7 cells: kept
    grid[8, 0:10] = F  # 10 cells: above N_max
    geometry = GridGeometry(10, 10, 1.0, -0.5, -0.5)  # cell centres at the indices
    tracker = FrontierTracker(FrontierConfig(min_cluster_cells=5, max_cluster_cells=8))
    tracker.set_geometry(geometry)
    tracker.refresh(grid, 0, 0, (0, 9, 0, 9))
    (kept,) = tracker.cluster(geometry)
    assert kept.size_cells == 7 and (kept.y_m, kept.x_m) == pytest.approx((5.0, 3.0))
    tracker.reset()
    assert tracker.cluster(geometry) == []


def test_ids_follow_the_nearest_old_centroid_one_to_one():
    old_xy = np.array([[0.1, 0.0], [5.4, 0.0]])
    old_ids = np.array([4, 9])
    new_xy = np.array([[0.0, 0.0], [5.0, 0.0], [0.3, 0.0]])
    # Pairs within 0.5 m, by distance: new0-old4 0.1, new2-old4 0.2, new1-old9 0.4. new0 takes id 4,
    # new2 cannot take 4 a second time and gets the next fresh id 10, new1 takes 9.
    ids, next_id = match_ids(new_xy, old_xy, old_ids, max_distance_m=0.5, next_id=10)
    assert ids.tolist() == [4, 9, 10]
    assert next_id == 11
    far, next_id = match_ids(np.array([[3.0, 3.0]]), old_xy, old_ids, 0.5, next_id)
    assert far.tolist() == [11] and next_id == 12


def place(tracker: FrontierTracker, geometry: GridGeometry, row0: int, col0: int) -> list:
    """Put GRID at (row0, col0) of an otherwise unknown map and cluster the whole map."""
    tracker.set_geometry(geometry)  # a clean mask; ids survive
    window = np.full(geometry.shape, U, dtype=np.int8)
    window[row0 : row0 + GRID.shape[0], col0 : col0 + GRID.shape[1]] = GRID
    whole = (0, geometry.rows - 1, 0, geometry.cols - 1)
    tracker.refresh(window, 0, 0, whole)
    return tracker.cluster(geometry)


def test_tracker_reports_map_coordinates_and_keeps_ids_as_the_frontier_moves():
    geometry = GridGeometry(20, 20, 0.1, 1.0, 2.0)
    tracker = FrontierTracker(FrontierConfig())
    first = place(tracker, geometry, 0, 0)
    assert len(first) == 1
    # Cell (r, c) has its centre at origin + (c + 0.5, r + 0.5) * resolution.
    assert first[0].x_m == pytest.approx(1.0 + (14 / 6 + 0.5) * 0.1)
    assert first[0].y_m == pytest.approx(2.0 + (14 / 6 + 0.5) * 0.1)
    assert first[0].size_cells == 6
    # Two cells further right (now with unknown space on its left too, so the free cells of column 0
    # join the frontier), the centroid moves less than d_match = 0.5 m: same id.
    moved = place(tracker, geometry, 0, 2)
    assert len(moved) == 1 and moved[0].frontier_id == first[0].frontier_id
    # Ten cells further: 1.0 m > d_match, a new id.
    jumped = place(tracker, geometry, 0, 12)
    assert len(jumped) == 1 and jumped[0].frontier_id != first[0].frontier_id
    tracker.reset()
    assert place(tracker, geometry, 0, 0)[0].frontier_id == 1


def test_refreshing_only_changed_boxes_equals_computing_everything():
    rng = np.random.default_rng(1)
    geometry = GridGeometry(60, 80, 0.1, 0.0, 0.0)
    grid = np.full(geometry.shape, U, dtype=np.int8)
    incremental = FrontierTracker(FrontierConfig(min_cluster_cells=1))
    incremental.set_geometry(geometry)
    for _ in range(40):
        # Reveal a random rectangle of free space with a few walls, as a new view would.
        r, c = int(rng.integers(0, 50)), int(rng.integers(0, 70))
        h, w = int(rng.integers(3, 10)), int(rng.integers(3, 10))
        grid[r : r + h, c : c + w] = np.where(rng.random((h, w)) < 0.1, W, F)[: 60 - r, : 80 - c]
        changed = (r, min(r + h, 60) - 1, c, min(c + w, 80) - 1)
        out = (
            max(0, changed[0] - 1),
            min(59, changed[1] + 1),
            max(0, changed[2] - 1),
            min(79, changed[3] + 1),
        )
        win = (max(0, out[0] - 1), min(59, out[1] + 1), max(0, out[2] - 1), min(79, out[3] + 1))
        incremental.refresh(grid[win[0] : win[1] + 1, win[2] : win[3] + 1], win[0], win[2], out)
        # clusters that merged, split, shrank or vanished are labelled again; the rest are kept
        assert set(incremental._clusters.values()) == set(label_clusters(frontier_mask(grid), 0, 0, 80)[3])
        frontiers = incremental.cluster(geometry)
        full = FrontierTracker(FrontierConfig(min_cluster_cells=1))
        full.set_geometry(geometry)
        full.refresh(grid, 0, 0, (0, 59, 0, 79))
        assert [(f.x_m, f.y_m, f.size_cells) for f in frontiers] == [
            (f.x_m, f.y_m, f.size_cells) for f in full.cluster(geometry)
        ]
    assert incremental.mask is not None
    assert np.array_equal(incremental.mask, frontier_mask(grid))
