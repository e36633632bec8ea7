"""Key conventions, liveliness tokens and attachments against the examples rmw_zenoh documents."""

from __future__ import annotations

import struct

import pytest

from sage.common.ros2.keys import (
    ACTION_STATUS_QOS,
    SERVICE_QOS,
    Attachment,
    Qos,
    convention,
    dds_type_name,
    liveliness_token,
    resolve_name,
)
from sage.common.ros2.types import register_interface

register_interface("example_interfaces/srv/AddTwoInts", "int64 a\nint64 b\n---\nint64 sum\n")

STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
ADD_HASH = "RIHS01_e118de6bf5eeb66a2491b5bda11202e7b68f198d6f67922cf30364858239c81a"


# -- rmw_zenoh: ros2/rmw_zenoh docs/design.md examples, verbatim ------------------------------------------
def test_rmw_zenoh_topic_and_service_keys() -> None:
    assert (
        convention("rmw_zenoh").topic_key("/chatter", "std_msgs/msg/String")
        == f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    assert (
        convention("rmw_zenoh", namespace="/robot1").topic_key("chatter", "std_msgs/msg/String")
        == f"0/robot1/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    assert (
        convention("rmw_zenoh", domain_id=2).service_key("add_two_ints", "example_interfaces/srv/AddTwoInts")
        == f"2/add_two_ints/example_interfaces::srv::dds_::AddTwoInts_/{ADD_HASH}"
    )


def test_rmw_zenoh_absolute_names_ignore_the_namespace_and_selectors_take_any_hash() -> None:
    keys = convention("rmw_zenoh", domain_id=7, namespace="robot1")
    assert keys.topic_key("/tf", "tf2_msgs/msg/TFMessage").startswith(
        "7/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_"
    )
    assert keys.topic_selector("camera/color/image_raw", "sensor_msgs/msg/Image") == (
        "7/robot1/camera/color/image_raw/sensor_msgs::msg::dds_::Image_/*"
    )


def test_rmw_zenoh_action_keys_use_the_derived_types() -> None:
    keys = convention("rmw_zenoh")
    action = ("navigate_to_pose", "nav2_msgs/action/NavigateToPose")
    send = keys.action_service_key(*action, "send_goal")
    assert send.startswith(
        "0/navigate_to_pose/_action/send_goal/nav2_msgs::action::dds_::NavigateToPose_SendGoal_/"
    )
    assert keys.action_service_key(*action, "cancel_goal") == (
        "0/navigate_to_pose/_action/cancel_goal/action_msgs::srv::dds_::CancelGoal_/"
        "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
    )
    assert (
        "/_action/get_result/nav2_msgs::action::dds_::NavigateToPose_GetResult_/"
        in keys.action_service_key(*action, "get_result")
    )
    assert (
        "/_action/feedback/nav2_msgs::action::dds_::NavigateToPose_FeedbackMessage_/"
        in keys.action_topic_key(*action, "feedback")
    )
    assert keys.action_topic_key(*action, "status").endswith(
        "/_action/status/action_msgs::msg::dds_::GoalStatusArray_/"
        "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e"
    )


def test_liveliness_tokens_match_design_md() -> None:
    assert (
        liveliness_token(
            domain_id=2,
            zid="aac3178e146ba6f1fc6e6a4085e77f21",
            node_id=0,
            entity_id=0,
            kind="NN",
            node_namespace="/",
            node_name="listener",
        )
        == "@ros2_lv/2/aac3178e146ba6f1fc6e6a4085e77f21/0/0/NN/%/%/listener"
    )
    assert (
        liveliness_token(
            domain_id=2,
            zid="8b20917502ee955ac4476e0266340d5c",
            node_id=0,
            entity_id=10,
            kind="MP",
            node_namespace="/",
            node_name="talker",
            name="/chatter",
            typename="std_msgs/msg/String",
            qos=Qos(depth=7),
        )
        == f"@ros2_lv/2/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{STRING_HASH}/::,7:,:,:,,"
    )
    assert (
        liveliness_token(
            domain_id=2,
            zid="f9980ee0495eaafb3e38f0d19e2eae12",
            node_id=0,
            entity_id=10,
            kind="SS",
            node_namespace="/",
            node_name="add_two_ints_server",
            name="/add_two_ints",
            typename="example_interfaces/srv/AddTwoInts",
            qos=SERVICE_QOS,
        )
        == f"@ros2_lv/2/f9980ee0495eaafb3e38f0d19e2eae12/0/10/SS/%/%/add_two_ints_server/%add_two_ints/"
        f"example_interfaces::srv::dds_::AddTwoInts_/{ADD_HASH}/::,10:,:,:,,"
    )


def test_qos_strings() -> None:
    assert Qos(depth=10).keyexpr() == "::,10:,:,:,,"
    assert Qos(depth=42).keyexpr() == "::,:,:,:,,"  # rmw_zenoh's default depth is left blank
    assert ACTION_STATUS_QOS.keyexpr() == ":1:,1:,:,:,,"
    assert Qos(depth=5, best_effort=True).keyexpr() == "2::,5:,:,:,,"


def test_attachment_layout_and_strict_decode() -> None:
    gid = bytes(range(16))
    raw = Attachment(7, 1_700_000_000_123_456_789, gid).encode()
    assert (
        raw == struct.pack("<qq", 7, 1_700_000_000_123_456_789) + b"\x10" + gid
    )  # design.md: 8 + 8 + 1 + 16
    assert Attachment.decode(raw) == Attachment(7, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ValueError, match="33 bytes"):
        Attachment.decode(raw[:-1])
    with pytest.raises(ValueError, match="GID length"):
        Attachment.decode(raw[:16] + b"\x18" + gid)


# -- zenoh-bridge-ros2dds -----------------------------------------------------------------------------------
def test_ros2dds_keys_are_names_with_the_bridge_namespace_on_every_name() -> None:
    plain = convention("ros2dds")
    assert plain.topic_key("/camera/color/image_raw", "sensor_msgs/msg/Image") == "camera/color/image_raw"
    assert plain.topic_selector("/tf", "tf2_msgs/msg/TFMessage") == "tf"
    assert plain.service_key("add_two_ints", "example_interfaces/srv/AddTwoInts") == "add_two_ints"
    assert (
        plain.action_service_key("spin", "nav2_msgs/action/Spin", "get_result") == "spin/_action/get_result"
    )
    assert plain.action_topic_key("spin", "nav2_msgs/action/Spin", "status") == "spin/_action/status"
    bot = convention("ros2dds", namespace="/bot1")
    assert bot.topic_key("/tf", "tf2_msgs/msg/TFMessage") == "bot1/tf"
    assert bot.topic_key("map", "nav_msgs/msg/OccupancyGrid") == "bot1/map"
    assert not bot.announces and convention("rmw_zenoh").announces


# -- names ---------------------------------------------------------------------------------------------------
def test_names_resolve_and_bad_ones_are_refused() -> None:
    assert resolve_name("image_raw", "/camera") == "/camera/image_raw"
    assert resolve_name("/tf", "/robot1") == "/tf"
    assert dds_type_name("sensor_msgs/msg/Image") == "sensor_msgs::msg::dds_::Image_"
    for bad in ["", "a/*", "/a//b", "a/", "1abc", "a b", "**"]:
        with pytest.raises(ValueError, match="not a ROS name"):
            convention("rmw_zenoh").topic_key(bad, "std_msgs/msg/String")
    with pytest.raises(ValueError, match="unknown ROS 2 key convention"):
        convention("dds")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        convention("rmw_zenoh", domain_id=300)
