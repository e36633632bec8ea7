"""The project's ROS 2 type store and strict CDR (de)serialisation.

The store is rosbags' ROS 2 Jazzy store (every standard message: std_msgs, sensor_msgs, geometry_msgs,
nav_msgs, tf2_msgs, visualization_msgs, action_msgs, unique_identifier_msgs, service_msgs, ...) plus
what ROS builds from ``.srv`` and ``.action`` files and rosbags does not ship: ``action_msgs/srv/CancelGoal``
and Nav2's ``NavigateToPose`` and ``Spin`` in their Jazzy definitions, each with every type rosidl derives
from it (``X_Goal``, ``X_SendGoal_Request``, ``X_FeedbackMessage``, ``X_SendGoal_Event``, ...), so that
they serialise, and hash (:mod:`sage.common.ros2.type_hash`), exactly as ROS's generated code does.

Decoding is strict and bounded: a payload that is too short, too large, not CDR, truncated or followed by
trailing bytes raises :class:`Ros2DecodeError` with a one-line reason, never anything else, so a
subscriber can count and report it instead of crashing in Zenoh's thread.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import TypesysError

DEFAULT_MAX_BYTES = 64 * 1024 * 1024
"""Largest payload :func:`deserialize` accepts unless told otherwise (a 4K RGB image is ~25 MB)."""

_CDR_LE = b"\x00\x01"
_CDR_BE = b"\x00\x00"

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


class Ros2DecodeError(ValueError):
    """A payload that is not a valid CDR message of the expected type; the message is one line."""


class Ros2EncodeError(ValueError):
    """A message object that cannot be serialised as the given type (wrong class, field or value)."""


class UnknownRos2Type(KeyError):
    """A type name the project type store does not hold."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else "unknown ROS 2 type"


# -- definitions rosbags does not ship ------------------------------------------------------------------
# Verbatim field lines (comments and blank lines dropped) of the Jazzy sources:
# ros2/rcl_interfaces jazzy action_msgs/srv/CancelGoal.srv and ros-navigation/navigation2 jazzy
# nav2_msgs/action/{NavigateToPose,Spin}.action (Jazzy results carry error_code and error_msg).
CANCEL_GOAL_SRV = """\
GoalInfo goal_info
---
int8 ERROR_NONE=0
int8 ERROR_REJECTED=1
int8 ERROR_UNKNOWN_GOAL_ID=2
int8 ERROR_GOAL_TERMINATED=3
int8 return_code
GoalInfo[] goals_canceling
"""

NAVIGATE_TO_POSE_ACTION = """\
geometry_msgs/PoseStamped pose
string behavior_tree
---
uint16 NONE=0
uint16 error_code
string error_msg
---
geometry_msgs/PoseStamped current_pose
builtin_interfaces/Duration navigation_time
builtin_interfaces/Duration estimated_time_remaining
int16 number_of_recoveries
float32 distance_remaining
"""

SPIN_ACTION = """\
float32 target_yaw
builtin_interfaces/Duration time_allowance
---
uint16 NONE=0
uint16 UNKNOWN=700
uint16 TIMEOUT=701
uint16 TF_ERROR=702
uint16 COLLISION_AHEAD=703
builtin_interfaces/Duration total_elapsed_time
uint16 error_code
string error_msg
---
float32 angular_distance_traveled
"""

_UUID = (Nodetype.NAME, "unique_identifier_msgs/msg/UUID")
_TIME = (Nodetype.NAME, "builtin_interfaces/msg/Time")


def _name(typename: str) -> tuple[Nodetype, str]:
    return (Nodetype.NAME, typename)


def _base(kind: str) -> tuple[Nodetype, tuple[str, int]]:
    return (Nodetype.BASE, (kind, 0))


def _parse(package: str, text: str) -> tuple[list[Any], list[Any]]:
    """(constants, fields) of one ``.msg`` section; relative type names resolve within ``package``."""
    parsed = get_types_from_msg(text, f"{package}/msg/_Section")
    consts, fields = next(iter(parsed.values()))
    return list(consts), list(fields)


