# mypy: disable-error-code="type-arg,valid-type,arg-type"
# (pycdr2 annotations are runtime type constructors such as sequence[uint8], not static types)
"""Byte-level cross-check of our CDR (rosbags) against pycdr2, an independent implementation (cyclonedds-python).

Every message type the bridge, the robot double and the bags use is written out here a second time as a
pycdr2 ``IdlStruct`` following the ROS 2 Jazzy definition, filled with values that exercise alignment
(odd-length strings and sequences, 1-, 2-, 4- and 8-byte fields next to each other), serialised by pycdr2
and by :func:`sage.common.ros2.types.serialize`; the bytes must be identical and must decode back to the
same bytes. (No ``from __future__ import annotations`` here: pycdr2 reads the annotations as types.)
"""

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest
from pycdr2 import IdlStruct
from pycdr2.types import array, float32, float64, int8, int16, int32, sequence, uint8, uint16, uint32
from rosbags.interfaces import Nodetype

from sage.common.ros2.types import TYPESTORE, deserialize, msg_class, serialize


# -- the same structs, written for pycdr2 -------------------------------------------------------------------
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::Time"):
    sec: int32
    nanosec: uint32


@dataclass
class Duration(IdlStruct, typename="builtin_interfaces::msg::Duration"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::Header"):
    stamp: Time
    frame_id: str


@dataclass
class String(IdlStruct, typename="std_msgs::msg::String"):
    data: str


@dataclass
class ColorRGBA(IdlStruct, typename="std_msgs::msg::ColorRGBA"):
    r: float32
    g: float32
    b: float32
    a: float32


@dataclass
class Clock(IdlStruct, typename="rosgraph_msgs::msg::Clock"):
    clock: Time


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::Image"):
    header: Header
    height: uint32
    width: uint32
    encoding: str
    is_bigendian: uint8
    step: uint32
    data: sequence[uint8]


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::CompressedImage"):
    header: Header
    format: str
    data: sequence[uint8]


@dataclass
class RegionOfInterest(IdlStruct, typename="sensor_msgs::msg::RegionOfInterest"):
    x_offset: uint32
    y_offset: uint32
    height: uint32
    width: uint32
    do_rectify: bool


@dataclass
class CameraInfo(IdlStruct, typename="sensor_msgs::msg::CameraInfo"):
    header: Header
    height: uint32
    width: uint32
    distortion_model: str
    d: sequence[float64]
    k: array[float64, 9]
    r: array[float64, 9]
    p: array[float64, 12]
    binning_x: uint32
    binning_y: uint32
    roi: RegionOfInterest


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::Point"):
    x: float64
    y: float64
    z: float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::Vector3"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::Quaternion"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::Pose"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::PoseStamped"):
    header: Header
    pose: Pose


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::Transform"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::TransformStamped"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::Twist"):
    linear: Vector3
    angular: Vector3


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::PoseWithCovariance"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::TwistWithCovariance"):
    twist: Twist
    covariance: array[float64, 36]


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::TFMessage"):
    transforms: sequence[TransformStamped]


@dataclass
class MapMetaData(IdlStruct, typename="nav_msgs::msg::MapMetaData"):
    map_load_time: Time
    resolution: float32
    width: uint32
    height: uint32
    origin: Pose


@dataclass
class OccupancyGrid(IdlStruct, typename="nav_msgs::msg::OccupancyGrid"):
    header: Header
    info: MapMetaData
    data: sequence[int8]


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::Odometry"):
    header: Header
    child_frame_id: str
    pose: PoseWithCovariance
    twist: TwistWithCovariance


@dataclass
class UVCoordinate(IdlStruct, typename="visualization_msgs::msg::UVCoordinate"):
    u: float32
    v: float32


@dataclass
class MeshFile(IdlStruct, typename="visualization_msgs::msg::MeshFile"):
    filename: str
    data: sequence[uint8]


