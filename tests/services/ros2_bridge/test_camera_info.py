"""CameraInfo to our intrinsics: the half-pixel principal point, binning, ROI, P and distortion."""

from __future__ import annotations

import numpy as np
import pytest
from ros2_bridge_msgs import camera_info

from sage.common.geometry.camera import backproject
from sage.common.schemas import CameraIntrinsics
from sage.services.ros2_bridge.camera_info import camera_info_to_intrinsics
from sage.services.ros2_bridge.rejection import RosInputError


def convert(msg: object, rectified: bool = False, ignore_distortion: bool = False) -> CameraIntrinsics:
    return camera_info_to_intrinsics(msg, rectified, ignore_distortion).intrinsics


def test_the_principal_point_moves_by_half_a_pixel() -> None:
    # ROS: the centre of a 640x480 image is at (319.5, 239.5); ours puts it at (320, 240)
    k = convert(camera_info(0.0, 640, 480, 525.0, 526.0, 319.5, 239.5))
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (640, 480, 525.0, 526.0, 320.0, 240.0)


def test_the_pixel_ros_puts_on_the_optical_axis_lifts_onto_it() -> None:
    """ROS projects the optical axis onto pixel (cx_ros, cy_ros); our back-projection of it is on the axis."""
    k = convert(camera_info(0.0, 640, 480, 500.0, 500.0, 300.0, 200.0))
    point = backproject(np.array([300]), np.array([200]), np.array([2.0]), k.K)
    np.testing.assert_allclose(point, [[0.0, 0.0, 2.0]], atol=1e-12)


def test_binning_scales_in_pixel_corner_coordinates() -> None:
    k = convert(camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5, binning=2))
    assert (k.width, k.height, k.fx, k.cx, k.cy) == (320, 240, 250.0, 160.0, 120.0)


def test_a_region_of_interest_shifts_the_principal_point() -> None:
    k = convert(camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5, roi=(100, 50, 200, 100)))
    assert (k.width, k.height, k.cx, k.cy) == (200, 100, 220.0, 190.0)


def test_a_roi_outside_the_image_is_refused() -> None:
    with pytest.raises(RosInputError, match=r"ROI 600x100 at \(100, 0\) does not lie inside 640x480"):
        convert(camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5, roi=(100, 0, 600, 100)))


def test_distortion_on_an_unrectified_image_is_refused_or_accepted_knowingly() -> None:
    msg = camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5, d=(0.1, -0.05, 0.0, 0.0, 0.0))
    with pytest.raises(RosInputError, match=r"plumb_bob distortion .* set camera\.rectified") as exc:
        convert(msg)
    assert exc.value.label == "distortion"
    assert camera_info_to_intrinsics(msg, rectified=False, ignore_distortion=True).distorted


def test_a_rectified_image_takes_p_and_ignores_distortion() -> None:
    msg = camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5, d=(0.1, 0.0, 0.0, 0.0, 0.0))
    msg.p = np.array([480.0, 0.0, 310.5, 0.0, 0.0, 481.0, 230.5, 0.0, 0.0, 0.0, 1.0, 0.0])
    k = convert(msg, rectified=True)
    assert (k.fx, k.fy, k.cx, k.cy) == (480.0, 481.0, 311.0, 231.0)
    msg.p[3] = -30.0  # a right camera's baseline term
    with pytest.raises(RosInputError, match="baseline term"):
        convert(msg, rectified=True)


def test_skew_and_zero_focal_length_are_refused() -> None:
    msg = camera_info(0.0, 640, 480, 500.0, 500.0, 319.5, 239.5)
    msg.k = msg.k.copy()
    msg.k[1] = 0.5
    with pytest.raises(RosInputError, match="not a pinhole matrix"):
        convert(msg)
    with pytest.raises(RosInputError, match="not a pinhole matrix"):
        convert(camera_info(0.0, 640, 480, 0.0, 500.0, 319.5, 239.5))
