"""Lifting instance masks to 3D and grouping the points into detection nodes (thesis section 3.4).

Each detected pixel becomes an augmented semantic point ``(x, y, z, s, id)`` in the map frame
(eq. 21 to 25); points of one instance are then grouped by spatial proximity and the largest group
becomes the instance's detection graph node: its centroid and the mean confidence of its points.
Pixel coordinates follow docs/architecture.md: pixel (u, v) has its centre at (u + 0.5, v + 0.5).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree


class DetectionNode(NamedTuple):
    """One detection graph node: the frame's instance id, map-frame centroid, mean confidence, support."""

    instance_id: int
    centroid: np.ndarray
    confidence: float
    n_points: int


@dataclass(frozen=True)
class SemanticPoints:
    """Augmented semantic points of thesis eq. 25: positions (n, 3) map frame, scores (n,), ids (n,)."""

    points: np.ndarray
    scores: np.ndarray
    instance_ids: np.ndarray


def backproject(u: np.ndarray, v: np.ndarray, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points ``z K^-1 [u + 0.5, v + 0.5, 1]^T`` of pixels with depth ``z`` (thesis eq. 21, 22).

    ``K`` is the pinhole matrix of eq. 21; the optical frame is x right, y down, z forward. Returns (n, 3).
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z = depth.astype(np.float64)
    x = (u + 0.5 - cx) / fx * z
    y = (v + 0.5 - cy) / fy * z
    return np.stack([x, y, z], axis=-1)


def camera_to_map(points_cam: np.ndarray, T_map_cam: np.ndarray) -> np.ndarray:
    """Apply ``T_map<-cam = [R t; 0 1]`` to camera-frame points, dropping the homogeneous 1 (eq. 23, 24)."""
    return points_cam @ T_map_cam[:3, :3].T + T_map_cam[:3, 3]


def valid_depth(depth: np.ndarray, depth_min_m: float, depth_max_m: float) -> np.ndarray:
    """Pixels whose depth is a real return: finite and within ``[depth_min_m, depth_max_m]`` (0 = none)."""
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth >= depth_min_m) & (depth <= depth_max_m) & (depth > 0)


def instance_maps(masks: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The instance-id mask (0 = none, detection k -> k + 1) and per-pixel score mask of the detections.

    Where masks overlap, the more confident detection owns the pixel, so every pixel lifts to at most
    one point and one instance (the thesis' instance ID mask and score mask).
    """
    height, width = masks.shape[1:]
    ids = np.zeros((height, width), dtype=np.int32)
    score_map = np.zeros((height, width), dtype=np.float32)
    for k in np.argsort(scores, kind="stable"):
        ids[masks[k]] = k + 1
        score_map[masks[k]] = scores[k]
    return ids, score_map


def lift_semantic_pixels(
    depth: np.ndarray,
    K: np.ndarray,
    T_map_cam: np.ndarray,
    instance_ids: np.ndarray,
    score_map: np.ndarray,
    depth_min_m: float,
    depth_max_m: float,
) -> SemanticPoints:
    """Augmented semantic points ``q = [P_map, s(u, v), id(u, v)]`` of every labelled pixel (thesis eq. 25).

    Pixels with ``instance_ids == 0`` or invalid depth (zero, NaN, infinite, outside the range) are
    skipped. The semantic attributes are carried over unchanged from the image.
    """
    keep = (instance_ids > 0) & valid_depth(depth, depth_min_m, depth_max_m)
    v, u = np.nonzero(keep)
    points = camera_to_map(backproject(u.astype(np.float64), v.astype(np.float64), depth[keep], K), T_map_cam)
    return SemanticPoints(points=points, scores=score_map[keep], instance_ids=instance_ids[keep])


def euclidean_clusters(points: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Connected components of the graph linking points closer than ``tolerance_m``; a label per point."""
    if len(points) == 0:
        return np.zeros(0, dtype=np.int64)
    pairs = cKDTree(points).query_pairs(tolerance_m, output_type="ndarray")
    n = len(points)
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def largest_cluster(points: np.ndarray, voxel_size_m: float, tolerance_m: float) -> np.ndarray:
    """Boolean selection of the points in the largest proximity cluster.

    The points are first binned into voxels of ``voxel_size_m`` (clustering voxel centroids keeps the cost
    bounded whatever the image resolution); a point belongs to its voxel's cluster, and clusters are
    compared by their number of points. A mask that bleeds over the object's outline onto the wall or
    floor behind it yields a second, smaller cluster that is dropped (VLFM keeps the largest cluster too).
    """
    cells = np.floor(points / voxel_size_m).astype(np.int64)
    cells -= cells.min(axis=0)
    extent = cells.max(axis=0) + 1
    keys = (cells[:, 0] * extent[1] + cells[:, 1]) * extent[2] + cells[:, 2]  # one integer per voxel
    _, voxel_of_point, counts = np.unique(keys, return_inverse=True, return_counts=True)
    centroids = np.zeros((len(counts), 3))
    np.add.at(centroids, voxel_of_point, points)
    centroids /= counts[:, None]
    labels = euclidean_clusters(centroids, tolerance_m)
    points_per_label = np.bincount(labels, weights=counts)
    return labels[voxel_of_point] == int(np.argmax(points_per_label))


def detection_nodes(
    lifted: SemanticPoints, voxel_size_m: float, tolerance_m: float, min_points: int
) -> list[DetectionNode]:
    """One node per instance: centroid and mean confidence of its largest spatial cluster (thesis 3.4).

    Detection nodes use the mean score (not memory's 75th percentile) because promptable detector
    confidences are comparatively reliable; instances supported by fewer than ``min_points`` points
    (tiny or mostly depth-less masks) give no node.
    """
    nodes: list[DetectionNode] = []
    for instance_id in np.unique(lifted.instance_ids):
        mine = lifted.instance_ids == instance_id
        points = lifted.points[mine]
        if len(points) < min_points:
            continue
        chosen = largest_cluster(points, voxel_size_m, tolerance_m)
        n_points = int(chosen.sum())
        if n_points < min_points:
            continue
        nodes.append(
            DetectionNode(
                instance_id=int(instance_id),
                centroid=points[chosen].mean(axis=0),
                confidence=float(lifted.scores[mine][chosen].mean()),
                n_points=n_points,
            )
        )
    return nodes
