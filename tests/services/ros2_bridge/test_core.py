"""The bridge core from ROS messages to our frames, poses and grids (no Zenoh: the adapter test has it)."""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from PIL import Image as PilImage
from ros2_bridge_msgs import (
    OPTICAL_IN_BASE,
    camera_info,
    header,
    image,
    occupancy_grid,
    tf_message,
    transform,
    yaw_quaternion,
)

from sage.common.ros2.types import default_message, msg_class
from sage.services.ros2_bridge.config import Ros2BridgeConfig
from sage.services.ros2_bridge.core import BridgeCore

W, H = 8, 6


class Recorder:
    def __init__(self) -> None:
        self.rejected: list[tuple[str, str, str]] = []
        self.dropped: list[tuple[str, str]] = []

    def reject(self, stream: str, label: str, reason: str) -> None:
        self.rejected.append((stream, label, reason))

    def drop(self, stream: str, reason: str) -> None:
        self.dropped.append((stream, reason))


def make_core(**settings: object) -> tuple[BridgeCore, Recorder]:
    recorder = Recorder()
    config = Ros2BridgeConfig(instance="test", **settings)  # type: ignore[arg-type]
    core = BridgeCore(config, recorder.reject, recorder.drop)
    core.add_tf(
        tf_message(
            transform("base_link", "camera_color_optical_frame", 0.0, (0.2, 0.0, 0.9), OPTICAL_IN_BASE)
        ),
        True,
    )
    core.add_tf(tf_message(transform("map", "odom", 0.0, (1.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))), True)
    return core, recorder


def odom(core: BridgeCore, stamp: float, x: float, yaw: float) -> None:
    core.add_tf(tf_message(transform("odom", "base_link", stamp, (x, 0.0, 0.0), yaw_quaternion(yaw))), False)


def images(core: BridgeCore, stamp: float, encoding: str = "bgr8") -> np.ndarray:
    rgb = np.arange(H * W * 3, dtype=np.uint8).reshape(H, W, 3)
    core.add_image("color", image(stamp, rgb[:, :, ::-1] if encoding == "bgr8" else rgb, encoding, pad=4))
    core.add_image("depth", image(stamp + 0.004, np.full((H, W), 1500, np.uint16), "16UC1"))
    core.add_image("camera_info", camera_info(stamp, W, H, 10.0, 10.0, 3.5, 2.5))
    return rgb


def test_a_synchronised_frame_carries_the_tf_camera_pose_at_its_stamp() -> None:
    core, recorder = make_core()
    odom(core, 10.0, 0.0, 0.0)
    odom(core, 11.0, 2.0, math.pi / 2)
    rgb = images(core, 10.5)
    (frame,) = core.frames()
    np.testing.assert_array_equal(frame.rgb, rgb)
    np.testing.assert_allclose(frame.depth, 1.5)
    assert (frame.intrinsics.cx, frame.intrinsics.cy) == (4.0, 3.0)
    assert frame.header.stamp_s == 10.5 and frame.header.frame_id == "map"
    # map <- base at 10.5: odom (1, 0) + (1, 0) midway, yaw 45 deg; the camera 0.2 m ahead of it
    expected = np.array([2.0 + 0.2 * math.cos(math.pi / 4), 0.2 * math.sin(math.pi / 4), 0.9])
    np.testing.assert_allclose(frame.camera_pose.position, expected, atol=1e-9)
    forward = frame.T_map_cam[:3, 2]
    np.testing.assert_allclose(forward, [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0], atol=1e-9)
    assert recorder.rejected == []


def test_a_frame_waits_for_tf_to_reach_its_stamp_then_goes_out() -> None:
    core, recorder = make_core()
    odom(core, 10.0, 0.0, 0.0)
    images(core, 10.5)
    assert core.frames() == []  # TF ends 0.5 s before the image: beyond the 0.1 s tolerance, so it waits
    odom(core, 11.0, 1.0, 0.0)
    (frame,) = core.frames()
    assert frame.camera_pose.position[0] == pytest.approx(1.0 + 0.5 + 0.2)
    assert recorder.rejected == []


def test_a_frame_tf_never_reaches_is_refused_after_the_wait() -> None:
    core, recorder = make_core(sync={"tf_wait_s": 0.0})
    odom(core, 10.0, 0.0, 0.0)
    images(core, 10.5)
    assert core.frames() == []
    assert [(s, label) for s, label, _ in recorder.rejected] == [("rgbd", "tf")]
    assert "0.500 s after the newest transform" in recorder.rejected[0][2]