@dataclass
class Marker(IdlStruct, typename="visualization_msgs::msg::Marker"):
    header: Header
    ns: str
    id: int32
    type: int32
    action: int32
    pose: Pose
    scale: Vector3
    color: ColorRGBA
    lifetime: Duration
    frame_locked: bool
    points: sequence[Point]
    colors: sequence[ColorRGBA]
    texture_resource: str
    texture: CompressedImage
    uv_coordinates: sequence[UVCoordinate]
    text: str
    mesh_resource: str
    mesh_file: MeshFile
    mesh_use_embedded_materials: bool


@dataclass
class MarkerArray(IdlStruct, typename="visualization_msgs::msg::MarkerArray"):
    markers: sequence[Marker]


@dataclass
class UUID(IdlStruct, typename="unique_identifier_msgs::msg::UUID"):
    uuid: array[uint8, 16]


@dataclass
class GoalInfo(IdlStruct, typename="action_msgs::msg::GoalInfo"):
    goal_id: UUID
    stamp: Time


@dataclass
class GoalStatus(IdlStruct, typename="action_msgs::msg::GoalStatus"):
    goal_info: GoalInfo
    status: int8


@dataclass
class GoalStatusArray(IdlStruct, typename="action_msgs::msg::GoalStatusArray"):
    status_list: sequence[GoalStatus]


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::CancelGoal_Request"):
    goal_info: GoalInfo


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::CancelGoal_Response"):
    return_code: int8
    goals_canceling: sequence[GoalInfo]


@dataclass
class NavGoal(IdlStruct, typename="nav2_msgs::action::NavigateToPose_Goal"):
    pose: PoseStamped
    behavior_tree: str


@dataclass
class NavResult(IdlStruct, typename="nav2_msgs::action::NavigateToPose_Result"):
    error_code: uint16
    error_msg: str


@dataclass
class NavFeedback(IdlStruct, typename="nav2_msgs::action::NavigateToPose_Feedback"):
    current_pose: PoseStamped
    navigation_time: Duration
    estimated_time_remaining: Duration
    number_of_recoveries: int16
    distance_remaining: float32


@dataclass
class NavSendGoalRequest(IdlStruct, typename="nav2_msgs::action::NavigateToPose_SendGoal_Request"):
    goal_id: UUID
    goal: NavGoal


@dataclass
class SendGoalResponse(IdlStruct, typename="nav2_msgs::action::NavigateToPose_SendGoal_Response"):
    accepted: bool
    stamp: Time


@dataclass
class GetResultRequest(IdlStruct, typename="nav2_msgs::action::NavigateToPose_GetResult_Request"):
    goal_id: UUID


@dataclass
class NavGetResultResponse(IdlStruct, typename="nav2_msgs::action::NavigateToPose_GetResult_Response"):
    status: int8
    result: NavResult


@dataclass
class NavFeedbackMessage(IdlStruct, typename="nav2_msgs::action::NavigateToPose_FeedbackMessage"):
    goal_id: UUID
    feedback: NavFeedback


@dataclass
class SpinGoal(IdlStruct, typename="nav2_msgs::action::Spin_Goal"):
    target_yaw: float32
    time_allowance: Duration


@dataclass
class SpinResult(IdlStruct, typename="nav2_msgs::action::Spin_Result"):
    total_elapsed_time: Duration
    error_code: uint16
    error_msg: str


@dataclass
class SpinFeedback(IdlStruct, typename="nav2_msgs::action::Spin_Feedback"):
    angular_distance_traveled: float32


@dataclass
class SpinSendGoalRequest(IdlStruct, typename="nav2_msgs::action::Spin_SendGoal_Request"):
    goal_id: UUID
    goal: SpinGoal


@dataclass
class SpinGetResultResponse(IdlStruct, typename="nav2_msgs::action::Spin_GetResult_Response"):
    status: int8
    result: SpinResult


@dataclass
class SpinFeedbackMessage(IdlStruct, typename="nav2_msgs::action::Spin_FeedbackMessage"):
    goal_id: UUID
    feedback: SpinFeedback


