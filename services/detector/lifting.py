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

from sage.common.geometry.camera import backproject
from sage.common.geometry.clustering import euclidean_clusters, voxel_downsample
from sage.common.geometry.frames import camera_to_map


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
    points = camera_to_map(backproject(u, v, depth[keep], K), T_map_cam)
    return SemanticPoints(points=points, scores=score_map[keep], instance_ids=instance_ids[keep])


def largest_cluster(points: np.ndarray, voxel_size_m: float, tolerance_m: float) -> np.ndarray:
    """Boolean selection of the points in the largest proximity cluster.

    The points are first binned into voxels of ``voxel_size_m`` (clustering voxel centroids keeps the cost
    bounded whatever the image resolution); a point belongs to its voxel's cluster, and clusters are
    compared by their number of points. A mask that bleeds over the object's outline onto the wall or
    floor behind it yields a second, smaller cluster that is dropped (VLFM keeps the largest cluster too).
    """
    voxels = voxel_downsample(points, voxel_size_m)
    labels, _ = euclidean_clusters(voxels.centroids, tolerance_m)
    points_per_label = np.bincount(labels, weights=voxels.counts)
    return labels[voxels.voxel_of_point] == int(np.argmax(points_per_label))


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
