"""The robot double's ROS 2 messages follow the conventions a ROS 2 RGB-D robot's drivers use."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from sage.common.ros2.actions import GoalStatus
from sage.common.ros2.types import deserialize, serialize, stamp_to_s
from sage.ros2 import messages
from sage.ros2.config import DoubleFrames, RobotDoubleConfig, robot_topics
from sage.ros2.nav2_actions import NAVIGATE_CODES, SPIN_CODES, goal_yaw, outcome
from sage.services.sim.config import CameraConfig
from sage.services.sim.navigation import ActionStatus
from sage.services.sim.render import camera_pose


def roundtrip(msg: object, typename: str) -> object:
    return deserialize(serialize(msg, typename), typename)


def test_camera_info_moves_the_principal_point_to_ros_pixel_centres() -> None:
    K = np.array([[200.0, 0.0, 160.0], [0.0, 200.0, 120.0], [0.0, 0.0, 1.0]])
    info = roundtrip(messages.camera_info(3.25, "cam", K, 320, 240), "sensor_msgs/msg/CameraInfo")
    assert list(info.k) == [200.0, 0.0, 159.5, 0.0, 200.0, 119.5, 0.0, 0.0, 1.0]
    assert list(info.p) == [200.0, 0.0, 159.5, 0.0, 0.0, 200.0, 119.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    assert info.distortion_model == "plumb_bob" and not np.any(info.d)
    assert (info.width, info.height, info.header.frame_id) == (320, 240, "cam")
    assert stamp_to_s(info.header.stamp) == pytest.approx(3.25)


def test_depth_is_millimetres_or_metres_and_no_return_reads_zero() -> None:
    depth = np.array([[1.2344, 0.0], [np.nan, np.inf]], dtype=np.float32)
    mm = roundtrip(messages.depth_image(0.0, "cam", depth, "16UC1"), "sensor_msgs/msg/Image")
    assert (mm.encoding, mm.step, mm.is_bigendian) == ("16UC1", 4, 0)
    assert np.frombuffer(mm.data.tobytes(), "<u2").tolist() == [1234, 0, 0, 0]
    m = roundtrip(messages.depth_image(0.0, "cam", depth, "32FC1"), "sensor_msgs/msg/Image")
    assert m.encoding == "32FC1" and m.step == 8
    assert np.frombuffer(m.data.tobytes(), "<f4").tolist() == pytest.approx([1.2344, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="16UC1 or 32FC1"):
        messages.depth_image(0.0, "cam", depth, "mono16")


def test_colour_image_is_rgb8_row_major() -> None:
    rgb = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3)
    img = roundtrip(messages.color_image(1.0, "cam", rgb), "sensor_msgs/msg/Image")
    assert (img.height, img.width, img.encoding, img.step) == (2, 3, "rgb8", 9)
    assert np.array_equal(np.frombuffer(img.data.tobytes(), np.uint8).reshape(2, 3, 3), rgb)


def test_static_tf_puts_the_optical_frame_on_the_base_like_a_ros_camera_driver() -> None:
    frames = DoubleFrames()
    T = camera_pose((0.0, 0.0, 0.0), CameraConfig())
    tf = roundtrip(messages.static_tf(0.0, T, frames), "tf2_msgs/msg/TFMessage")
    (t,) = tf.transforms
    assert (t.header.frame_id, t.child_frame_id) == ("base_link", "camera_color_optical_frame")
    q = t.transform.rotation
    sign = 1.0 if q.w > 0 else -1.0  # (-0.5, 0.5, -0.5, 0.5): optical z along base +x, y down
    assert [sign * c for c in (q.x, q.y, q.z, q.w)] == pytest.approx([-0.5, 0.5, -0.5, 0.5])
    assert t.transform.translation.z == pytest.approx(CameraConfig().mount_height_m)


def test_dynamic_tf_is_map_odom_identity_then_the_base_pose() -> None:
    tf = roundtrip(
        messages.dynamic_tf(2.0, (1.0, -2.0, math.pi / 2), DoubleFrames()), "tf2_msgs/msg/TFMessage"
    )
    map_odom, odom_base = tf.transforms
    assert (map_odom.header.frame_id, map_odom.child_frame_id) == ("map", "odom")
    assert map_odom.transform.rotation.w == pytest.approx(1.0)
    assert (odom_base.header.frame_id, odom_base.child_frame_id) == ("odom", "base_link")
    assert (odom_base.transform.translation.x, odom_base.transform.translation.y) == pytest.approx(
        (1.0, -2.0)
    )
    assert odom_base.transform.rotation.z == pytest.approx(math.sin(math.pi / 4))


def test_occupancy_grid_keeps_rows_along_y_from_the_origin() -> None:
    grid = np.array([[0, 100, -1], [0, 0, 100]], dtype=np.int8)
    msg = roundtrip(
        messages.occupancy_grid(1.0, "map", grid, 0.05, (-1.0, 2.0)), "nav_msgs/msg/OccupancyGrid"
    )
    assert (msg.info.width, msg.info.height, msg.info.resolution) == (3, 2, pytest.approx(0.05))
    assert (msg.info.origin.position.x, msg.info.origin.position.y) == (-1.0, 2.0)
    assert msg.data.tolist() == [0, 100, -1, 0, 0, 100]


def test_instance_labels_carry_the_stamp_of_their_image() -> None:
    msg = messages.instance_labels(12.5, {3: "bed", 1: "chair"}, "bedroom")
    body = json.loads(msg.data)
    assert body == {
        "stamp": {"sec": 12, "nanosec": 500000000},
        "categories": {"1": "chair", "3": "bed"},
        "room_type": "bedroom",
    }


def status(state: str, reason: str = "") -> ActionStatus:
    return ActionStatus(action_id=1, kind="goto", state=state, reason=reason, message=reason)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("state", "reason", "expected"),
    [
        ("succeeded", "", (GoalStatus.SUCCEEDED, 0)),
        ("canceled", "canceled", (GoalStatus.CANCELED, 0)),
        ("canceled", "preempted", (GoalStatus.ABORTED, 0)),
        ("failed", "no_path", (GoalStatus.ABORTED, 208)),
        ("failed", "goal_outside_map", (GoalStatus.ABORTED, 204)),
        ("failed", "goal_in_obstacle", (GoalStatus.ABORTED, 206)),
        ("failed", "blocked", (GoalStatus.ABORTED, 105)),
        ("timeout", "timeout", (GoalStatus.ABORTED, 107)),
    ],
)
def test_navigate_results_carry_nav2_jazzy_codes(state: str, reason: str, expected: tuple[int, int]) -> None:
    end = outcome(status(state, reason), NAVIGATE_CODES)
    assert (end.status, end.error_code) == expected


def test_spin_timeout_and_preemption() -> None:
    assert outcome(status("timeout", "timeout"), SPIN_CODES).error_code == 701
    preempted = outcome(status("canceled", "canceled"), SPIN_CODES, preempted=True)
    assert (preempted.status, preempted.error_msg) == (GoalStatus.ABORTED, "preempted by a new goal")


def test_goal_yaw_reads_the_heading_and_refuses_a_non_unit_quaternion() -> None:
    class Q:
        def __init__(self, x: float, y: float, z: float, w: float) -> None:
            self.x, self.y, self.z, self.w = x, y, z, w

    assert goal_yaw(Q(0.0, 0.0, math.sin(0.4), math.cos(0.4))) == pytest.approx(0.8)
    with pytest.raises(ValueError, match="unit quaternion"):
        goal_yaw(Q(0.0, 0.0, 0.0, 0.0))


def test_default_topics_are_the_bridge_defaults() -> None:
    """The double publishes exactly where the bridge listens by default (docs/robot.md)."""
    from sage.services.ros2_bridge.config import Ros2BridgeConfig

    bridge = Ros2BridgeConfig().model_dump()
    topics = robot_topics()
    names = json.dumps(bridge)
    for topic in (
        "/camera/color/image_raw",
        "/camera/aligned_depth_to_color/image_raw",
        "/camera/color/camera_info",
        "/tf",
        "/tf_static",
        "/map",
    ):
        assert topic in topics and f'"{topic}"' in names
    frames = RobotDoubleConfig().frames
    for frame in (frames.map, frames.odom, frames.base, frames.camera):
        assert f'"{frame}"' in names
