"""How a process joins a ROS 2 graph over Zenoh: the settings the bridge and the robot double share."""

from __future__ import annotations

from pydantic import Field

from sage.common.config import StrictModel
from sage.common.ros2.keys import ConventionName, KeyConvention, convention

NODE_NAME = r"^[A-Za-z_][A-Za-z0-9_]*$"
"""A plain ROS node name (no namespace in it: that is ``namespace``)."""


class Ros2Link(StrictModel):
    """The key convention, the domain and the namespace of a ROS 2 graph, and this process's node name."""

    convention: ConventionName = Field(
        default="rmw_zenoh",
        description="rmw_zenoh (ROS 2 on Zenoh itself) or ros2dds (zenoh-bridge-ros2dds in front of DDS)",
    )
    domain_id: int = Field(default=0, ge=0, le=232, description="ROS_DOMAIN_ID of the robot")
    namespace: str = Field(
        default="",
        pattern=r"^(/?[A-Za-z_][A-Za-z0-9_]*)*$",
        description="namespace relative names resolve in, e.g. /robot1",
    )
    node_name: str = Field(default="sage", pattern=NODE_NAME, description="this process's ROS node name")

    def keys(self) -> KeyConvention:
        """The key convention these settings name."""
        return convention(self.convention, self.domain_id, self.namespace)
