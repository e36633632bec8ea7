"""Grouping 3D points by proximity: voxel-grid downsampling and Euclidean clusters.

The detector groups the lifted pixels of one mask (thesis 3.4) and the memory groups the voxels of the
retrieved regions (thesis eq. 16); both downsample first, so that the cost of clustering is bounded by
the number of occupied voxels rather than by the image resolution. Results depend only on the point
set, not on its order, which keeps both services deterministic.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

_CELL_BITS = 21
_CELL_OFFSET = 1 << (_CELL_BITS - 1)


class VoxelGrid(NamedTuple):
    """Occupied voxels, ordered by their integer (x, y, z) coordinates.

    ``centroids`` (M, 3) the mean of each voxel's points; ``counts`` (M,) its number of points;
    ``voxel_of_point`` (N,) the voxel of every input point.
    """

    centroids: np.ndarray
    counts: np.ndarray
    voxel_of_point: np.ndarray


def pack_cells(cells: np.ndarray) -> np.ndarray:
    """Integer cell coordinates (N, 3) as one int64 each, ordered like (x, y, z) lexicographically.

    Coordinates must lie within +-2^20 cells (31 km at a 3 cm leaf); packing makes ``np.unique`` a fast
    one-dimensional sort instead of a row-wise one.
    """
    if cells.size and np.abs(cells).max() >= _CELL_OFFSET:
        raise ValueError(f"cell coordinates beyond +-{_CELL_OFFSET} cannot be packed")
    shifted = cells + _CELL_OFFSET
    return (shifted[:, 0] << (2 * _CELL_BITS)) | (shifted[:, 1] << _CELL_BITS) | shifted[:, 2]


def voxel_downsample(points: np.ndarray, leaf_m: float) -> VoxelGrid:
    """Voxel-grid filter with cubic leaves of ``leaf_m``: each occupied leaf becomes its points' centroid.

    Sums run over the points in input order (``np.bincount``), so weights carried along the same way
    (``np.bincount(voxel_of_point, weights=...)``) are averaged with the same rounding.
    """
    _, voxel_of_point, counts = np.unique(
        pack_cells(np.floor(points / leaf_m).astype(np.int64)), return_inverse=True, return_counts=True
    )
    voxel_of_point = voxel_of_point.reshape(-1)
    m = len(counts)
    sums = np.stack(
        [np.bincount(voxel_of_point, weights=points[:, d], minlength=m) for d in range(3)], axis=1
    )
    return VoxelGrid(sums / counts[:, None], counts, voxel_of_point)


def euclidean_clusters(points: np.ndarray, tolerance_m: float) -> tuple[np.ndarray, int]:
    """Connected components of the graph linking points at most ``tolerance_m`` apart (thesis eq. 16).

    Returns each point's cluster label and the number of clusters; labels 0..n-1 are numbered in the
    order of each cluster's first point.
    """
    n = len(points)
    if n == 0:
        return np.zeros(0, np.int64), 0
    pairs = cKDTree(points).query_pairs(tolerance_m, output_type="ndarray")
    graph = csr_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    # each pair is stored once, as a directed edge: weak components are the undirected components
    count, labels = connected_components(graph, directed=True, connection="weak")
    return labels.astype(np.int64), int(count)
