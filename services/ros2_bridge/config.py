"""Configuration of the ROS 2 bridge: key convention, topic, frame and action names, sync and TF limits.

Defaults are a ROS 2 robot with a RealSense-style RGB-D camera and Nav2: REP-105 frames (``map``,
``odom``, ``base_link``), the camera driver's optical frame and topics (colour, depth aligned to
colour, colour camera info), ``/tf`` and ``/tf_static``, ``/map`` from the SLAM or map server, and
Nav2's ``navigate_to_pose`` and ``spin`` action servers. docs/robot.md lists what a robot must provide.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from sage.common.config import ServiceSettings, StrictModel
from sage.common.ros2.link import NODE_NAME, Ros2Link

ROS_NAME = r"^/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$"
"""A ROS topic or action name (absolute, or relative to the namespace): no empty or trailing parts."""
FRAME_ID = r"^/?[A-Za-z_][A-Za-z0-9_./-]{0,63}$"


def _topic(default: str, description: str) -> str:
    return Field(default=default, pattern=ROS_NAME, description=description)


class RosSettings(Ros2Link):
    """How ROS 2 traffic is carried on Zenoh, and the bridge's node name."""

    node_name: str = Field(
        default="sage_ros2_bridge", pattern=NODE_NAME, description="the bridge's ROS node name"
    )


class TopicSettings(StrictModel):
    """ROS topic names, in and out."""

    color: str = _topic(
        "/camera/color/image_raw", "sensor_msgs/Image colour (rgb8, bgr8, rgba8, bgra8, mono8)"
    )
    depth: str = _topic(
        "/camera/aligned_depth_to_color/image_raw",
        "sensor_msgs/Image depth aligned to colour (16UC1 mm, 32FC1 m)",
    )
    camera_info: str = _topic("/camera/color/camera_info", "sensor_msgs/CameraInfo of the colour camera")
    tf: str = _topic("/tf", "tf2_msgs/TFMessage, dynamic transforms")
    tf_static: str = _topic("/tf_static", "tf2_msgs/TFMessage, static transforms")
    map: str = _topic("/map", "nav_msgs/OccupancyGrid of the SLAM or map server")
    odom: str = _topic("/odom", "nav_msgs/Odometry (read only when pose_source is odom)")
    instance_ids: str = _topic(
        "/camera/instance_segmentation/image_raw",
        "sensor_msgs/Image 32SC1 instance ids (read only with truth)",
    )
    instance_labels: str = _topic(
        "/camera/instance_segmentation/labels",
        "std_msgs/String JSON labels of the ids (read only with truth)",
    )
    markers: str = _topic(
        "/sage/markers", "out: visualization_msgs/MarkerArray of graph nodes and the target"
    )
    value_map: str = _topic(
        "/sage/value_map",
        "out: nav_msgs/OccupancyGrid, the running search's value map (0..100, -1 where never observed)",
    )
    status: str = _topic("/sage/status", "out: std_msgs/String, each search status as JSON")
    search_request: str = _topic("/sage/search", "in: std_msgs/String, a prompt or a JSON search request")
    search_result: str = _topic("/sage/search_result", "out: std_msgs/String, each search result as JSON")


class FrameSettings(StrictModel):
    """TF frame ids (REP-105 and the camera driver's optical frame)."""

    map: str = Field(default="map", pattern=FRAME_ID, description="the global frame our map frame is")
    base: str = Field(default="base_link", pattern=FRAME_ID, description="the robot base")
    camera: str = Field(
        default="camera_color_optical_frame",
        pattern=FRAME_ID,
        description="the colour camera's optical frame (x right, y down, z forward); images in another frame are refused",
    )


class ActionSettings(StrictModel):
    """Nav2's action servers and how long the bridge waits on them."""

    navigate_to_pose: str = _topic("navigate_to_pose", "nav2_msgs/NavigateToPose action")
    spin: str = _topic("spin", "nav2_msgs/Spin action")
    behavior_tree: str = Field(
        default="", max_length=1024, description="NavigateToPose behavior_tree; empty: Nav2's default"
    )
    send_goal_timeout_s: float = Field(
        default=5.0, gt=0.0, le=60.0, description="wait for Nav2 to accept a goal"
    )
    cancel_timeout_s: float = Field(
        default=5.0, gt=0.0, le=60.0, description="wait for Nav2 to answer a cancel"
    )
    result_grace_s: float = Field(
        default=5.0, gt=0.0, le=60.0, description="wait for the result after a cancel (timeout, preemption)"
    )


class CameraSettings(StrictModel):
    """How colour images arrive and whether they are rectified."""

    color_transport: Literal["raw", "compressed"] = Field(
        default="raw",
        description="raw: sensor_msgs/Image on topics.color; compressed: CompressedImage on <color>/compressed",
    )
    rectified: bool = Field(
        default=False, description="images are rectified (image_rect): intrinsics from P, distortion ignored"
    )
    ignore_distortion: bool = Field(
        default=False,
        description="accept unrectified images with non-zero distortion (warned once): lifted points are off by the distortion",
    )


class SyncSettings(StrictModel):
    """Approximate time synchronisation of colour, depth, camera info and the camera pose."""

    slop_s: float = Field(
        default=0.05, gt=0.0, le=1.0, description="largest stamp difference of a matched set"
    )
    queue_size: int = Field(default=10, ge=1, le=1000, description="unmatched messages kept per stream")
    tf_wait_s: float = Field(
        default=0.5, ge=0.0, le=10.0, description="wall seconds a matched frame waits for TF at its stamp"
    )


class TfSettings(StrictModel):
    """The TF buffer's limits."""

    cache_s: float = Field(
        default=10.0, gt=0.0, le=600.0, description="dynamic transforms kept behind the newest"
    )
    extrapolation_s: float = Field(
        default=0.1,
        ge=0.0,
        le=5.0,
        description="a lookup this far outside the buffered stamps uses the end one",
    )
    max_frames: int = Field(default=1000, ge=2, le=100_000, description="most frames the tree holds")


class Ros2BridgeConfig(ServiceSettings):
    """The bridge service: everything above plus its rates."""

    ros: RosSettings = Field(default_factory=RosSettings)
    topics: TopicSettings = Field(default_factory=TopicSettings)
    frames: FrameSettings = Field(default_factory=FrameSettings)
    actions: ActionSettings = Field(default_factory=ActionSettings)
    camera: CameraSettings = Field(default_factory=CameraSettings)
    sync: SyncSettings = Field(default_factory=SyncSettings)
    tf: TfSettings = Field(default_factory=TfSettings)
    pose_source: Literal["tf", "odom"] = Field(
        default="tf",
        description="base pose from TF map <- base, or from Odometry composed with TF map <- odom",
    )
    truth: bool = Field(
        default=False,
        description="attach a simulator's instance ids and labels (robot double, Isaac Sim) to frames for the sim perception backends; a real robot has none",
    )
    frame_rate_hz: float = Field(
        default=30.0, gt=0.0, le=1000.0, description="how often matched frames go out"
    )
    pose_rate_hz: float = Field(
        default=10.0, gt=0.0, le=1000.0, description="base pose publications per second"
    )
    marker_scale_m: float = Field(
        default=0.25, gt=0.0, le=10.0, description="diameter of a graph-node sphere"
    )
    search_queue: int = Field(
        default=4, ge=1, le=100, description="searches from ROS waiting to run, at most"
    )
