"""The ROS 2 flags of the commands that talk to a ROS 2 robot over Zenoh (``sage record``, ``sage replay``)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import zenoh

    from sage.common.ros2.node import Ros2Node


def add_ros2_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("ROS 2")
    group.add_argument(
        "--convention",
        choices=("rmw_zenoh", "ros2dds"),
        default="rmw_zenoh",
        help="key convention: rmw_zenoh (ROS 2 on Zenoh) or ros2dds (zenoh-bridge-ros2dds)",
    )
    group.add_argument("--domain-id", type=int, default=0, help="ROS_DOMAIN_ID (0 to 232)")
    group.add_argument("--namespace", default="", help="ROS namespace of the robot's topics, e.g. /robot1")


def ros2_node(args: argparse.Namespace, session: zenoh.Session, name: str) -> Ros2Node:
    """A ROS 2 node on ``session`` with the convention, domain and namespace of the command line."""
    from sage.common.ros2.keys import convention
    from sage.common.ros2.node import Ros2Node

    if not 0 <= args.domain_id <= 232:
        raise ValueError(f"--domain-id must lie in 0..232, got {args.domain_id}")
    return Ros2Node(session, convention(args.convention, args.domain_id, args.namespace), name)
