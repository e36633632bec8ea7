"""3D lifting (thesis eq. 21 to 25) against a synthetic scene of known geometry, and the grouping step.

The scene is ray-cast analytically here (a floor plane, a sphere, a square patch on a wall) from a
camera on a robot at a known pose, pitched down like a real head camera; lifted points must land on the
true surfaces within 1 cm.
"""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.camera import pinhole_from_hfov
from sage.services.detector.lifting import (
    SemanticPoints,
    detection_nodes,
    instance_maps,
    largest_cluster,
    lift_semantic_pixels,
)

R_BASE_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
CM = 0.01


def camera_pose(
    x: float, y: float, yaw: float, height_m: float = 0.88, pitch_down: float = 0.0
) -> np.ndarray:
    """T_map_cam of a camera on a base at (x, y, yaw), pitched down by ``pitch_down`` radians."""
    cz, sz, cy, sy = np.cos(yaw), np.sin(yaw), np.cos(pitch_down), np.sin(pitch_down)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    T = np.eye(4)
    T[:3, :3] = rz @ ry @ R_BASE_OPTICAL
    T[:3, 3] = (x, y, height_m)
    return T


def rays(K: np.ndarray, T: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Map-frame origin and per-pixel directions scaled so that the ray parameter is the z-depth."""
    v, u = np.mgrid[:height, :width]
    d_cam = np.stack(
        [(u + 0.5 - K[0, 2]) / K[0, 0], (v + 0.5 - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1
    )
    return T[:3, 3], d_cam @ T[:3, :3].T


def sphere_hit(origin: np.ndarray, d: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    oc = origin - centre
    a = np.einsum("...i,...i", d, d)
    b = 2.0 * d @ oc
    c = oc @ oc - radius**2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore"):
        t = (-b - np.sqrt(disc)) / (2 * a)
    return np.where(disc >= 0, t, np.inf)


def test_points_land_on_the_floor_and_the_sphere_within_1_cm() -> None:
    width, height = 320, 240
    K = pinhole_from_hfov(width, height, 79.0)
    T = camera_pose(1.2, -0.7, 0.6, pitch_down=np.radians(15))
    origin, d = rays(K, T, width, height)
    centre = T[:3, 3] + 2.5 * np.array([np.cos(0.6), np.sin(0.6), 0.0]) - np.array([0.0, 0.0, 0.88 - 0.3])
    radius = 0.3
    with np.errstate(divide="ignore"):
        t_floor = np.where(d[..., 2] < 0, -origin[2] / d[..., 2], np.inf)
    t_sphere = sphere_hit(origin, d, centre, radius)
    depth = np.minimum(t_floor, t_sphere)
    ids = np.where(t_sphere < t_floor, 1, np.where(np.isfinite(t_floor), 2, 0)).astype(np.int32)
    depth = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    scores = np.where(ids == 1, 0.9, 0.4).astype(np.float32)

    lifted = lift_semantic_pixels(depth, K, T, ids, scores, 0.05, 10.0)

    on_sphere = lifted.instance_ids == 1
    assert on_sphere.sum() > 500
    sphere_error = np.abs(np.linalg.norm(lifted.points[on_sphere] - centre, axis=1) - radius)
    floor_error = np.abs(lifted.points[~on_sphere][:, 2])
    assert sphere_error.max() < CM
    assert floor_error.max() < CM
    np.testing.assert_allclose(lifted.scores[on_sphere], 0.9)
    assert np.all(lifted.scores[~on_sphere] == np.float32(0.4))
    assert len(lifted.points) == int(((ids > 0) & (depth >= 0.05) & (depth <= 10.0)).sum())


def test_a_fronto_parallel_square_lifts_to_its_known_centre_within_1_cm() -> None:
    width, height = 640, 480
    K = pinhole_from_hfov(width, height, 79.0)
    yaw = -2.1
    T = camera_pose(-3.0, 4.0, yaw)
    forward, left = np.array([np.cos(yaw), np.sin(yaw), 0.0]), np.array([-np.sin(yaw), np.cos(yaw), 0.0])
    wall_distance = 3.0
    square_centre = T[:3, 3] + wall_distance * forward + 0.4 * left + np.array([0.0, 0.0, 0.25])
    origin, d = rays(K, T, width, height)
    depth = np.full((height, width), wall_distance, dtype=np.float32)  # wall normal along the optical axis
    hits = origin + d * wall_distance
    offset = hits - square_centre
    ids = ((np.abs(offset @ left) <= 0.3) & (np.abs(offset[..., 2]) <= 0.3)).astype(np.int32)
    lifted = lift_semantic_pixels(depth, K, T, ids, ids.astype(np.float32), 0.05, 10.0)
    nodes = detection_nodes(lifted, voxel_size_m=0.03, tolerance_m=0.15, min_points=20)
    assert len(nodes) == 1
    assert np.linalg.norm(nodes[0].centroid - square_centre) < CM
    assert nodes[0].n_points == int(ids.sum())
    assert nodes[0].confidence == pytest.approx(1.0)


@pytest.mark.parametrize("bad", [0.0, np.nan, np.inf, -np.inf, 12.0, 0.01])
def test_invalid_depth_is_skipped(bad: float) -> None:
    K = pinhole_from_hfov(32, 24, 79.0)
    depth = np.full((24, 32), 2.0, dtype=np.float32)
    depth[:5] = bad
    ids = np.ones((24, 32), dtype=np.int32)
    lifted = lift_semantic_pixels(depth, K, np.eye(4), ids, np.ones((24, 32), np.float32), 0.05, 10.0)
    assert len(lifted.points) == 19 * 32
    assert np.isfinite(lifted.points).all()


def test_overlapping_masks_go_to_the_more_confident_detection() -> None:
    masks = np.zeros((2, 4, 4), dtype=bool)
    masks[0, :, :3] = True
    masks[1, :, 1:] = True
    ids, scores = instance_maps(masks, np.array([0.5, 0.8], dtype=np.float32))
    assert ids[0].tolist() == [1, 2, 2, 2]
    assert scores[0].tolist() == pytest.approx([0.5, 0.8, 0.8, 0.8])


def test_mask_bleed_onto_the_wall_behind_is_dropped() -> None:
    rng = np.random.default_rng(0)
    chair = rng.uniform([1.8, -0.2, 0.3], [2.2, 0.2, 0.7], size=(800, 3))
    wall = rng.uniform([4.0, -0.3, 0.2], [4.01, 0.3, 0.8], size=(200, 3))
    points = np.concatenate([chair, wall])
    chosen = largest_cluster(points, voxel_size_m=0.03, tolerance_m=0.15)
    assert chosen[:800].all() and not chosen[800:].any()
    lifted = SemanticPoints(points, np.full(1000, 0.7, np.float32), np.ones(1000, np.int32))
    (node,) = detection_nodes(lifted, 0.03, 0.15, 20)
    assert np.linalg.norm(node.centroid - [2.0, 0.0, 0.5]) < 0.02
    assert node.n_points == 800


def test_instances_with_too_few_points_give_no_node() -> None:
    points = np.zeros((10, 3))
    lifted = SemanticPoints(points, np.ones(10, np.float32), np.ones(10, np.int32))
    assert detection_nodes(lifted, 0.03, 0.15, min_points=20) == []
