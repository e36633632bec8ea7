"""RIHS01 type hashes against hashes that ROS 2 itself printed or published (sources cited per case)."""

from __future__ import annotations

import pytest

from sage.common.ros2.type_hash import rihs01
from sage.common.ros2.types import TYPESTORE, UnknownRos2Type, register_interface

# example_interfaces is not in rosbags' store; its definitions (ros2/example_interfaces, jazzy):
register_interface("example_interfaces/srv/AddTwoInts", "int64 a\nint64 b\n---\nint64 sum\n")
register_interface(
    "example_interfaces/action/Fibonacci", "int32 order\n---\nint32[] sequence\n---\nint32[] sequence\n"
)

PUBLISHED = [
    # ros2/rmw_zenoh docs/design.md ("Topic and Service name mapping"), key of demo_nodes_cpp's chatter:
    # 0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c74...
    ("std_msgs/msg/String", "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"),
    # ros2/rmw_zenoh docs/design.md, the add_two_ints service key with DOMAIN_ID=2 (a service hash: request,
    # response and event, whose service_msgs/ServiceEventInfo has the msg `char` that rosidl hashes as uint8)
    (
        "example_interfaces/srv/AddTwoInts",
        "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a",
    ),
    # `ros2 topic info -v` of a sensor_msgs/msg/Image publisher, quoted in GitHub issue
    # ika-rwth-aachen/ros2-depth-anything-v3-trt#9 ("Topic type hash: RIHS01_d31d41a9...")
    ("sensor_msgs/msg/Image", "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47"),
    # `ros2 topic info /turtle1/cmd_vel --verbose` (turtlesim, ROS 2 "Understanding topics" tutorial output,
    # "Topic type hash: RIHS01_9c45bf16..."), quoted in several tutorials and robot repositories
    ("geometry_msgs/msg/Twist", "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"),
    # ZettaScaleLabs/hiroz pull request #354 ("hash CancelGoal as action_msgs/srv so rmw_zenoh can match
    # cancel"): ROS's hash of the cancel service that rmw_zenoh keys every action's cancel_goal by
    ("action_msgs/srv/CancelGoal", "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"),
    # The rmw_zenoh_cpp keys of a Fibonacci action server (status topic, send_goal/get_result services,
    # feedback topic) as pinned in a Swift rmw_zenoh client's tests (ZenohWireCodec, "as rmw_zenoh_cpp
    # declares them"): action-derived services and messages.
    (
        "action_msgs/msg/GoalStatusArray",
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    ),
    (
        "example_interfaces/action/Fibonacci_SendGoal",
        "RIHS01_d1a57fb2a4afe8c21e34fb10db206f16ce6729b28531141472df92277c55b557",
    ),
    (
        "example_interfaces/action/Fibonacci_GetResult",
        "RIHS01_1b0de0d5d29dc955d92f546706568428632771db13ec84c15ec1c1a59f424a57",
    ),
    (
        "example_interfaces/action/Fibonacci_FeedbackMessage",
        "RIHS01_c1de71afd52e49a89c53d8262366884185bc0a02f78ce051c4e46b0a7fe59bb2",
    ),
]


@pytest.mark.parametrize(("typename", "expected"), PUBLISHED)
def test_hash_equals_the_published_one(typename: str, expected: str) -> None:
    assert rihs01(typename) == expected


def test_char_is_hashed_as_uint8_unlike_rosbags() -> None:
    """rosbags hashes msg ``char`` as FIELD_TYPE_CHAR; rosidl as uint8 (the AddTwoInts case proves rosidl's)."""
    assert rihs01("std_msgs/msg/Char") != TYPESTORE.hash_rihs01("std_msgs/msg/Char")
    assert rihs01("std_msgs/msg/UInt8") != rihs01("std_msgs/msg/Char")  # same fields, other type name
    assert rihs01("std_msgs/msg/Header") == TYPESTORE.hash_rihs01("std_msgs/msg/Header")  # no char: rosbags'


def test_every_type_the_bridge_keys_on_has_a_distinct_hash() -> None:
    names = [
        "sensor_msgs/msg/CompressedImage",
        "sensor_msgs/msg/CameraInfo",
        "tf2_msgs/msg/TFMessage",
        "nav_msgs/msg/OccupancyGrid",
        "nav_msgs/msg/Odometry",
        "visualization_msgs/msg/MarkerArray",
        "nav2_msgs/action/NavigateToPose_SendGoal",
        "nav2_msgs/action/NavigateToPose_GetResult",
        "nav2_msgs/action/NavigateToPose_FeedbackMessage",
        "nav2_msgs/action/Spin_SendGoal",
        "nav2_msgs/action/Spin_GetResult",
        "nav2_msgs/action/Spin_FeedbackMessage",
        "nav2_msgs/action/NavigateToPose",
    ]
    hashes = [rihs01(name) for name in names]
    assert all(h.startswith("RIHS01_") and len(h) == 7 + 64 for h in hashes)
    assert len(set(hashes)) == len(names)


def test_unknown_type_is_refused() -> None:
    with pytest.raises(UnknownRos2Type, match="no_such_msgs"):
        rihs01("no_such_msgs/msg/Thing")
