"""A topic, a service call and a whole Nav2 action between two real processes over a Zenoh router."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
from typing import Any

import pytest

from sage.common.config import ZenohConfig
from sage.common.ros2.actions import ActionClient, CancelReturn, GoalStatus
from sage.common.ros2.keys import ConventionName, convention
from sage.common.ros2.node import Ros2Node
from sage.common.ros2.types import default_message, msg_class, register_interface
from sage.common.transport import open_session

ADD_TWO_INTS = "int64 a\nint64 b\n---\nint64 sum\n"

ROBOT = textwrap.dedent(
    """
    import sys, time
    from sage.common.config import ZenohConfig
    from sage.common.ros2.actions import ActionServer, GoalStatus
    from sage.common.ros2.keys import ConventionName, convention
    from sage.common.ros2.node import Ros2Node
    from sage.common.ros2.types import default_message, msg_class, register_interface
    from sage.common.transport import open_session

    register_interface("example_interfaces/srv/AddTwoInts", sys.argv[3])
    session = open_session(ZenohConfig(mode="router", listen=[sys.argv[1]]))
    node = Ros2Node(session, convention(sys.argv[2], domain_id=3, namespace="/robot"), "robot_double")
    Sum = msg_class("example_interfaces/srv/AddTwoInts_Response")
    node.serve("add_two_ints", "example_interfaces/srv/AddTwoInts", lambda r: Sum(sum=r.a + r.b))

    def navigate(goal):
        for step in range(100):
            if goal.cancel_requested:
                return GoalStatus.CANCELED, None
            feedback = default_message("nav2_msgs/action/NavigateToPose_Feedback")
            feedback.current_pose = goal.goal.pose
            feedback.distance_remaining = 1.0 - step * 0.01
            goal.publish_feedback(feedback)
            if goal.goal.behavior_tree != "forever" and step == 4:
                result = default_message("nav2_msgs/action/NavigateToPose_Result")
                result.error_msg = "reached " + goal.goal.pose.header.frame_id
                return GoalStatus.SUCCEEDED, result
            time.sleep(0.05)
        return GoalStatus.ABORTED, None

    server = ActionServer(node, "navigate_to_pose", "nav2_msgs/action/NavigateToPose", navigate)
    chatter = node.publisher("chatter", "std_msgs/msg/String")
    String = msg_class("std_msgs/msg/String")
    print("ready", flush=True)
    count = 0
    while True:
        chatter.publish(String(data=f"tick {count}"))
        count += 1
        time.sleep(0.05)
    """
)


def _wait(condition: Any, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end and not condition():
        time.sleep(0.02)
    return bool(condition())


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rmw_zenoh", "ros2dds"])
def test_topic_service_and_action_between_processes(endpoint: str, name: ConventionName) -> None:
    register_interface("example_interfaces/srv/AddTwoInts", ADD_TWO_INTS)
    robot = subprocess.Popen(
        [sys.executable, "-c", ROBOT, endpoint, name, ADD_TWO_INTS], stdout=subprocess.PIPE, text=True
    )
    try:
        assert robot.stdout is not None and robot.stdout.readline().strip() == "ready"
        session = open_session(ZenohConfig(mode="client", connect=[endpoint]))
        node = Ros2Node(session, convention(name, domain_id=3, namespace="/robot"), "bridge")
        try:
            ticks: list[str] = []
            stats = node.subscribe("chatter", "std_msgs/msg/String", lambda m: ticks.append(m.data))
            assert _wait(lambda: len(ticks) >= 3, 10.0), "no topic samples from the robot process"
            assert stats.rejected == 0 and ticks[0].startswith("tick ")

            request = msg_class("example_interfaces/srv/AddTwoInts_Request")(a=40, b=2)
            assert node.call("add_two_ints", "example_interfaces/srv/AddTwoInts", request, 5.0).sum == 42

            client = ActionClient(node, "navigate_to_pose", "nav2_msgs/action/NavigateToPose")
            goal = default_message("nav2_msgs/action/NavigateToPose_Goal")
            goal.pose.header.frame_id = "map"
            goal.pose.pose.position.x = 2.5
            handle = client.send_goal(goal, 5.0)
            assert handle is not None
            feedback: list[Any] = []
            client.on_feedback(handle, feedback.append)
            status, result = client.get_result(handle, 10.0)
            assert (status, result.error_msg) == (GoalStatus.SUCCEEDED, "reached map")
            assert feedback and feedback[-1].current_pose.pose.position.x == 2.5
            assert _wait(lambda: handle.status == GoalStatus.SUCCEEDED, 5.0)  # from the status topic

            goal.behavior_tree = "forever"
            running = client.send_goal(goal, 5.0)
            assert running is not None
            assert _wait(lambda: running.status == GoalStatus.EXECUTING, 5.0)
            assert client.cancel(running, 5.0) == CancelReturn.ERROR_NONE
            assert client.get_result(running, 10.0)[0] == GoalStatus.CANCELED
        finally:
            node.close()
            session.close()
    finally:
        robot.kill()
        robot.wait()
