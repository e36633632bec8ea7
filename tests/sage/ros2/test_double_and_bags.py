"""The robot double on a real Zenoh session: its topics, Nav2 actions, and a bag of it recorded, read back
with the ``mcap`` reader's ROS 2 decoder and replayed."""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from sage.common.config import ZenohConfig
from sage.common.ros2.actions import ActionClient, GoalHandle, GoalStatus
from sage.common.ros2.keys import convention
from sage.common.ros2.node import Ros2Node
from sage.common.ros2.types import msg_class
from sage.common.transport import free_tcp_port, open_session
from sage.ros2 import messages
from sage.ros2.bags import BagRecorder, read_bag, replay_bag
from sage.ros2.config import RobotDoubleConfig, robot_topics
from sage.ros2.robot_double import RobotDouble

pytestmark = pytest.mark.slow


@contextmanager
def running_double(convention_name: str = "rmw_zenoh") -> Iterator[tuple[RobotDouble, str]]:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    config = RobotDoubleConfig(
        instance="test",
        zenoh=ZenohConfig(listen=[endpoint]),
        scene_seed=1,
        time_scale=2.0,
        pacing={"follow": []},
        ros={"convention": convention_name},
    )
    service = RobotDouble(config)
    thread = threading.Thread(target=service.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 60.0
    while service.state != "active" and time.monotonic() < deadline:
        time.sleep(0.1)
    assert service.state == "active"
    try:
        yield service, endpoint
    finally:
        service.request_stop()
        thread.join(15.0)


@pytest.fixture(scope="module")
def double() -> Iterator[tuple[RobotDouble, str]]:
    with running_double() as running:
        yield running


@pytest.fixture
def node(double: tuple[RobotDouble, str]) -> Iterator[Ros2Node]:
    session = open_session(ZenohConfig(connect=[double[1]]))
    ros = Ros2Node(session, convention("rmw_zenoh"), "probe")
    yield ros
    ros.close()
    session.close()


def pose_goal(x: float, y: float, yaw: float, frame: str = "map") -> object:
    point = msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=0.0)
    q = msg_class("geometry_msgs/msg/Quaternion")(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    pose = msg_class("geometry_msgs/msg/PoseStamped")(
        header=messages.header(0.0, frame),
        pose=msg_class("geometry_msgs/msg/Pose")(position=point, orientation=q),
    )
    return msg_class("nav2_msgs/action/NavigateToPose_Goal")(pose=pose, behavior_tree="")


def spin_goal(angle: float, allowance_s: int = 10) -> object:
    allowance = msg_class("builtin_interfaces/msg/Duration")(sec=allowance_s, nanosec=0)
    return msg_class("nav2_msgs/action/Spin_Goal")(target_yaw=angle, time_allowance=allowance)


def wait_executing(handle: GoalHandle | None, timeout_s: float = 10.0) -> GoalHandle:
    """The goal once the server reports it EXECUTING (its status topic)."""
    assert handle is not None
    deadline = time.monotonic() + timeout_s
    while handle.status != GoalStatus.EXECUTING and time.monotonic() < deadline:
        time.sleep(0.02)
    assert handle.status == GoalStatus.EXECUTING
    return handle


def test_the_double_publishes_every_robot_topic(node: Ros2Node) -> None:
    seen: Counter[str] = Counter()
    for topic, typename in robot_topics().items():
        node.subscribe(topic, typename, lambda _msg, topic=topic: seen.update([topic]))
    time.sleep(4.0)
    assert set(seen) == set(robot_topics()), seen


def test_navigate_to_pose_drives_the_simulated_base_with_feedback(
    double: tuple[RobotDouble, str], node: Ros2Node
) -> None:
    service = double[0]
    x, y, yaw = service.core.base_pose()
    client = ActionClient(node, "navigate_to_pose", "nav2_msgs/action/NavigateToPose")
    goal_x, goal_y = x + 0.4 * math.cos(yaw), y + 0.4 * math.sin(yaw)
    handle = client.send_goal(pose_goal(goal_x, goal_y, yaw), 5.0)
    assert handle is not None
    feedback: list[object] = []
    client.on_feedback(handle, feedback.append)
    status, result = client.get_result(handle, 60.0)
    assert (status, result.error_code) == (GoalStatus.SUCCEEDED, 0)
    fx, fy, _ = service.core.base_pose()
    assert math.hypot(fx - goal_x, fy - goal_y) <= service.config.sim.navigation.xy_goal_tolerance_m + 0.05
    assert feedback and all(f.current_pose.header.frame_id == "map" for f in feedback)

    wrong = client.send_goal(pose_goal(goal_x, goal_y, yaw, frame="camera_link"), 5.0)
    assert wrong is not None
    status, result = client.get_result(wrong, 10.0)
    assert (status, result.error_code) == (GoalStatus.ABORTED, 202)


def test_spin_cancel_and_preemption_end_as_in_nav2(node: Ros2Node) -> None:
    client = ActionClient(node, "spin", "nav2_msgs/action/Spin")
    done = client.send_goal(spin_goal(0.5), 5.0)
    assert done is not None
    status, result = client.get_result(done, 30.0)
    assert (status, result.error_code) == (GoalStatus.SUCCEEDED, 0)

    long = wait_executing(client.send_goal(spin_goal(6.0), 5.0))
    client.cancel(long, 5.0)
    assert client.get_result(long, 10.0)[0] == GoalStatus.CANCELED

    first = wait_executing(client.send_goal(spin_goal(6.0), 5.0))
    second = client.send_goal(spin_goal(-0.3), 5.0)
    assert second is not None
    status, result = client.get_result(first, 10.0)
    assert (status, result.error_msg) == (GoalStatus.ABORTED, "preempted by a new goal")
    assert client.get_result(second, 30.0)[0] == GoalStatus.SUCCEEDED


def test_a_recorded_bag_reads_back_with_the_mcap_ros2_decoder_and_replays(
    double: tuple[RobotDouble, str], node: Ros2Node, tmp_path: Path
) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag = tmp_path / "bag"
    recorder = BagRecorder(bag, node, robot_topics())
    time.sleep(2.5)
    recorder.close()
    written = recorder.stats.written
    assert set(written) == set(robot_topics()) and not recorder.stats.rejected
    assert (bag / "metadata.yaml").is_file()

    (file,) = sorted(bag.glob("*.mcap"))
    decoded: Counter[str] = Counter()
    with file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, msg in reader.iter_decoded_messages():
            assert schema is not None and schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            assert schema.name == robot_topics()[channel.topic]
            if channel.topic == "/camera/color/image_raw":
                assert (msg.encoding, msg.width, msg.height) == ("rgb8", 320, 240)
            if channel.topic == "/camera/color/camera_info":
                assert msg.k[2] == pytest.approx(159.5)
            decoded[channel.topic] += 1
    assert decoded == written

    replay_session = open_session(ZenohConfig(listen=[f"tcp/127.0.0.1:{free_tcp_port()}"]))
    listener_endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    listener_session = open_session(ZenohConfig(listen=[listener_endpoint]))
    player_session = open_session(ZenohConfig(connect=[listener_endpoint]))
    try:
        listener = Ros2Node(listener_session, convention("rmw_zenoh"), "listener")
        got: Counter[str] = Counter()
        listener.subscribe(
            "/camera/color/image_raw", "sensor_msgs/msg/Image", lambda _m: got.update(["color"])
        )
        time.sleep(0.5)
        player = Ros2Node(player_session, convention("rmw_zenoh"), "player")
        stats = replay_bag(bag, player, rate=4.0, topics={"/camera/color/image_raw"})
        time.sleep(0.5)
        assert stats.published["/camera/color/image_raw"] == written["/camera/color/image_raw"]
        assert got["color"] == written["/camera/color/image_raw"]
        assert stats.duration_s < 2.5  # at four times the recorded pace
        assert sum(1 for _ in read_bag(bag)) == sum(written.values())
    finally:
        player_session.close()
        listener_session.close()
        replay_session.close()


def test_under_zenoh_bridge_ros2dds_keys_topics_and_actions_work_the_same() -> None:
    with running_double("ros2dds") as (_service, endpoint):
        session = open_session(ZenohConfig(connect=[endpoint]))
        try:
            ros = Ros2Node(session, convention("ros2dds"), "probe")
            frames: list[object] = []
            raw: list[str] = []
            ros.subscribe("/camera/color/image_raw", "sensor_msgs/msg/Image", frames.append)
            subscriber = session.declare_subscriber(
                "camera/color/image_raw", lambda s: raw.append(str(s.key_expr))
            )
            client = ActionClient(ros, "spin", "nav2_msgs/action/Spin")
            handle = client.send_goal(spin_goal(0.5), 10.0)
            assert handle is not None
            assert client.get_result(handle, 30.0)[0] == GoalStatus.SUCCEEDED
            assert frames and raw and raw[0] == "camera/color/image_raw"  # the topic name is the key
            subscriber.undeclare()
            ros.close()
        finally:
            session.close()
