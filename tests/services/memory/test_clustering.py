"""Thesis eq. 16 to 20: downsampling, Euclidean clustering, percentile and size scores, node extraction."""

from __future__ import annotations

import numpy as np
import pytest

from sage.services.memory.clustering import (
    cluster_centroids,
    euclidean_clusters,
    extract_clusters,
    normalised_score,
    pack_cells,
    percentile_scores,
    semantic_groups,
    size_weighted_score,
    voxel_downsample,
)


def _grid_patch(origin: tuple[float, float, float], n: int, spacing: float) -> np.ndarray:
    """An n x n patch of points in a horizontal plane, at the centres of ``spacing`` leaves."""
    i, j = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    return np.stack(
        [i.ravel() * spacing, j.ravel() * spacing, np.full(n * n, 0.5 * spacing)], axis=1
    ) + np.array(origin)


def test_voxel_downsample_averages_points_and_scores_per_leaf() -> None:
    points = np.array([[0.01, 0.01, 0.01], [0.02, 0.02, 0.02], [0.5, 0.5, 0.5]])
    scores = np.array([0.2, 0.4, 1.0])
    centroids, mean_scores, leaf = voxel_downsample(points, scores, 0.03)
    np.testing.assert_allclose(centroids, [[0.015, 0.015, 0.015], [0.5, 0.5, 0.5]])
    np.testing.assert_allclose(mean_scores, [0.3, 1.0])
    np.testing.assert_array_equal(leaf, [0, 0, 1])


def test_voxel_downsample_does_not_depend_on_input_order() -> None:
    rng = np.random.default_rng(1)
    points = rng.uniform(-1, 1, (500, 3))
    scores = rng.uniform(0, 1, 500)
    order = rng.permutation(500)
    a = voxel_downsample(points, scores, 0.1)
    b = voxel_downsample(points[order], scores[order], 0.1)
    np.testing.assert_allclose(a[0], b[0])
    np.testing.assert_allclose(a[1], b[1])


def test_pack_cells_orders_like_lexicographic_rows() -> None:
    cells = np.array([[1, -5, 3], [-2, 7, 0], [1, -5, 2], [-2, 7, 1]])
    assert np.argsort(pack_cells(cells)).tolist() == np.lexsort(cells.T[::-1]).tolist()
    with pytest.raises(ValueError, match="cannot be packed"):
        pack_cells(np.array([[1 << 21, 0, 0]]))


def test_euclidean_clusters_link_points_up_to_the_tolerance() -> None:
    # eq. 16: a chain with steps of 0.15 m is one cluster; a gap of 0.16 m separates clusters
    chain = np.array([[0.15 * k, 0.0, 0.0] for k in range(5)])
    apart = chain + np.array([0.6 + 0.16, 0.0, 0.0])
    labels, n = euclidean_clusters(np.concatenate([chain, apart]), 0.15 + 1e-9)
    assert n == 2
    assert len(set(labels[:5])) == 1 and len(set(labels[5:])) == 1 and labels[0] != labels[5]


def test_centroids_and_percentiles_per_cluster() -> None:
    rng = np.random.default_rng(2)
    points = rng.normal(size=(60, 3))
    scores = rng.uniform(size=60)
    labels = rng.integers(0, 3, 60)
    centroids = cluster_centroids(points, labels, 3)
    pct = percentile_scores(scores, labels, 3, 75.0)
    for k in range(3):
        np.testing.assert_allclose(centroids[k], points[labels == k].mean(axis=0))  # eq. 17
        np.testing.assert_allclose(pct[k], np.percentile(scores[labels == k], 75))  # eq. 18


def test_size_weighted_score_and_its_normalisation() -> None:
    weighted = size_weighted_score(np.array([0.5, 1.0]), np.array([100, 25_000]))  # eq. 19
    np.testing.assert_allclose(weighted, [0.5 * np.log(101), np.log(25_001)])
    np.testing.assert_allclose(normalised_score(weighted, 25_000), [0.5 * np.log(101) / np.log(25_001), 1.0])


def test_extract_clusters_filters_by_size_and_ranks_by_score() -> None:
    big = _grid_patch((0, 0, 0), 20, 0.03)  # 400 points after downsampling
    small = _grid_patch((3, 0, 0), 5, 0.03)  # 25 points: below N_min
    good = _grid_patch((0, 3, 0), 12, 0.03)  # 144 points, higher scores
    points = np.concatenate([big, small, good])
    scores = np.concatenate([np.full(len(big), 0.4), np.full(len(small), 0.9), np.full(len(good), 0.9)])
    clusters = extract_clusters(
        points, scores, np.zeros(len(points), np.int64), 0.03, 0.15, 100, 25_000, 75.0
    )
    np.testing.assert_array_equal(clusters.sizes, [144, 400])
    np.testing.assert_allclose(clusters.centroids[0], good.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(clusters.percentile, [0.9, 0.4])
    np.testing.assert_allclose(
        clusters.scores, normalised_score(size_weighted_score(clusters.percentile, clusters.sizes), 25_000)
    )
    assert len(clusters.points) == 544 and set(clusters.point_cluster.tolist()) == {0, 1}
    assert (clusters.input_cluster[len(big) : len(big) + len(small)] == -1).all()
    assert (clusters.input_cluster[: len(big)] == 1).all() and (
        clusters.input_cluster[-len(good) :] == 0
    ).all()


def test_extract_clusters_drops_clusters_above_n_max() -> None:
    clusters = extract_clusters(
        _grid_patch((0, 0, 0), 20, 0.03), np.ones(400), np.zeros(400, np.int64), 0.03, 0.15, 10, 399, 75.0
    )
    assert len(clusters.sizes) == 0


def test_extract_clusters_of_nothing_is_empty() -> None:
    clusters = extract_clusters(np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.int64), 0.03, 0.15, 1, 10, 75.0)
    assert len(clusters.sizes) == 0 and len(clusters.input_cluster) == 0


def test_semantic_groups_link_similar_regions() -> None:
    embeddings = np.array([[1.0, 0.0], [0.99, 0.141], [0.0, 1.0], [0.6, 0.8]])
    embeddings /= np.linalg.norm(embeddings, axis=1, keepdims=True)
    groups = semantic_groups(embeddings, 0.8)
    assert groups[0] == groups[1] and len({groups[0], groups[2]}) == 2
    assert groups[3] == groups[2]  # cos 0.8 with region 2, 0.6 with region 0
    np.testing.assert_array_equal(semantic_groups(embeddings, None), [0, 0, 0, 0])


def test_touching_objects_of_different_groups_stay_apart() -> None:
    table = _grid_patch((0, 0, 0), 12, 0.03)
    tv = _grid_patch((0.36 + 0.03, 0, 0), 12, 0.03)  # 3 cm away: one cluster if grouped together
    points = np.concatenate([table, tv])
    scores = np.concatenate([np.full(144, 0.3), np.full(144, 0.9)])
    together = extract_clusters(points, scores, np.zeros(288, np.int64), 0.03, 0.15, 100, 25_000, 75.0)
    apart = extract_clusters(points, scores, np.repeat([0, 1], 144), 0.03, 0.15, 100, 25_000, 75.0)
    np.testing.assert_array_equal(together.sizes, [288])
    np.testing.assert_array_equal(apart.sizes, [144, 144])
    np.testing.assert_allclose(apart.centroids[0], tv.mean(axis=0), atol=1e-9)  # the tv ranks first
    np.testing.assert_array_equal(apart.input_cluster, np.repeat([1, 0], 144))
