"""Rigid-transform checks, frame changes and the one ``wrap_angle``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.common.geometry.frames import camera_to_map, check_rigid, rigid_inverse, wrap_angle


def _pose(yaw: float, t: tuple[float, float, float]) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    T[:3, 3] = t
    return T


def test_camera_to_map_applies_rotation_then_translation() -> None:
    # a quarter turn maps +x to +y, then the translation (1, 2, 0.5) is added
    T = _pose(math.pi / 2, (1.0, 2.0, 0.5))
    np.testing.assert_allclose(camera_to_map(np.array([[1.0, 0.0, 0.0]]), T), [[1.0, 3.0, 0.5]], atol=1e-15)


def test_camera_to_map_rounds_as_the_einsum_it_replaced() -> None:
    # recorded runs lifted their points with np.einsum("ij,nj->ni"); the written-out sums keep every bit
    rng = np.random.default_rng(3)
    for k in range(5):
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T = np.eye(4)
        T[:3, :3] = R * np.sign(np.linalg.det(R))
        T[:3, 3] = rng.normal(size=3) * 10.0
        points = rng.normal(size=(1000, 3)) * 10.0 ** rng.uniform(-3, 2, size=(1000, 1))
        expected = np.einsum("ij,nj->ni", T[:3, :3], points) + T[:3, 3]
        assert np.array_equal(camera_to_map(points, T), expected), k
    assert camera_to_map(np.zeros((0, 3)), np.eye(4)).shape == (0, 3)


def test_rigid_inverse_undoes_the_transform() -> None:
    T = _pose(0.7, (1.0, -2.0, 0.3))
    np.testing.assert_allclose(rigid_inverse(T) @ T, np.eye(4), atol=1e-15)


def test_a_rigid_transform_passes_unchanged() -> None:
    T = _pose(2.0, (1.0, 2.0, 3.0))
    assert check_rigid(T, "T") is T


def _with(T: np.ndarray, rows: slice, cols: slice, value: object) -> np.ndarray:
    out = T.copy()
    out[rows, cols] = value
    return out


@pytest.mark.parametrize(
    ("T", "message"),
    [
        (np.eye(4)[:3], "T_map_cam must have shape 4x4, got 3x4"),
        (np.eye(4, dtype=np.float32), "T_map_cam must have dtype float64, got float32"),
        (_with(np.eye(4), slice(0, 1), slice(3, 4), np.nan), "T_map_cam must be finite, found 1 NaN"),
        (
            _with(np.eye(4), slice(1, 2), slice(3, 4), np.inf),
            "T_map_cam must be finite, found 1 NaN or infinite",
        ),
        (_with(np.eye(4), slice(3, 4), slice(0, 1), 0.5), r"T_map_cam's last row must be \[0, 0, 0, 1\]"),
        # singular: a rotation block of zeros is not orthonormal (|R^T R - I| = 1)
        (_with(np.eye(4), slice(0, 3), slice(0, 3), 0.0), "not orthonormal: .* reaches 1 "),
        (_with(np.eye(4), slice(0, 3), slice(0, 3), 1.1 * np.eye(3)), "not orthonormal: .* reaches 0.21 "),
        # a mirror is orthonormal but has determinant -1
        (
            np.diag([1.0, 1.0, -1.0, 1.0]),
            "rotation block has determinant -1; a rotation has determinant \\+1",
        ),
    ],
)
def test_non_rigid_transforms_are_refused_with_the_reason(T: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_rigid(T, "T_map_cam")


def test_last_row_rounding_within_1e_9_is_accepted() -> None:
    check_rigid(_with(np.eye(4), slice(3, 4), slice(0, 1), 1e-12), "T")


def test_wrap_angle_at_plus_and_minus_pi_keeps_the_sign() -> None:
    # exactly +-pi is a tie between two multiples of 2 pi: the even one (n = 0) wins, as in math.remainder
    assert wrap_angle(math.pi) == math.pi
    assert wrap_angle(-math.pi) == -math.pi
    assert wrap_angle(3 * math.pi) == -math.pi  # n = 2, not 1
    np.testing.assert_array_equal(
        wrap_angle(np.array([math.pi, -math.pi, 3 * math.pi])), [math.pi, -math.pi, -math.pi]
    )


def test_wrap_angle_folds_by_whole_turns() -> None:
    assert wrap_angle(0.5 + 2 * math.pi) == pytest.approx(0.5, abs=1e-15)
    assert wrap_angle(-0.5 - 4 * math.pi) == pytest.approx(-0.5, abs=1e-14)
    assert wrap_angle(math.pi + 0.1) == pytest.approx(-math.pi + 0.1, abs=1e-15)


def test_angles_already_in_range_come_back_unchanged() -> None:
    # the remainder is exact: a heading wrapped every step does not drift
    angles = np.linspace(-math.pi, math.pi, 1001)
    np.testing.assert_array_equal(wrap_angle(angles), angles)
    assert all(wrap_angle(float(a)) == a for a in angles)


def test_arrays_and_scalars_agree_with_math_remainder_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    angles = np.concatenate(
        [rng.uniform(-50.0, 50.0, 20_000), rng.uniform(-1e-3, 1e-3, 1000), [0.0, -0.0, 1e9]]
    )
    expected = np.array([math.remainder(a, 2 * math.pi) for a in angles])
    np.testing.assert_array_equal(wrap_angle(angles), expected)
    np.testing.assert_array_equal(np.signbit(wrap_angle(angles)), np.signbit(expected))
    assert isinstance(wrap_angle(1.0), float)


def test_arrays_within_one_turn_take_the_shortcut_with_the_same_bits() -> None:
    # a difference of two wrapped headings lies in (-2 pi, 2 pi): the shortcut must match the full rule
    rng = np.random.default_rng(1)
    edges = [math.pi, -math.pi, np.nextafter(math.pi, 4.0), np.nextafter(-math.pi, -4.0), 1.5 * math.pi]
    edges += [np.nextafter(2 * math.pi, 0.0), np.nextafter(-2 * math.pi, 0.0), -0.0]
    for angles in (
        rng.uniform(-2 * math.pi, 2 * math.pi, 20_000),
        np.array(edges),
        rng.uniform(0.0, 6.0, 99),
    ):
        expected = np.array([math.remainder(a, 2 * math.pi) for a in angles])
        np.testing.assert_array_equal(wrap_angle(angles), expected)
        np.testing.assert_array_equal(np.signbit(wrap_angle(angles)), np.signbit(expected))
    assert np.isnan(wrap_angle(np.array([0.5, np.nan]))[1])
    assert wrap_angle(np.zeros(0)).shape == (0,)