def test_images_in_another_frame_or_of_another_size_are_refused() -> None:
    core, recorder = make_core()
    odom(core, 10.0, 0.0, 0.0)
    core.add_image("color", image(10.0, np.zeros((H, W, 3), np.uint8), "rgb8", frame_id="camera_link"))
    core.add_image("depth", image(10.0, np.zeros((H, W), np.uint16), "16UC1"))
    core.add_image("camera_info", camera_info(10.0, W, H, 10.0, 10.0, 3.5, 2.5))
    core.add_image("color", image(10.1, np.zeros((H, W, 3), np.uint8), "rgb8"))
    core.add_image("depth", image(10.1, np.zeros((H - 1, W), np.uint16), "16UC1"))
    assert core.frames() == []
    assert [label for _, label, _ in recorder.rejected] == ["frame", "size"]
    assert "expected frames.camera 'camera_color_optical_frame'" in recorder.rejected[0][2]
    assert "is the depth aligned to colour?" in recorder.rejected[1][2]


def test_the_base_pose_goes_out_once_per_new_tf_stamp() -> None:
    core, _ = make_core()
    assert core.base_pose() is None  # no odom -> base yet: not connected
    odom(core, 5.0, 2.0, math.pi / 2)
    pose = core.base_pose()
    assert pose is not None and pose.header.stamp_s == 5.0
    np.testing.assert_allclose(pose.pose.position, [3.0, 0.0, 0.0])
    assert pose.pose.yaw == pytest.approx(math.pi / 2)
    assert core.base_pose() is None


def test_the_newest_map_is_converted_once_and_a_bad_one_is_counted() -> None:
    core, recorder = make_core()
    grid = np.array([[0, 100], [-1, 0]], dtype=np.int8)
    core.add_map(occupancy_grid(1.0, grid, 0.1, (-2.0, -3.0)))
    out = core.occupancy()
    assert out is not None and out.origin_xy == (-2.0, -3.0) and out.resolution_m == pytest.approx(0.1)
    np.testing.assert_array_equal(out.data, grid)
    assert core.occupancy() is None
    core.add_map(occupancy_grid(2.0, grid, 0.1, (0.0, 0.0), yaw=0.5))
    assert core.occupancy() is None
    assert [(s, label) for s, label, _ in recorder.rejected] == [("map", "rotated")]


def test_with_truth_a_frame_carries_the_simulators_instance_ids_and_labels() -> None:
    core, recorder = make_core(truth=True)
    odom(core, 10.0, 0.0, 0.0)
    ids = np.arange(H * W, dtype=np.int32).reshape(H, W)
    images(core, 10.0)
    assert core.frames() == []  # the instance ids and labels of the frame have not come yet
    core.add_image("instance_ids", image(10.0, ids, "32SC1", pad=4, big_endian=True))
    labels = {"stamp": {"sec": 10, "nanosec": 0}, "categories": {"5": "bed"}, "room_type": "bedroom"}
    core.add_labels(msg_class("std_msgs/msg/String")(data=json.dumps(labels)))
    (frame,) = core.frames()
    assert frame.truth is not None
    np.testing.assert_array_equal(frame.truth.instance_ids, ids)
    assert (frame.truth.categories, frame.truth.room_type) == ({5: "bed"}, "bedroom")
    core.add_labels(msg_class("std_msgs/msg/String")(data='{"categories": {}}'))
    assert [(s, label) for s, label, _ in recorder.rejected] == [("instance_labels", "truth")]


def test_compressed_colour_and_odometry_poses_are_read_when_configured() -> None:
    core, recorder = make_core(camera={"color_transport": "compressed"}, pose_source="odom")
    odom(core, 10.0, 0.0, 0.0)
    rgb = np.full((H, W, 3), 77, np.uint8)
    buffer = io.BytesIO()
    PilImage.fromarray(rgb).save(buffer, format="PNG")
    compressed = msg_class("sensor_msgs/msg/CompressedImage")(
        header=header(10.0, "camera_color_optical_frame"),
        format="png",
        data=np.frombuffer(buffer.getvalue(), np.uint8),
    )
    core.add_image("compressed", compressed)
    core.add_image("depth", image(10.0, np.full((H, W), 1.0, np.float32), "32FC1"))
    core.add_image("camera_info", camera_info(10.0, W, H, 10.0, 10.0, 3.5, 2.5))
    (frame,) = core.frames()
    np.testing.assert_array_equal(frame.rgb, rgb)
    odometry = msg_class("nav_msgs/msg/Odometry")(
        header=header(10.0, "odom"),
        child_frame_id="base_link",
        pose=msg_class("geometry_msgs/msg/PoseWithCovariance")(
            pose=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=0.5, y=0.25, z=0.0),
                orientation=msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=default_message("geometry_msgs/msg/TwistWithCovariance"),
    )
    core.add_odometry(odometry)
    pose = core.base_pose()
    assert pose is not None
    np.testing.assert_allclose(pose.pose.position, [1.5, 0.25, 0.0])  # map <- odom is (1, 0, 0)
    assert recorder.rejected == []