def _sections(text: str, count: int) -> list[str]:
    parts = [part.strip("\n") for part in text.split("\n---\n")]
    if len(parts) != count:
        raise TypesysError(f"expected {count} sections separated by '---', got {len(parts)}")
    return parts


def _service_defs(srvtype: str, request: Any, response: Any) -> dict[str, Any]:
    """``X_Request``, ``X_Response`` and the introspection message ``X_Event`` rosidl generates."""
    return {
        f"{srvtype}_Request": request,
        f"{srvtype}_Response": response,
        f"{srvtype}_Event": (
            [],
            [
                ("info", _name("service_msgs/msg/ServiceEventInfo")),
                ("request", (Nodetype.SEQUENCE, (_name(f"{srvtype}_Request"), 1))),
                ("response", (Nodetype.SEQUENCE, (_name(f"{srvtype}_Response"), 1))),
            ],
        ),
    }


def register_interface(typename: str, text: str) -> None:
    """Add a ``.msg``, ``.srv`` or ``.action`` definition (by its ``pkg/{msg,srv,action}/Name``) to the store.

    Services and actions get every type rosidl derives from them (rosidl_parser's ``Action``): the
    goal, result and feedback messages, the ``SendGoal`` and ``GetResult`` services with their requests,
    responses and events, and ``X_FeedbackMessage``. Registering the same definition twice is a no-op.
    """
    package, kind, _ = typename.split("/")
    defs: dict[str, Any] = {}
    if kind == "msg":
        defs[typename] = _parse(package, text)
    elif kind == "srv":
        request, response = _sections(text, 2)
        defs.update(_service_defs(typename, _parse(package, request), _parse(package, response)))
    elif kind == "action":
        goal, result, feedback = _sections(text, 3)
        defs[f"{typename}_Goal"] = _parse(package, goal)
        defs[f"{typename}_Result"] = _parse(package, result)
        defs[f"{typename}_Feedback"] = _parse(package, feedback)
        send_goal_request: Any = ([], [("goal_id", _UUID), ("goal", _name(f"{typename}_Goal"))])
        send_goal_response: Any = ([], [("accepted", _base("bool")), ("stamp", _TIME)])
        get_result_request: Any = ([], [("goal_id", _UUID)])
        get_result_response: Any = ([], [("status", _base("int8")), ("result", _name(f"{typename}_Result"))])
        defs.update(_service_defs(f"{typename}_SendGoal", send_goal_request, send_goal_response))
        defs.update(_service_defs(f"{typename}_GetResult", get_result_request, get_result_response))
        defs[f"{typename}_FeedbackMessage"] = (
            [],
            [("goal_id", _UUID), ("feedback", _name(f"{typename}_Feedback"))],
        )
    else:
        raise TypesysError(f"{typename!r}: the middle part must be msg, srv or action")
    TYPESTORE.register(defs)


register_interface("action_msgs/srv/CancelGoal", CANCEL_GOAL_SRV)
register_interface("nav2_msgs/action/NavigateToPose", NAVIGATE_TO_POSE_ACTION)
register_interface("nav2_msgs/action/Spin", SPIN_ACTION)


# -- access -----------------------------------------------------------------------------------------------
def msg_class(typename: str) -> type:
    """The dataclass of a message type, e.g. ``msg_class("sensor_msgs/msg/Image")(header=..., ...)``."""
    try:
        return TYPESTORE.types[typename]
    except KeyError:
        raise UnknownRos2Type(f"unknown ROS 2 message type {typename!r}") from None


def is_message(typename: str) -> bool:
    return typename in TYPESTORE.fielddefs


def is_service(typename: str) -> bool:
    """Whether ``typename`` is a service (``pkg/srv/X`` or an action's ``X_SendGoal``/``X_GetResult``)."""
    return f"{typename}_Request" in TYPESTORE.fielddefs and f"{typename}_Response" in TYPESTORE.fielddefs


