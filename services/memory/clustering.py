"""From a semantic point cloud to object hypotheses: thesis section 3.3, equations 16 to 20.

The cloud ``P = {(x_i, s_i)}`` holds the voxel centres of the retrieved regions with a score per point.
It is voxel-grid downsampled (leaf 0.03 m: each occupied leaf becomes the centroid of its points with
their mean score), split into Euclidean clusters (eq. 16) within each semantic group (regions with
similar embeddings, :func:`semantic_groups`), and each cluster with
``N_min <= |C_k| <= N_max`` points becomes a node at its centroid (eq. 17, 20) scored by the
percentile of its point scores (eq. 18) times ``log(|C_k| + 1)`` (eq. 19). Sizes ``|C_k|`` count points
after downsampling, because the thesis clusters the downsampled cloud.

Eq. 19 grows without bound, while graph nodes carry scores in [0, 1]. :func:`normalised_score` divides
it by ``log(N_max + 1)``, its largest value for a cluster that passes the size filter with point scores
of at most 1. That is a fixed map: it keeps eq. 19's order, and scores are comparable across queries
and maps (a per-query normalisation would make the best cluster of a query score 1 even when the query
matches nothing well).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from sage.common.geometry.clustering import euclidean_clusters, voxel_downsample


def cluster_centroids(points: np.ndarray, labels: np.ndarray, n_clusters: int) -> np.ndarray:
    """Thesis eq. 17: the mean position of each cluster's points."""
    sizes = np.bincount(labels, minlength=n_clusters)
    sums = np.stack(
        [np.bincount(labels, weights=points[:, d], minlength=n_clusters) for d in range(3)], axis=1
    )
    return sums / np.maximum(sizes, 1)[:, None]


def percentile_scores(
    scores: np.ndarray, labels: np.ndarray, n_clusters: int, percentile: float
) -> np.ndarray:
    """Thesis eq. 18: the ``percentile``-th percentile of each cluster's point scores.

    Linear interpolation between order statistics, as ``np.percentile``, for all clusters at once.
    """
    order = np.lexsort((scores, labels))
    sorted_scores = scores[order]
    sizes = np.bincount(labels, minlength=n_clusters)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    position = starts + percentile / 100.0 * np.maximum(sizes - 1, 0)
    low = np.floor(position).astype(np.int64)
    high = np.minimum(low + 1, starts + np.maximum(sizes - 1, 0))
    fraction = position - low
    return sorted_scores[low] + (sorted_scores[high] - sorted_scores[low]) * fraction


