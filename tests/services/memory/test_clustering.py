"""Thesis eq. 17 to 20: cluster scores and node extraction (eq. 16 clustering: tests/common/geometry)."""

from __future__ import annotations

import numpy as np

from sage.services.memory.clustering import (
    cluster_centroids,
    extract_clusters,
    normalised_score,
    percentile_scores,
    semantic_groups,
    size_weighted_score,
)


def _grid_patch(origin: tuple[float, float, float], n: int, spacing: float) -> np.ndarray:
    """An n x n patch of points in a horizontal plane, at the centres of ``spacing`` leaves."""
    i, j = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    return np.stack(
        [i.ravel() * spacing, j.ravel() * spacing, np.full(n * n, 0.5 * spacing)], axis=1
    ) + np.array(origin)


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