def is_action(typename: str) -> bool:
    return is_service(f"{typename}_SendGoal") and is_message(f"{typename}_FeedbackMessage")


_NUMPY = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
    "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}  # fmt: skip


def _default(desc: Any) -> Any:
    node, rest = desc
    if node == Nodetype.NAME:
        return default_message(rest)
    if node == Nodetype.BASE:
        kind = rest[0]
        return "" if kind == "string" else False if kind == "bool" else 0.0 if kind.startswith("float") else 0
    (inner_node, inner), count = rest
    length = count if node == Nodetype.ARRAY else 0
    if inner_node == Nodetype.BASE and inner[0] in _NUMPY:
        return np.zeros(length, dtype=_NUMPY[inner[0]])
    return [_default((inner_node, inner)) for _ in range(length)]


def default_message(typename: str) -> Any:
    """A message with every field zero, empty or default-constructed, as ROS's generated code makes one."""
    if typename not in TYPESTORE.fielddefs:
        raise UnknownRos2Type(f"unknown ROS 2 message type {typename!r}")
    _, fields = TYPESTORE.fielddefs[typename]
    return TYPESTORE.types[typename](**{name: _default(desc) for name, desc in fields})


def serialize(msg: object, typename: str) -> bytes:
    """CDR little-endian with the 4-byte encapsulation header, as every ROS 2 middleware sends it."""
    if typename not in TYPESTORE.fielddefs:
        raise UnknownRos2Type(f"unknown ROS 2 message type {typename!r}")
    expected = TYPESTORE.types[typename]
    if type(msg) is not expected:
        raise Ros2EncodeError(f"cannot serialise a {type(msg).__name__} as {typename}")
    try:
        return bytes(TYPESTORE.serialize_cdr(msg, typename, little_endian=True))
    except (SerdeError, struct.error, AttributeError, TypeError, ValueError, OverflowError) as exc:
        raise Ros2EncodeError(f"cannot serialise {typename}: {type(exc).__name__}: {exc}") from exc


def deserialize(data: bytes | memoryview, typename: str, max_bytes: int = DEFAULT_MAX_BYTES) -> Any:
    """The message in ``data``; :class:`Ros2DecodeError` (one line) for anything but one whole valid one."""
    size = len(data)
    if typename not in TYPESTORE.fielddefs:
        raise Ros2DecodeError(f"unknown ROS 2 message type {typename!r}")
    if size > max_bytes:
        raise Ros2DecodeError(f"{typename}: payload of {size} bytes is over the {max_bytes}-byte limit")
    if size < 4:
        raise Ros2DecodeError(f"{typename}: payload of {size} bytes is shorter than the CDR header")
    header = bytes(data[:2])
    if header not in (_CDR_LE, _CDR_BE):
        raise Ros2DecodeError(
            f"{typename}: encapsulation {header.hex()} is not plain CDR (0000 big- or 0001 little-endian)"
        )
    try:
        return TYPESTORE.deserialize_cdr(data, typename)
    except (SerdeError, struct.error, ValueError, IndexError, TypeError, OverflowError, MemoryError) as exc:
        reason = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise Ros2DecodeError(f"{typename}: malformed CDR ({reason})") from exc


# -- time -------------------------------------------------------------------------------------------------
def stamp_to_s(time_msg: Any) -> float:
    """Seconds of a ``builtin_interfaces/msg/Time`` (or ``Duration``)."""
    return float(time_msg.sec) + float(time_msg.nanosec) * 1e-9


def time_from_s(t: float) -> Any:
    """A ``builtin_interfaces/msg/Time`` for ``t`` seconds, nanoseconds rounded and carried."""
    if not math.isfinite(t):
        raise ValueError(f"time must be finite, got {t}")
    sec = math.floor(t)
    nanosec = round((t - sec) * 1e9)
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return msg_class("builtin_interfaces/msg/Time")(sec=int(sec), nanosec=int(nanosec))
