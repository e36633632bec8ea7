"""Voxel-grid downsampling and Euclidean clustering shared by the detector and the memory."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.clustering import euclidean_clusters, pack_cells, voxel_downsample


def test_voxel_downsample_averages_points_per_leaf() -> None:
    points = np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [0.5, 0.5, 0.5]])
    voxels = voxel_downsample(points, 0.03)
    np.testing.assert_allclose(voxels.centroids, [[0.015, 0.015, 0.015], [0.5, 0.5, 0.5]])
    np.testing.assert_array_equal(voxels.counts, [2, 1])
    np.testing.assert_array_equal(voxels.voxel_of_point, [0, 0, 1])


def test_voxels_come_out_in_cell_order_whatever_the_input_order() -> None:
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (500, 3))
    order = rng.permutation(500)
    a, b = voxel_downsample(points, 0.1), voxel_downsample(points[order], 0.1)
    np.testing.assert_allclose(a.centroids, b.centroids)
    np.testing.assert_array_equal(a.counts, b.counts)
    cells = np.floor(a.centroids / 0.1).astype(np.int64)
    assert np.lexsort(cells.T[::-1]).tolist() == list(range(len(cells)))


def test_pack_cells_orders_like_lexicographic_rows() -> None:
    cells = np.array([[1, -5, 3], [-2, 7, 0], [1, -5, 2], [-2, 7, 1]])
    assert np.argsort(pack_cells(cells)).tolist() == np.lexsort(cells.T[::-1]).tolist()
    with pytest.raises(ValueError, match="cannot be packed"):
        pack_cells(np.array([[1 << 21, 0, 0]]))


def test_euclidean_clusters_link_points_up_to_the_tolerance() -> None:
    # a chain with steps of 0.15 m is one cluster; a gap of 0.16 m separates clusters
    chain = np.array([[0.15 * k, 0.0, 0.0] for k in range(5)])
    apart = chain + np.array([0.6 + 0.16, 0.0, 0.0])
    labels, n = euclidean_clusters(np.concatenate([chain, apart]), 0.15 + 1e-9)
    assert n == 2
    assert labels.tolist() == [0] * 5 + [1] * 5


def test_cluster_labels_follow_each_clusters_first_point() -> None:
    points = np.array([[5.0, 0, 0], [0.0, 0, 0], [5.1, 0, 0], [0.1, 0, 0], [9.0, 0, 0]])
    labels, n = euclidean_clusters(points, 0.15)
    assert (labels.tolist(), n) == ([0, 1, 0, 1, 2], 3)


def test_no_points_no_clusters() -> None:
    labels, n = euclidean_clusters(np.zeros((0, 3)), 0.1)
    assert labels.shape == (0,) and n == 0