def size_weighted_score(percentile_score: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Thesis eq. 19: ``s_k = s~_k * log(|C_k| + 1)``."""
    return percentile_score * np.log(sizes + 1.0)


def normalised_score(weighted: np.ndarray, max_points: int) -> np.ndarray:
    """Eq. 19 mapped to [0, 1] by its bound ``log(N_max + 1)`` (see the module docstring)."""
    return np.clip(weighted / np.log(max_points + 1.0), 0.0, 1.0)


def semantic_groups(embeddings: np.ndarray, min_similarity: float | None) -> np.ndarray:
    """Instance-aware grouping of the retrieved regions (thesis 3.3: SEEM's panoptic step gives each
    point a semantic label before clustering, so that different objects stay apart).

    Regions whose embeddings have cosine similarity >= ``min_similarity`` are linked, and each connected
    component is one group; None puts every region in one group (eq. 16 over the whole cloud).
    """
    n = len(embeddings)
    if min_similarity is None or n == 0:
        return np.zeros(n, np.int64)
    linked = np.einsum("id,jd->ij", embeddings, embeddings) >= min_similarity
    _, labels = connected_components(csr_matrix(linked), directed=False)
    return labels.astype(np.int64)


@dataclass(frozen=True)
class Clusters:
    """Retained clusters (thesis eq. 20: a node ``n_k = (c_k, s_k)`` each) and the points behind them.

    Arrays over clusters, best first: ``centroids`` (M, 3), ``sizes``, ``percentile`` (eq. 18),
    ``weighted`` (eq. 19), ``scores`` (normalised). Over the downsampled points of the clusters:
    ``points``, ``point_scores`` and ``point_cluster`` (cluster index). ``input_cluster`` gives the
    cluster of every input point, -1 for points of clusters that were not kept.
    """

    centroids: np.ndarray
    sizes: np.ndarray
    percentile: np.ndarray
    weighted: np.ndarray
    scores: np.ndarray
    points: np.ndarray
    point_scores: np.ndarray
    point_cluster: np.ndarray
    input_cluster: np.ndarray


@dataclass(frozen=True)
class _GroupClusters:
    inputs: np.ndarray  # indices of the group's input points
    leaves: np.ndarray
    leaf_scores: np.ndarray
    leaf_of_input: np.ndarray
    leaf_label: np.ndarray  # cluster label of each leaf, -1 if its cluster is not kept
    centroids: np.ndarray
    sizes: np.ndarray
    percentile: np.ndarray


def _cluster_group(
    inputs: np.ndarray,
    points: np.ndarray,
    scores: np.ndarray,
    leaf_m: float,
    tolerance_m: float,
    min_points: int,
    max_points: int,
    percentile: float,
) -> _GroupClusters:
    leaves, counts, leaf_of_input = voxel_downsample(points[inputs], leaf_m)
    leaf_scores = np.bincount(leaf_of_input, weights=scores[inputs], minlength=len(counts)) / counts
    labels, n = euclidean_clusters(leaves, tolerance_m)
    sizes = np.bincount(labels, minlength=n)
    kept = np.flatnonzero((sizes >= min_points) & (sizes <= max_points))
    remap = np.full(n, -1, np.int64)
    remap[kept] = np.arange(len(kept))
    return _GroupClusters(
        inputs=inputs,
        leaves=leaves,
        leaf_scores=leaf_scores,
        leaf_of_input=leaf_of_input,
        leaf_label=remap[labels],
        centroids=cluster_centroids(leaves, labels, n)[kept],
        sizes=sizes[kept],
        percentile=percentile_scores(leaf_scores, labels, n, percentile)[kept],
    )


def extract_clusters(
    points: np.ndarray,
    scores: np.ndarray,
    groups: np.ndarray,
    leaf_m: float,
    tolerance_m: float,
    min_points: int,
    max_points: int,
    percentile: float,
) -> Clusters:
    """Downsample and cluster each semantic group, filter by size, score; clusters come out best first."""
    parts = [
        _cluster_group(
            np.flatnonzero(groups == g),
            points,
            scores,
            leaf_m,
            tolerance_m,
            min_points,
            max_points,
            percentile,
        )
        for g in np.unique(groups)
    ]
    centroids = np.concatenate([p.centroids for p in parts]) if parts else np.zeros((0, 3))
    sizes = np.concatenate([p.sizes for p in parts]) if parts else np.zeros(0, np.int64)
    pct = np.concatenate([p.percentile for p in parts]) if parts else np.zeros(0)
    weighted = size_weighted_score(pct, sizes)
    rank = np.lexsort((centroids[:, 2], centroids[:, 1], centroids[:, 0], -weighted))
    position = np.empty(len(rank), np.int64)
    position[rank] = np.arange(len(rank))
    input_cluster = np.full(len(points), -1, np.int64)
    leaves, leaf_scores, leaf_cluster = [], [], []
    offset = 0
    for part in parts:
        label = np.full(len(part.leaf_label), -1, np.int64)
        in_kept = part.leaf_label >= 0
        label[in_kept] = position[part.leaf_label[in_kept] + offset]
        input_cluster[part.inputs] = label[part.leaf_of_input]
        keep = label >= 0
        leaves.append(part.leaves[keep])
        leaf_scores.append(part.leaf_scores[keep])
        leaf_cluster.append(label[keep])
        offset += len(part.sizes)
    cluster_of_leaf = np.concatenate(leaf_cluster) if parts else np.zeros(0, np.int64)
    order = np.argsort(cluster_of_leaf, kind="stable")
    return Clusters(
        centroids=centroids[rank],
        sizes=sizes[rank],
        percentile=pct[rank],
        weighted=weighted[rank],
        scores=normalised_score(weighted[rank], max_points),
        points=(np.concatenate(leaves) if parts else np.zeros((0, 3)))[order],
        point_scores=(np.concatenate(leaf_scores) if parts else np.zeros(0))[order],
        point_cluster=cluster_of_leaf[order],
        input_cluster=input_cluster,
    )
