"""Pinhole intrinsics and back-projection, checked by hand on small numbers."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.geometry.camera import backproject, check_pinhole, pinhole_from_hfov


def test_a_90_degree_hfov_puts_the_focal_length_at_half_the_width() -> None:
    # tan(45 deg) = 1, so f = (640 / 2) / 1 = 320 (up to tan's rounding); the principal point is the centre
    K = pinhole_from_hfov(640, 480, 90.0)
    np.testing.assert_allclose(K, [[320.0, 0.0, 320.0], [0.0, 320.0, 240.0], [0.0, 0.0, 1.0]], rtol=1e-15)


def test_a_back_projected_pixel_by_hand() -> None:
    # f = 100, (cx, cy) = (50, 40); pixel (u, v) = (69, 9) has its centre at (69.5, 9.5), so at 2 m depth
    # x = (69.5 - 50) / 100 * 2 = 0.39 and y = (9.5 - 40) / 100 * 2 = -0.61
    K = np.array([[100.0, 0.0, 50.0], [0.0, 100.0, 40.0], [0.0, 0.0, 1.0]])
    point = backproject(np.array([69]), np.array([9]), np.array([2.0], np.float32), K)
    np.testing.assert_allclose(point, [[0.39, -0.61, 2.0]], atol=1e-12)


def test_the_principal_pixel_lies_on_the_optical_axis() -> None:
    K = pinhole_from_hfov(4, 2, 79.0)  # centre (2, 1): pixel (1.5, 0.5) is the image centre
    point = backproject(np.array([1.5]), np.array([0.5]), np.array([3.0]), K)
    np.testing.assert_array_equal(point, [[0.0, 0.0, 3.0]])


def test_backprojection_inverts_the_pinhole_projection() -> None:
    K = pinhole_from_hfov(320, 240, 79.0)
    points = np.array([[0.3, -0.2, 2.0], [-1.0, 0.5, 4.5], [0.0, 0.0, 0.7]])
    u = K[0, 0] * points[:, 0] / points[:, 2] + K[0, 2] - 0.5
    v = K[1, 1] * points[:, 1] / points[:, 2] + K[1, 2] - 0.5
    np.testing.assert_allclose(backproject(u, v, points[:, 2], K), points, atol=1e-12)


@pytest.mark.parametrize(
    ("K", "message"),
    [
        (np.eye(3)[:2], "K must have shape 3x3, got 2x3"),
        (np.eye(3, dtype=np.float32), "K must have dtype float64, got float32"),
        (np.array([[1.0, 0.5, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]), "K must be a pinhole matrix"),
        (np.array([[1.0, 0.0, 1.0], [0.2, 1.0, 1.0], [0.0, 0.0, 1.0]]), "K must be a pinhole matrix"),
        (np.array([[-1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.0, 1.0]]), "with fx, fy > 0"),
        (np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [0.0, 0.1, 1.0]]), "K must be a pinhole matrix"),
        (np.full((3, 3), np.nan), "K must be finite"),
    ],
)
def test_non_pinhole_matrices_are_refused(K: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_pinhole(K)
