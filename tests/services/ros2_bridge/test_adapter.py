"""The bridge service between real Zenoh sessions: a ROS 2 robot on one side, our keys on the other.

The robot is a ``Ros2Node`` on its own session (rmw_zenoh keys, CDR payloads) that publishes TF,
camera images, camera info and a map, and serves NavigateToPose and Spin with the action protocol,
moving its base in TF while a goal runs. What comes out on our keys must be valid messages whose
numbers are the robot's: the camera pose is the TF chain at the image stamp, the principal point is
shifted by half a pixel, the path length is the distance the base moved.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
import zenoh
from ros2_bridge_msgs import (
    OPTICAL_IN_BASE,
    camera_info,
    image,
    occupancy_grid,
    tf_message,
    transform,
    yaw_quaternion,
)

from sage.common.config import ZenohConfig
from sage.common.ros2.actions import ActionServer, GoalStatus, ServerGoal
from sage.common.ros2.keys import Qos, convention
from sage.common.ros2.node import Ros2Node
from sage.common.ros2.types import msg_class
from sage.common.schemas import (
    Ack,
    Empty,
    GraphNode,
    Header,
    NavCancel,
    NavGoal,
    NavResult,
    NavSpin,
    NodeArray,
    OccupancyGrid,
    PoseStamped,
    RGBDFrame,
    SearchStatus,
    ServiceHealth,
)
from sage.common.transport import Transport, zenoh_config
from sage.services.ros2_bridge.adapter import Ros2BridgeService
from sage.services.ros2_bridge.config import Ros2BridgeConfig

pytestmark = pytest.mark.slow

W, H = 16, 12
CAMERA_IN_BASE = (0.15, 0.0, 0.9)


class Robot:
    """A ROS 2 robot on Zenoh: TF, an RGB-D camera, a map, and Nav2-like action servers."""

    def __init__(self, session: Any, keys: str) -> None:
        self.node = Ros2Node(session, convention(keys), "robot")
        latched = Qos(depth=1, transient_local=True)
        self._tf = self.node.publisher("/tf", "tf2_msgs/msg/TFMessage")
        self._tf_static = self.node.publisher("/tf_static", "tf2_msgs/msg/TFMessage", latched)
        self._color = self.node.publisher("/camera/color/image_raw", "sensor_msgs/msg/Image")
        self._depth = self.node.publisher("/camera/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image")
        self._info = self.node.publisher("/camera/color/camera_info", "sensor_msgs/msg/CameraInfo")
        self._map = self.node.publisher("/map", "nav_msgs/msg/OccupancyGrid", latched)
        self.pose = [1.0, 2.0, 0.5]  # x, y, yaw of base_link in odom
        self.stamp = 100.0
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self.navigate = ActionServer(
            self.node, "navigate_to_pose", "nav2_msgs/action/NavigateToPose", self._drive
        )
        self.spin = ActionServer(self.node, "spin", "nav2_msgs/action/Spin", self._spin)
        self._thread = threading.Thread(target=self._publish, daemon=True)
        self._thread.start()

    def _publish(self) -> None:
        static = tf_message(
            transform("map", "odom", 0.0, (-1.0, 0.5, 0.0), yaw_quaternion(0.3)),
            transform("base_link", "camera_color_optical_frame", 0.0, CAMERA_IN_BASE, OPTICAL_IN_BASE),
        )
        grid = np.zeros((20, 30), dtype=np.int8)
        grid[5, 7] = 100
        rgb = np.random.default_rng(0).integers(0, 255, (H, W, 3), dtype=np.uint8)
        depth_mm = np.full((H, W), 2000, dtype=np.uint16)
        while not self._stop.wait(0.05):
            with self.lock:
                self.stamp += 0.05
                stamp, (x, y, yaw) = self.stamp, self.pose
            self._tf_static.publish(static)
            self._tf.publish(
                tf_message(transform("odom", "base_link", stamp, (x, y, 0.0), yaw_quaternion(yaw)))
            )
            self._color.publish(image(stamp, rgb[:, :, ::-1], "bgr8", pad=8))
            self._depth.publish(image(stamp, depth_mm, "16UC1"))
            self._info.publish(camera_info(stamp, W, H, 12.0, 12.0, 7.5, 5.5))
            self._map.publish(occupancy_grid(stamp, grid, 0.1, (-1.5, -1.0)))

    def _drive(self, goal: ServerGoal) -> tuple[int, Any]:
        """Drive 1 m along +x of odom in 10 steps (or stop when cancelled), then succeed."""
        result = msg_class("nav2_msgs/action/NavigateToPose_Result")
        if goal.goal.pose.pose.position.x > 50.0:  # a goal "outside the map"
            return GoalStatus.ABORTED, result(error_code=204, error_msg="goal is outside the map")
        for _ in range(10):
            if goal.cancel_requested:
                return GoalStatus.CANCELED, result(error_code=0, error_msg="")
            with self.lock:
                self.pose[0] += 0.1
            time.sleep(0.1)
        return GoalStatus.SUCCEEDED, result(error_code=0, error_msg="")

    def _spin(self, goal: ServerGoal) -> tuple[int, Any]:
        """Turn until cancelled or the time allowance passes (then ABORTED with SPIN_TIMEOUT)."""
        allowance = goal.goal.time_allowance.sec + goal.goal.time_allowance.nanosec * 1e-9
        start = time.monotonic()
        result = msg_class("nav2_msgs/action/Spin_Result")
        elapsed = msg_class("builtin_interfaces/msg/Duration")(sec=0, nanosec=0)
        while time.monotonic() - start < allowance:
            if goal.cancel_requested:
                return GoalStatus.CANCELED, result(total_elapsed_time=elapsed, error_code=0, error_msg="")
            time.sleep(0.05)
        return GoalStatus.ABORTED, result(
            total_elapsed_time=elapsed, error_code=701, error_msg="time allowance"
        )

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.navigate.close()
        self.spin.close()
        self.node.close()


class Latest:
    """The newest message of one key, waited for."""

    def __init__(self) -> None:
        self.value: Any = None
        self._event = threading.Event()

    def __call__(self, message: Any) -> None:
        self.value = message
        self._event.set()

    def wait(self, what: str, timeout_s: float = 15.0) -> Any:
        assert self._event.wait(timeout_s), f"no {what} within {timeout_s} s"
        return self.value


@pytest.fixture
def stack(
    request: pytest.FixtureRequest, service_runner: Callable[..., Any], endpoint: str
) -> Iterator[tuple[Transport, Robot]]:
    """The bridge and a robot, both on the key convention ``request.param`` (default rmw_zenoh)."""
    keys = getattr(request, "param", "rmw_zenoh")
    config = Ros2BridgeConfig(
        instance="test", zenoh=ZenohConfig(listen=[endpoint]), frame_rate_hz=20.0, ros={"convention": keys}
    )
    service = Ros2BridgeService(config)
    with service_runner(service, endpoint) as transport:
        conf = zenoh_config(ZenohConfig(connect=[endpoint]))
        conf.insert_json5("timestamping/enabled", "true")  # latched publishers are zenoh-ext advanced ones
        robot_session = zenoh.open(conf)
        robot = Robot(robot_session, keys)
        try:
            yield transport, robot
        finally:
            robot.close()
            robot_session.close()


@pytest.mark.parametrize("stack", ["rmw_zenoh", "ros2dds"], indirect=True)
def test_the_robot_streams_arrive_as_our_frames_poses_and_map(stack: tuple[Transport, Robot]) -> None:
    transport, _ = stack
    frames, poses, grids = Latest(), Latest(), Latest()
    transport.subscribe("sensors/rgbd", RGBDFrame, frames)
    transport.subscribe("state/pose", PoseStamped, poses)
    transport.subscribe("map/occupancy", OccupancyGrid, grids)
    frame: RGBDFrame = frames.wait("RGB-D frame")
    assert frame.rgb.shape == (H, W, 3) and frame.depth.shape == (H, W)
    np.testing.assert_allclose(frame.depth, 2.0)
    assert (frame.intrinsics.cx, frame.intrinsics.cy, frame.intrinsics.fx) == (8.0, 6.0, 12.0)
    # the chain map <- odom (static: (-1, 0.5), yaw 0.3) <- base (1, 2, yaw 0.5) <- camera, worked by hand:
    # the base sits at (-1, 0.5) + R(0.3) (1, 2) with yaw 0.8; the camera 0.15 m ahead of it, 0.9 m up
    c, s = math.cos(0.3), math.sin(0.3)
    base = np.array([-1.0 + c * 1.0 - s * 2.0, 0.5 + s * 1.0 + c * 2.0])
    camera_xy = base + 0.15 * np.array([math.cos(0.8), math.sin(0.8)])
    np.testing.assert_allclose(frame.camera_pose.position, [*camera_xy, 0.9], atol=1e-9)
    np.testing.assert_allclose(frame.T_map_cam[:3, 2], [math.cos(0.8), math.sin(0.8), 0.0], atol=1e-9)
    pose: PoseStamped = poses.wait("base pose")
    np.testing.assert_allclose(pose.pose.position[:2], base, atol=1e-9)
    assert pose.pose.yaw == pytest.approx(0.8)
    grid: OccupancyGrid = grids.wait("occupancy grid")
    assert grid.origin_xy == (-1.5, -1.0) and grid.data.shape == (20, 30) and grid.data[5, 7] == 100


@pytest.mark.parametrize("stack", ["rmw_zenoh", "ros2dds"], indirect=True)
def test_goto_runs_navigate_to_pose_and_measures_the_path(stack: tuple[Transport, Robot]) -> None:
    transport, _ = stack
    poses = Latest()
    transport.subscribe("state/pose", PoseStamped, poses)
    poses.wait("base pose")  # the bridge has a pose, so it can send goals
    result = transport.call("nav/goto", NavGoal(request_id="g1", x=3.0, y=3.0), NavResult, timeout_s=20.0)
    assert result.state == "succeeded", result.reason
    assert result.path_length_m == pytest.approx(1.0, abs=0.05)  # 10 steps of 0.1 m along a line
    failed = transport.call("nav/goto", NavGoal(x=99.0, y=0.0), NavResult, timeout_s=20.0)
    assert (failed.state, failed.reason) == (
        "failed",
        "Nav2 navigate_to_pose aborted: error 204 COMPUTE_PATH_GOAL_OUTSIDE_MAP: goal is outside the map",
    )


def test_spin_times_out_is_cancelled_and_is_preempted(stack: tuple[Transport, Robot]) -> None:
    transport, _ = stack
    poses = Latest()
    transport.subscribe("state/pose", PoseStamped, poses)
    poses.wait("base pose")
    timed_out = transport.call("nav/spin", NavSpin(angle_rad=1.0, timeout_s=0.5), NavResult, timeout_s=20.0)
    assert (timed_out.state, timed_out.reason) == (
        "timeout",
        "Nav2 spin aborted: error 701 SPIN_TIMEOUT: time allowance",
    )

    replies: dict[str, NavResult] = {}

    def spin(request_id: str) -> None:
        request = NavSpin(request_id=request_id, angle_rad=3.0, timeout_s=30.0)
        replies[request_id] = transport.call("nav/spin", request, NavResult, timeout_s=40.0)

    first = threading.Thread(target=spin, args=("s1",))
    first.start()
    time.sleep(1.0)
    second = threading.Thread(target=spin, args=("s2",))
    second.start()
    first.join(20.0)
    assert replies["s1"].state == "canceled" and "preempted by a new spin goal s2" in replies["s1"].reason
    time.sleep(0.5)
    ack = transport.call("nav/cancel", NavCancel(request_id="s2"), Ack)
    assert ack.ok, ack.message
    second.join(20.0)
    assert (replies["s2"].state, replies["s2"].reason) == ("canceled", "canceled by nav/cancel of request s2")


def test_our_search_state_reaches_ros_and_a_ros_search_request_is_answered(
    stack: tuple[Transport, Robot],
) -> None:
    transport, robot = stack
    strings: dict[str, Latest] = {"/sage/status": Latest(), "/sage/search_result": Latest()}
    for topic, holder in strings.items():
        robot.node.subscribe(topic, "std_msgs/msg/String", holder)
    markers = Latest()
    robot.node.subscribe("/sage/markers", "visualization_msgs/msg/MarkerArray", markers)
    request = robot.node.publisher("/sage/search", "std_msgs/msg/String")
    publish_status = transport.publisher("search/status")
    publish_nodes = transport.publisher("detector/nodes")
    node = GraphNode(id=4, position=(1.0, 2.0, 0.3), score=0.9, source="detection")
    deadline = time.monotonic() + 15.0
    while markers.value is None or strings["/sage/status"].value is None:
        assert time.monotonic() < deadline, "no status or markers reached ROS"
        publish_status(SearchStatus(header=Header(stamp_s=1.0), task_id="", prompt="", phase="idle"))
        publish_nodes(NodeArray(header=Header(stamp_s=1.0), nodes=[node]))
        time.sleep(0.2)
    assert json.loads(strings["/sage/status"].value.data)["phase"] == "idle"
    spheres = [m for m in markers.value.markers if m.ns == "detector/detection" and m.action == 0]
    assert [(m.id, m.pose.position.x) for m in spheres] == [(4, 1.0)]
    request.publish(msg_class("std_msgs/msg/String")(data='{"prompt": ""}'))
    refused = json.loads(strings["/sage/search_result"].wait("refusal").data)
    assert refused["outcome"] == "rejected" and "a prompt must not be empty" in refused["reason"]
    strings["/sage/search_result"] = answer = Latest()
    robot.node.subscribe("/sage/search_result", "std_msgs/msg/String", answer)
    request.publish(msg_class("std_msgs/msg/String")(data="a bed"))
    unanswered = json.loads(answer.wait("answer to a search with no coordinator", 30.0).data)
    assert unanswered["prompt"] == "a bed" and unanswered["outcome"] == "rejected"
    assert "search/start" in unanswered["reason"]


def test_malformed_ros_input_is_refused_and_counted_and_frames_keep_coming(
    stack: tuple[Transport, Robot],
) -> None:
    transport, robot = stack
    frames = Latest()
    transport.subscribe("sensors/rgbd", RGBDFrame, frames)
    before = frames.wait("RGB-D frame").header.stamp_s
    keys = convention("rmw_zenoh")
    robot.node.session.put(
        keys.topic_key("/camera/color/image_raw", "sensor_msgs/msg/Image"), b"\x00\x01garbage"
    )
    bad_tf = robot.node.publisher("/tf", "tf2_msgs/msg/TFMessage")
    bad_tf.publish(tf_message(transform("odom", "wheel", 1.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 3.0))))
    deadline = time.monotonic() + 15.0
    while True:
        health = transport.call("health/ros2-bridge/test", Empty(), ServiceHealth)
        if health.detail["rejected"] >= 2 or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert health.detail["rejected"] >= 2, health.detail
    after = Latest()
    transport.subscribe("sensors/rgbd", RGBDFrame, after)
    assert after.wait("RGB-D frame after the bad input").header.stamp_s > before
