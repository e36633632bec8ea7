"""SDF pose algebra: roll-pitch-yaw convention, parsing, composition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sage.scenes.importers.transforms import apply, parse_pose, pose_matrix, rpy_matrix, yaw_of


def test_rpy_is_fixed_axis_x_then_y_then_z() -> None:
    # roll 90° turns y onto z; then yaw 90° turns x onto y: Rz(90) Rx(90) maps
    # x -> y, y -> z (roll) -> z (yaw leaves z), z -> -y (roll) -> x (yaw: -y -> x)
    R = rpy_matrix(math.pi / 2, 0.0, math.pi / 2)
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0], atol=1e-12)


def test_pitch_turns_x_down() -> None:
    # pitch +90° about y: x -> -z
    np.testing.assert_allclose(rpy_matrix(0.0, math.pi / 2, 0.0) @ [1, 0, 0], [0, 0, -1], atol=1e-12)


def test_parse_and_compose() -> None:
    parent = parse_pose("1 2 3 0 0 1.5707963267948966")
    child = parse_pose(" 1 0 0  0 0 0 ")
    # the child's origin is 1 m along the parent's x axis, which points along world +y
    np.testing.assert_allclose(apply(parent @ child, np.zeros((1, 3))), [[1, 3, 3]], atol=1e-12)
    assert yaw_of(parent @ child) == pytest.approx(math.pi / 2)
    np.testing.assert_array_equal(parse_pose(None), np.eye(4))
    np.testing.assert_array_equal(parse_pose("  "), np.eye(4))


@pytest.mark.parametrize("text", ["1 2 3", "1 2 3 4 5 6 7", "1 2 x 0 0 0"])
def test_bad_pose_text_is_rejected(text: str) -> None:
    with pytest.raises(ValueError, match="six numbers"):
        parse_pose(text)


def test_non_finite_pose_is_rejected() -> None:
    with pytest.raises(ValueError, match="finite"):
        pose_matrix(0.0, math.inf, 0.0)


def test_yaw_of_an_upright_x_axis_uses_y() -> None:
    # pitch -90° points x straight up; the y axis still points along world +y: heading 0
    assert yaw_of(pose_matrix(0, 0, 0, 0, -math.pi / 2, 0)) == pytest.approx(0.0, abs=1e-9)
