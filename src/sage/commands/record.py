"""``sage record OUT``: record the robot's ROS 2 streams from Zenoh into a rosbag2 folder (MCAP, CDR).

By default the topics of the robot as the bridge reads them (the robot double's names, docs/robot.md);
``--topic NAME=TYPE`` replaces that list. Runs until Ctrl-C or ``--duration-s``, then closes the bag
and prints what it wrote (``--json``: one object).
"""

from __future__ import annotations

import argparse
import json
import threading
from pathlib import Path

from .options import add_zenoh_arguments, client_session
from .ros2_options import add_ros2_arguments, ros2_node


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", help="rosbag2 folder to create (must not exist)")
    parser.add_argument(
        "--topic",
        action="append",
        metavar="NAME=TYPE",
        help="record this topic, e.g. /scan=sensor_msgs/msg/LaserScan, repeatable (default: the robot's "
        "camera, TF, map, odometry, clock and, from the double, instance segmentation)",
    )
    parser.add_argument(
        "--duration-s", type=float, default=None, help="stop after this many seconds (default: until Ctrl-C)"
    )
    parser.add_argument("--json", action="store_true", help="print the counts as one JSON object")
    add_ros2_arguments(parser)
    add_zenoh_arguments(parser)


def parse_topics(items: list[str] | None) -> dict[str, str]:
    """``NAME=TYPE`` items as a dict; the robot's topics when there are none."""
    from sage.ros2.config import robot_topics

    if not items:
        return robot_topics()
    topics = {}
    for item in items:
        name, sep, typename = item.partition("=")
        if not sep or not name or not typename:
            raise ValueError(f"--topic {item!r} must look like /name=pkg/msg/Type")
        topics[name] = typename
    return topics


def run(args: argparse.Namespace) -> int:
    from sage.common.transport import open_session
    from sage.ros2.bags import BagRecorder

    topics = parse_topics(args.topic)
    if args.duration_s is not None and args.duration_s <= 0:
        raise ValueError(f"--duration-s must be positive, got {args.duration_s}")
    session = open_session(client_session(args))
    node = ros2_node(args, session, "sage_record")
    recorder = BagRecorder(Path(args.out), node, topics)
    try:
        threading.Event().wait(args.duration_s)
    except KeyboardInterrupt:
        pass
    finally:
        node.close()
        recorder.close()
        session.close()
    stats = recorder.stats
    if args.json:
        print(json.dumps({"bag": args.out, "written": dict(stats.written), "rejected": dict(stats.rejected)}))
    else:
        total = sum(stats.written.values())
        print(f"{args.out}: {total} messages on {len(stats.written)} topics")
        for topic in sorted(topics):
            print(
                f"  {topic}: {stats.written[topic]}"
                + (f" ({stats.rejected[topic]} refused)" if stats.rejected[topic] else "")
            )
    return 0