# -- values that exercise alignment --------------------------------------------------------------------------
STAMP = Time(1_734_500_000, 123_456_789)
HEADER = Header(STAMP, "camera_color_optical_frame")
POSE = Pose(Point(1.5, -2.25, 0.125), Quaternion(0.0, 0.0, 0.38268343, 0.92387953))
POSE_STAMPED = PoseStamped(Header(STAMP, "map"), POSE)
TF = TransformStamped(Header(STAMP, "odom"), "base_link", Transform(Vector3(0.1, 0.2, 0.3), POSE.orientation))
GOAL_ID = UUID(list(range(200, 216)))
COVARIANCE = [0.01 * i for i in range(36)]
TWIST = Twist(Vector3(0.5, 0.0, 0.0), Vector3(0.0, 0.0, -0.3))
COMPRESSED = CompressedImage(HEADER, "png", [137, 80, 78, 71, 13])
MARKER = Marker(
    Header(STAMP, "map"), "frontiers", 7, 2, 0, POSE, Vector3(0.2, 0.2, 0.2), ColorRGBA(1.0, 0.5, 0.0, 0.8),
    Duration(1, 500), True, [Point(1.0, 2.0, 0.0), Point(3.0, 4.0, 0.5), Point(-1.0, 0.0, 0.0)],
    [ColorRGBA(0.1, 0.2, 0.3, 1.0)], "", COMPRESSED, [UVCoordinate(0.25, 0.75)], "bed 0.82", "",
    MeshFile("m.dae", [1, 2, 3]), False,
)  # fmt: skip
CAMERA_INFO = CameraInfo(
    HEADER, 480, 640, "plumb_bob", [0.0, 0.0, 0.0, 0.0, 0.0],
    [525.0, 0.0, 319.5, 0.0, 525.0, 239.5, 0.0, 0.0, 1.0], [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
    [525.0, 0.0, 319.5, 0.0, 0.0, 525.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0], 0, 0, RegionOfInterest(0, 0, 0, 0, False),
)  # fmt: skip
NAV_GOAL = NavGoal(POSE_STAMPED, "")
NAV_RESULT = NavResult(204, "no valid path")
NAV_FEEDBACK = NavFeedback(POSE_STAMPED, Duration(12, 5), Duration(3, 0), 1, 2.75)
SPIN_GOAL = SpinGoal(1.5707964, Duration(10, 0))
SPIN_RESULT = SpinResult(Duration(4, 250_000_000), 701, "timed out")

CASES: list[tuple[str, IdlStruct]] = [
    ("builtin_interfaces/msg/Time", STAMP),
    ("builtin_interfaces/msg/Duration", Duration(-3, 999_999_999)),
    ("std_msgs/msg/Header", HEADER),
    ("std_msgs/msg/String", String('{"prompt": "a bed", "time_limit_s": 120}')),
    ("rosgraph_msgs/msg/Clock", Clock(STAMP)),
    ("sensor_msgs/msg/Image", Image(HEADER, 2, 3, "rgb8", 0, 9, list(range(18)))),
    ("sensor_msgs/msg/Image", Image(HEADER, 1, 3, "16UC1", 0, 6, [0, 1, 255, 3, 7, 7])),
    ("sensor_msgs/msg/CompressedImage", COMPRESSED),
    ("sensor_msgs/msg/CameraInfo", CAMERA_INFO),
    ("geometry_msgs/msg/PoseStamped", POSE_STAMPED),
    ("geometry_msgs/msg/TransformStamped", TF),
    ("geometry_msgs/msg/Twist", TWIST),
    ("tf2_msgs/msg/TFMessage", TFMessage([TF, TransformStamped(Header(STAMP, "map"), "odom", TF.transform)])),
    (
        "nav_msgs/msg/OccupancyGrid",
        OccupancyGrid(Header(STAMP, "map"), MapMetaData(STAMP, 0.05, 3, 2, POSE), [-1, 0, 100, 50, -1, 0, 7]),
    ),
    (
        "nav_msgs/msg/Odometry",
        Odometry(
            Header(STAMP, "odom"),
            "base_link",
            PoseWithCovariance(POSE, COVARIANCE),
            TwistWithCovariance(TWIST, COVARIANCE),
        ),
    ),
    ("visualization_msgs/msg/Marker", MARKER),
    (
        "visualization_msgs/msg/MarkerArray",
        MarkerArray([MARKER, dataclasses.replace(MARKER, id=8, text="x")]),
    ),
    ("unique_identifier_msgs/msg/UUID", GOAL_ID),
    ("action_msgs/msg/GoalStatusArray", GoalStatusArray([GoalStatus(GoalInfo(GOAL_ID, STAMP), 2)])),
    ("action_msgs/srv/CancelGoal_Request", CancelGoalRequest(GoalInfo(GOAL_ID, Time(0, 0)))),
    ("action_msgs/srv/CancelGoal_Response", CancelGoalResponse(0, [GoalInfo(GOAL_ID, STAMP)])),
    ("nav2_msgs/action/NavigateToPose_Goal", NAV_GOAL),
    ("nav2_msgs/action/NavigateToPose_Result", NAV_RESULT),
    ("nav2_msgs/action/NavigateToPose_Feedback", NAV_FEEDBACK),
    ("nav2_msgs/action/NavigateToPose_SendGoal_Request", NavSendGoalRequest(GOAL_ID, NAV_GOAL)),
    ("nav2_msgs/action/NavigateToPose_SendGoal_Response", SendGoalResponse(True, STAMP)),
    ("nav2_msgs/action/NavigateToPose_GetResult_Request", GetResultRequest(GOAL_ID)),
    ("nav2_msgs/action/NavigateToPose_GetResult_Response", NavGetResultResponse(6, NAV_RESULT)),
    ("nav2_msgs/action/NavigateToPose_FeedbackMessage", NavFeedbackMessage(GOAL_ID, NAV_FEEDBACK)),
    ("nav2_msgs/action/Spin_Goal", SPIN_GOAL),
    ("nav2_msgs/action/Spin_Result", SPIN_RESULT),
    ("nav2_msgs/action/Spin_Feedback", SpinFeedback(0.785)),
    ("nav2_msgs/action/Spin_SendGoal_Request", SpinSendGoalRequest(GOAL_ID, SPIN_GOAL)),
    ("nav2_msgs/action/Spin_SendGoal_Response", SendGoalResponse(False, Time(0, 0))),
    ("nav2_msgs/action/Spin_GetResult_Request", GetResultRequest(GOAL_ID)),
    ("nav2_msgs/action/Spin_GetResult_Response", SpinGetResultResponse(4, SPIN_RESULT)),
    ("nav2_msgs/action/Spin_FeedbackMessage", SpinFeedbackMessage(GOAL_ID, SpinFeedback(-0.5))),
]

_DTYPES = {"uint8": np.uint8, "int8": np.int8, "float32": np.float32, "float64": np.float64}


def _field_value(desc: Any, value: Any) -> Any:
    node, rest = desc
    if node == Nodetype.NAME:
        return _to_rosbags(rest, value)
    if node == Nodetype.BASE:
        return value
    (inner_node, inner), _ = rest
    if inner_node == Nodetype.BASE and inner[0] in _DTYPES:
        return np.array(value, dtype=_DTYPES[inner[0]])
    return [_field_value((inner_node, inner), item) for item in value]


def _to_rosbags(typename: str, value: IdlStruct) -> Any:
    """The rosbags message with the same field values as the pycdr2 struct (fields matched by name)."""
    _, fields = TYPESTORE.fielddefs[typename]
    ours = [name for name, _ in fields]
    theirs = [f.name for f in dataclasses.fields(value)]
    assert ours == theirs, f"{typename}: field lists differ: {ours} vs {theirs}"
    return msg_class(typename)(**{name: _field_value(desc, getattr(value, name)) for name, desc in fields})


@pytest.mark.parametrize(("typename", "reference"), CASES, ids=[f"{t}-{i}" for i, (t, _) in enumerate(CASES)])
def test_bytes_equal_pycdr2(typename: str, reference: IdlStruct) -> None:
    expected = reference.serialize()
    ours = serialize(_to_rosbags(typename, reference), typename)
    assert ours == expected, f"{typename}: ours {ours.hex()} != pycdr2 {expected.hex()}"
    assert serialize(deserialize(expected, typename), typename) == expected
    assert type(reference).deserialize(ours).serialize() == expected  # pycdr2 reads ours back
