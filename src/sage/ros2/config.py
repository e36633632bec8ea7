"""Configuration of the ROS 2 robot double: which scene, how fast, and how it looks on the ROS graph.

The simulator part reuses the simulator service's own models (:class:`SimConfig`, :class:`PacingConfig`)
and its field names, so a sim config carries over. The ROS part defaults to what the bridge expects
(``services/ros2_bridge``, docs/robot.md): REP-105 frames, RealSense-style camera topics, Nav2's action
names.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, StringConstraints, model_validator

from sage.common.config import StrictModel
from sage.common.ros2.link import NODE_NAME, Ros2Link
from sage.services.sim.paced import SimRunSettings

RosName = Annotated[str, StringConstraints(pattern=r"^/?[A-Za-z_][A-Za-z0-9_/]*$", max_length=200)]
FrameId = Annotated[str, StringConstraints(pattern=r"^[A-Za-z_][A-Za-z0-9_/]*$", max_length=100)]


class DoubleLink(Ros2Link):
    """How ROS 2 travels over Zenoh, and the double's node name."""

    node_name: str = Field(default="sage_robot_double", pattern=NODE_NAME, description="ROS node name")


class DoubleTopics(StrictModel):
    """Topic and action names (relative names resolve against the namespace)."""

    color: RosName = "/camera/color/image_raw"
    color_info: RosName = "/camera/color/camera_info"
    depth: RosName = "/camera/aligned_depth_to_color/image_raw"
    tf: RosName = "/tf"
    tf_static: RosName = "/tf_static"
    map: RosName = "/map"
    odom: RosName = "/odom"
    clock: RosName = "/clock"
    instance_ids: RosName = "/camera/instance_segmentation/image_raw"
    instance_labels: RosName = "/camera/instance_segmentation/labels"
    navigate_to_pose: RosName = "navigate_to_pose"
    spin: RosName = "spin"


TOPIC_TYPES = {
    "color": "sensor_msgs/msg/Image",
    "color_info": "sensor_msgs/msg/CameraInfo",
    "depth": "sensor_msgs/msg/Image",
    "tf": "tf2_msgs/msg/TFMessage",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "map": "nav_msgs/msg/OccupancyGrid",
    "odom": "nav_msgs/msg/Odometry",
    "clock": "rosgraph_msgs/msg/Clock",
    "instance_ids": "sensor_msgs/msg/Image",
    "instance_labels": "std_msgs/msg/String",
}
"""Every topic the double publishes (by its field in :class:`DoubleTopics`) and its ROS 2 type: also
what ``sage record`` records by default."""

TRUTH_TOPICS = ("instance_ids", "instance_labels")
"""The simulator's ground truth, which a real robot does not send."""


def robot_topics(topics: DoubleTopics | None = None) -> dict[str, str]:
    """Topic name to ROS 2 type of every stream of the robot (the double's names by default)."""
    names = (topics or DoubleTopics()).model_dump()
    return {names[field]: typename for field, typename in TOPIC_TYPES.items()}


class DoubleFrames(StrictModel):
    """REP-105 frame names and the camera's optical frame (x right, y down, z forward)."""

    map: FrameId = "map"
    odom: FrameId = "odom"
    base: FrameId = "base_link"
    camera: FrameId = "camera_color_optical_frame"


class RobotDoubleConfig(SimRunSettings):
    """The robot double: the simulator's settings (those of ``sage run sim``), and its ROS 2 face."""

    pose_rate_hz: float = Field(
        default=20.0, gt=0.0, le=1000.0, description="/tf and /odom publications per sim second"
    )
    tf_static_period_s: float = Field(
        default=2.0,
        gt=0.0,
        le=60.0,
        description="/tf_static is sent again this often (sim s), for late joiners",
    )
    depth_encoding: Literal["16UC1", "32FC1"] = Field(
        default="16UC1", description="16UC1 (uint16 millimetres, like a RealSense) or 32FC1 (float metres)"
    )
    publish_truth: bool = Field(
        default=True,
        description="publish the instance-segmentation image and labels the sim perception models need",
    )
    feedback_rate_hz: float = Field(
        default=5.0, gt=0.0, le=100.0, description="action feedback per wall second while a goal runs"
    )
    nav_poll_s: float = Field(
        default=0.02, gt=0.0, le=1.0, description="how often a running goal checks its sim action"
    )
    ros: DoubleLink = Field(default_factory=DoubleLink)
    topics: DoubleTopics = Field(default_factory=DoubleTopics)
    frames: DoubleFrames = Field(default_factory=DoubleFrames)

    @model_validator(mode="after")
    def _timestamped(self) -> RobotDoubleConfig:
        """Action servers publish their status transient-local: a Zenoh advanced publisher, which needs
        timestamps, so the double's session always has them."""
        if not self.zenoh.timestamping:
            self.zenoh.timestamping = True
        return self
