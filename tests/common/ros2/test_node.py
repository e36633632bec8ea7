"""Ros2Node and the action protocol on two real Zenoh sessions (one process, a loopback router)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from sage.common.config import ZenohConfig
from sage.common.ros2.actions import ActionClient, ActionServer, CancelReturn, GoalStatus, ServerGoal
from sage.common.ros2.keys import Attachment, Qos, convention
from sage.common.ros2.node import Ros2Node, Ros2ServiceError
from sage.common.ros2.types import default_message, msg_class, serialize
from sage.common.transport import open_session

# real sessions on a loopback router, ~1 s each (as in tests/common/test_transport.py)
pytestmark = pytest.mark.slow

STRING = "std_msgs/msg/String"


def _wait(condition: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(0.02)
    return condition()


@pytest.fixture
def sessions(endpoint: str) -> Iterator[tuple[zenoh.Session, zenoh.Session]]:
    robot = open_session(ZenohConfig(mode="router", listen=[endpoint]))
    bridge = open_session(ZenohConfig(mode="client", connect=[endpoint]))
    yield robot, bridge
    bridge.close()
    robot.close()


@pytest.fixture(params=["rmw_zenoh", "ros2dds"])
def nodes(
    request: pytest.FixtureRequest, sessions: tuple[zenoh.Session, zenoh.Session]
) -> Iterator[tuple[Ros2Node, Ros2Node]]:
    keys = convention(request.param, domain_id=5, namespace="/bot")
    robot, bridge = Ros2Node(sessions[0], keys, "robot"), Ros2Node(sessions[1], keys, "bridge")
    yield robot, bridge
    bridge.close()
    robot.close()


def test_bad_payloads_are_counted_and_reported_and_good_ones_still_arrive(
    nodes: tuple[Ros2Node, Ros2Node],
) -> None:
    robot, bridge = nodes
    got: list[str] = []
    errors: list[str] = []

    def callback(msg: Any) -> None:
        if msg.data == "boom":
            raise RuntimeError("handler bug")
        got.append(msg.data)

    stats = bridge.subscribe("chatter", STRING, callback, errors.append)
    publisher = robot.publisher("chatter", STRING)
    time.sleep(0.3)
    robot.session.put(bridge.convention.topic_key("chatter", STRING), b"\x00\x01\x00\x00\x09\x00")
    publisher.publish(msg_class(STRING)(data="boom"))
    publisher.publish(msg_class(STRING)(data="hello"))
    assert _wait(lambda: got == ["hello"] and len(errors) == 2)
    assert stats.received == 2 and stats.rejected == 2
    assert "malformed CDR" in errors[0] and "handler bug" in errors[1]


def test_transient_local_serves_a_late_subscriber(nodes: tuple[Ros2Node, Ros2Node]) -> None:
    robot, bridge = nodes
    latched = Qos(depth=1, transient_local=True)
    robot.publisher("/tf_static", "tf2_msgs/msg/TFMessage", latched).publish(
        default_message("tf2_msgs/msg/TFMessage")
    )
    time.sleep(0.3)
    got: list[Any] = []
    bridge.subscribe("/tf_static", "tf2_msgs/msg/TFMessage", got.append, qos=latched)
    assert _wait(lambda: len(got) == 1)


def test_service_errors_and_timeouts(nodes: tuple[Ros2Node, Ros2Node]) -> None:
    robot, bridge = nodes
    srv = "action_msgs/srv/CancelGoal"

    def handler(request: Any) -> Any:
        if request.goal_info.stamp.sec == 13:
            raise ValueError("unlucky stamp")
        return default_message(f"{srv}_Response")

    stats = robot.serve("cancel_me", srv, handler)
    time.sleep(0.3)
    request = default_message(f"{srv}_Request")
    assert bridge.call("cancel_me", srv, request, 2.0).return_code == 0
    request.goal_info.stamp.sec = 13
    with pytest.raises(Ros2ServiceError, match="unlucky stamp"):
        bridge.call("cancel_me", srv, request, 2.0)
    options: dict[str, Any] = {"payload": b"\x00\x01\x00\x00\x01"}
    if bridge.convention.announces:
        options["attachment"] = Attachment(1, 0, bytes(16)).encode()
    replies = list(
        bridge.session.get(bridge.convention.service_key("cancel_me", srv), timeout=2.0, **options)
    )
    assert replies and replies[0].err is not None and stats.rejected == 1
    with pytest.raises(TimeoutError, match="no reply from /bot/nobody"):
        bridge.call("nobody", srv, default_message(f"{srv}_Request"), 0.5)


def test_rmw_zenoh_announces_entities_and_attaches_sequence_numbers(
    sessions: tuple[zenoh.Session, zenoh.Session],
) -> None:
    robot = Ros2Node(sessions[0], convention("rmw_zenoh", domain_id=9, namespace="/ns"), "talker", "/ns")
    attachments: list[Attachment] = []
    sub = sessions[1].declare_subscriber(
        "9/ns/chatter/**",
        lambda s: attachments.append(Attachment.decode(s.attachment.to_bytes() if s.attachment else b"")),
    )
    publisher = robot.publisher("chatter", STRING)
    time.sleep(0.3)
    for text in ("a", "b"):
        publisher.publish(msg_class(STRING)(data=text))
    assert _wait(lambda: len(attachments) == 2)
    assert [a.sequence_number for a in attachments] == [1, 2] and attachments[0].gid == publisher.gid
    tokens = sorted(
        str(r.ok.key_expr) for r in sessions[1].liveliness().get("@ros2_lv/9/**", timeout=2.0) if r.ok
    )
    zid = str(sessions[0].zid())
    assert f"@ros2_lv/9/{zid}/{robot.node_id}/{robot.node_id}/NN/%/%ns/talker" in tokens
    assert any(
        t.startswith(f"@ros2_lv/9/{zid}/{robot.node_id}/") and "/MP/%/%ns/talker/%ns%chatter/" in t
        for t in tokens
    )
    sub.undeclare()
    robot.close()
    with pytest.raises(ValueError, match="differs from the key convention"):
        Ros2Node(sessions[0], convention("rmw_zenoh"), "talker", "/other")


def _spin_execute(started: threading.Event) -> Callable[[ServerGoal], tuple[int, Any]]:
    def execute(goal: ServerGoal) -> tuple[int, Any]:
        started.set()
        for step in range(200):
            if goal.cancel_requested:
                return GoalStatus.CANCELED, None
            goal.publish_feedback(
                msg_class("nav2_msgs/action/Spin_Feedback")(angular_distance_traveled=step * 0.01)
            )
            time.sleep(0.01)
        return GoalStatus.SUCCEEDED, None

    return execute


def test_action_cancel_semantics_and_preemption(nodes: tuple[Ros2Node, Ros2Node]) -> None:
    robot, bridge = nodes
    started = threading.Event()
    server = ActionServer(robot, "spin", "nav2_msgs/action/Spin", _spin_execute(started))
    client = ActionClient(bridge, "spin", "nav2_msgs/action/Spin")
    time.sleep(0.3)
    goal = default_message("nav2_msgs/action/Spin_Goal")
    first = client.send_goal(goal)
    assert first is not None and started.wait(2.0)
    second = client.send_goal(goal)  # preempts the first, as Nav2 does
    assert second is not None
    assert client.get_result(first, 5.0)[0] == GoalStatus.ABORTED
    assert client.cancel(second) == CancelReturn.ERROR_NONE
    assert client.get_result(second, 5.0)[0] == GoalStatus.CANCELED
    assert client.cancel(second) == CancelReturn.ERROR_GOAL_TERMINATED
    unknown = type(second)(goal_id=bytes(range(1, 17)), stamp=second.stamp)
    assert client.cancel(unknown) == CancelReturn.ERROR_UNKNOWN_GOAL_ID
    assert client.get_result(unknown, 2.0)[0] == GoalStatus.UNKNOWN
    server.close()


def test_a_malformed_goal_is_refused_and_counted(nodes: tuple[Ros2Node, Ros2Node]) -> None:
    robot, bridge = nodes
    server = ActionServer(robot, "spin", "nav2_msgs/action/Spin", _spin_execute(threading.Event()))
    time.sleep(0.3)
    request = default_message("nav2_msgs/action/Spin_SendGoal_Request")
    payload = serialize(request, "nav2_msgs/action/Spin_SendGoal_Request")[:-2]
    options: dict[str, Any] = {"payload": payload}
    if bridge.convention.announces:
        options["attachment"] = Attachment(1, 0, bytes(16)).encode()
    key = bridge.convention.action_service_key("spin", "nav2_msgs/action/Spin", "send_goal")
    replies = list(bridge.session.get(key, timeout=2.0, **options))
    assert replies and replies[0].err is not None
    assert "malformed CDR" in replies[0].err.payload.to_bytes().decode()
    assert robot.stats[key].rejected == 1
    server.close()
