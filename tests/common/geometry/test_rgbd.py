"""The RGB-D frame rule every core applies: what is refused, with which message, and depth units."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.geometry.rgbd import check_rgbd, depth_metres

H, W = 6, 8


def _frame() -> dict[str, Any]:
    return {
        "rgb": np.zeros((H, W, 3), np.uint8),
        "depth": np.full((H, W), 2.0, np.float32),
        "K": pinhole_from_hfov(W, H, 79.0),
        "T_map_cam": np.eye(4),
    }


def test_float32_metres_come_back_as_the_same_array() -> None:
    frame = _frame()
    assert check_rgbd(**frame) is frame["depth"]


def test_uint16_millimetres_become_float32_metres() -> None:
    depth = np.zeros((H, W), np.uint16)
    depth[0, :3] = (1500, 1, 65535)
    metres = check_rgbd(**{**_frame(), "depth": depth})
    assert metres.dtype == np.float32
    assert metres[0, :4].tolist() == [np.float32(1.5), np.float32(0.001), np.float32(65.535), 0.0]


def test_other_depth_units_divide_by_the_configured_count() -> None:
    depth = np.full((H, W), 4000, np.uint16)  # 0.25 mm units
    assert check_rgbd(**{**_frame(), "depth": depth}, depth_units_per_m=4000.0)[0, 0] == 1.0


def test_depth_metres_rounds_once() -> None:
    millimetres = np.arange(65536, dtype=np.uint16)
    exact = millimetres.astype(np.float64) / 1000.0
    assert np.array_equal(depth_metres(millimetres), exact.astype(np.float32))  # correctly rounded


def test_no_returns_and_non_finite_depth_are_valid() -> None:
    depth = np.full((H, W), np.nan, np.float32)
    depth[0] = np.inf
    depth[1] = -np.inf  # REP 117: a return too close to measure
    depth[2] = 0.0
    check_rgbd(**{**_frame(), "depth": depth})


def _bad_frames() -> list[tuple[dict[str, Any], str]]:
    negative = np.full((H, W), 2.0, np.float32)
    negative[0, :3] = (-1.0, -0.5, np.nan)
    reflect = np.diag([1.0, -1.0, 1.0, 1.0])
    return [
        (
            {"depth": np.full((H, W), 2.0)},
            r"depth must be a float32 \(metres\) or uint16 .* got float64 with shape 6x8",
        ),
        ({"depth": np.ones((H, W), np.int32)}, r"got int32 with shape 6x8"),
        ({"depth": np.ones((1, H, W), np.float32)}, r"got float32 with shape 1x6x8"),
        ({"depth": [[1.0]]}, r"HxW array, got list"),
        ({"depth": negative}, r"depth has 2 negative values \(down to -1 m\); depth is metres >= 0"),
        ({"rgb": np.zeros((H, W, 3), np.float32)}, "rgb must have dtype uint8, got float32"),
        ({"rgb": np.zeros((H - 1, W, 3), np.uint8)}, "rgb is 8x5 but depth is 8x6"),
        ({"K": np.eye(3)[:2]}, "K must have shape 3x3, got 2x3"),
        ({"T_map_cam": np.full((4, 4), np.nan)}, "T_map_cam must be finite, found 16 NaN or infinite values"),
        ({"T_map_cam": np.eye(4)[:3]}, "T_map_cam must have shape 4x4, got 3x4"),
        ({"T_map_cam": reflect}, "T_map_cam's rotation block has determinant -1"),
        (
            {"instance_ids": np.zeros((2, 2), np.int32)},
            r"truth.instance_ids has shape \(2, 2\), expected \(6, 8\)",
        ),
    ]


@pytest.mark.parametrize(("change", "message"), _bad_frames())
def test_malformed_frames_are_refused_naming_the_problem(change: dict[str, Any], message: str) -> None:
    with pytest.raises(ValueError, match=message):
        check_rgbd(**{**_frame(), **change})


def test_image_sides_are_bounded() -> None:
    small = {"rgb": np.zeros((H, W, 3), np.uint8), "depth": np.zeros((H, W), np.float32)}
    with pytest.raises(ValueError, match=r"the depth image is 8x6 px; each side must be 16\.\.8192 px"):
        check_rgbd(**{**_frame(), **small}, min_side_px=16)
    wide = {"rgb": np.zeros((1, 8193, 3), np.uint8), "depth": np.zeros((1, 8193), np.float32)}
    with pytest.raises(ValueError, match=r"each side must be 1\.\.8192 px"):
        check_rgbd(**{**_frame(), **wide})
