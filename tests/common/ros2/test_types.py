"""The type store's additions and strict decoding: malformed input gives one-line Ros2DecodeErrors only."""

from __future__ import annotations

import random
import struct

import numpy as np
import pytest

from sage.common.ros2.types import (
    Ros2DecodeError,
    Ros2EncodeError,
    UnknownRos2Type,
    default_message,
    deserialize,
    is_action,
    is_service,
    msg_class,
    serialize,
    stamp_to_s,
    time_from_s,
)


def _image() -> bytes:
    msg = default_message("sensor_msgs/msg/Image")
    msg.header.frame_id = "camera_color_optical_frame"
    msg.height, msg.width, msg.step, msg.encoding = 2, 2, 6, "rgb8"
    msg.data = np.arange(12, dtype=np.uint8)
    return serialize(msg, "sensor_msgs/msg/Image")


def test_nav2_jazzy_definitions_and_derived_types() -> None:
    assert is_action("nav2_msgs/action/NavigateToPose") and is_action("nav2_msgs/action/Spin")
    assert is_service("action_msgs/srv/CancelGoal") and is_service("nav2_msgs/action/Spin_SendGoal")
    result = default_message("nav2_msgs/action/NavigateToPose_Result")
    assert list(vars(result))[:2] == ["error_code", "error_msg"]  # Jazzy, not Humble's std_msgs/Empty
    assert vars(msg_class("nav2_msgs/action/Spin_Result"))["TIMEOUT"] == 701
    assert vars(msg_class("action_msgs/srv/CancelGoal_Response"))["ERROR_UNKNOWN_GOAL_ID"] == 2
    send = default_message("nav2_msgs/action/NavigateToPose_SendGoal_Request")
    assert send.goal_id.uuid.shape == (16,) and send.goal.behavior_tree == ""
    event = default_message("nav2_msgs/action/Spin_GetResult_Event")  # rosidl's service introspection type
    assert event.request == [] and event.response == []


def test_round_trip_and_time_conversions() -> None:
    payload = _image()
    msg = deserialize(payload, "sensor_msgs/msg/Image")
    assert msg.encoding == "rgb8" and list(msg.data) == list(range(12))
    assert serialize(msg, "sensor_msgs/msg/Image") == payload
    stamp = time_from_s(1_734_500_000.999_999_999_9)
    assert (stamp.sec, stamp.nanosec) == (1_734_500_001, 0)  # rounded up and carried
    assert stamp_to_s(time_from_s(12.25)) == 12.25
    with pytest.raises(ValueError, match="finite"):
        time_from_s(float("nan"))


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "shorter than the CDR header"),
        (b"\x00\x01\x00", "shorter than the CDR header"),
        (b"\x00\x07\x00\x00" + bytes(40), "not plain CDR"),  # XCDR2
        (b"\x01\x00\x00\x00" + bytes(40), "not plain CDR"),
        (_image()[:-3], "malformed CDR"),
        (_image() + bytes(8), "malformed CDR"),  # trailing bytes beyond padding
        (
            _image()[:68] + struct.pack("<I", 4_000_000_000) + _image()[72:],
            "malformed CDR",
        ),  # data length 4e9
    ],
)
def test_malformed_payloads_raise_one_line_decode_errors(payload: bytes, reason: str) -> None:
    with pytest.raises(Ros2DecodeError, match=reason) as info:
        deserialize(payload, "sensor_msgs/msg/Image")
    assert "\n" not in str(info.value)


def test_oversized_and_unknown_are_refused() -> None:
    with pytest.raises(Ros2DecodeError, match="over the 100-byte limit"):
        deserialize(bytes(4) + bytes(200), "std_msgs/msg/String", max_bytes=100)
    with pytest.raises(Ros2DecodeError, match="unknown ROS 2 message type"):
        deserialize(_image(), "sensor_msgs/msg/NoSuchThing")
    with pytest.raises(UnknownRos2Type):
        msg_class("sensor_msgs/msg/NoSuchThing")


def test_invalid_utf8_is_a_decode_error() -> None:
    payload = serialize(msg_class("std_msgs/msg/String")(data="abc"), "std_msgs/msg/String")
    broken = payload[:8] + b"\xff" + payload[9:]
    with pytest.raises(Ros2DecodeError):
        deserialize(broken, "std_msgs/msg/String")


def test_random_corruption_never_raises_anything_else() -> None:
    """2000 mutated payloads of nested, variable-length types: each decodes or raises Ros2DecodeError."""
    rng = random.Random(16)
    seeds = {
        "sensor_msgs/msg/Image": _image(),
        "visualization_msgs/msg/MarkerArray": serialize(
            msg_class("visualization_msgs/msg/MarkerArray")(
                markers=[default_message("visualization_msgs/msg/Marker")]
            ),
            "visualization_msgs/msg/MarkerArray",
        ),
        "action_msgs/msg/GoalStatusArray": serialize(
            msg_class("action_msgs/msg/GoalStatusArray")(
                status_list=[default_message("action_msgs/msg/GoalStatus")]
            ),
            "action_msgs/msg/GoalStatusArray",
        ),
    }
    for typename, seed in seeds.items():
        for _ in range(2000 // len(seeds)):
            data = bytearray(seed)
            for _ in range(rng.randint(1, 4)):
                data[rng.randrange(4, len(data))] = rng.randrange(256)
            cut = rng.choice([len(data), rng.randrange(4, len(data) + 1)])
            try:
                deserialize(bytes(data[:cut]), typename)
            except Ros2DecodeError as exc:
                assert "\n" not in str(exc)


def test_serialising_the_wrong_object_is_a_clear_error() -> None:
    with pytest.raises(
        Ros2EncodeError, match="cannot serialise a std_msgs__msg__String as sensor_msgs/msg/Image"
    ):
        serialize(msg_class("std_msgs/msg/String")(data="x"), "sensor_msgs/msg/Image")
    bad = default_message("std_msgs/msg/Header")
    bad.stamp.sec = 2**40  # does not fit int32
    with pytest.raises(Ros2EncodeError, match="std_msgs/msg/Header"):
        serialize(bad, "std_msgs/msg/Header")
