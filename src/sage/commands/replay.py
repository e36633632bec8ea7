"""``sage replay BAG``: publish a ROS 2 bag (MCAP, or a rosbag2 folder of one) onto Zenoh as the robot would.

Messages go out on their recorded topics at the pace of their log times (``--rate`` times faster);
every payload is decoded first, so a corrupt one is skipped and counted rather than sent on.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .options import add_zenoh_arguments, client_session
from .ros2_options import add_ros2_arguments, ros2_node


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="an .mcap file or a rosbag2 folder holding one")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed, times the recorded pace")
    parser.add_argument("--loop", action="store_true", help="start over at the end, until Ctrl-C")
    parser.add_argument(
        "--topic", action="append", metavar="NAME", help="replay only this topic, repeatable (default: all)"
    )
    parser.add_argument("--json", action="store_true", help="print the counts as one JSON object")
    add_ros2_arguments(parser)
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.transport import open_session
    from sage.ros2.bags import mcap_files, replay_bag

    if not args.rate > 0:
        raise ValueError(f"--rate must be positive, got {args.rate}")
    bag = Path(args.bag)
    mcap_files(bag)  # a missing bag is an error before any session opens
    session = open_session(client_session(args))
    node = ros2_node(args, session, "sage_replay")
    try:
        stats = replay_bag(bag, node, args.rate, args.loop, set(args.topic) if args.topic else None)
    finally:
        node.close()
        session.close()
    if args.json:
        print(
            json.dumps(
                {
                    "bag": args.bag,
                    "published": dict(stats.published),
                    "skipped": dict(stats.skipped),
                    "duration_s": round(stats.duration_s, 3),
                }
            )
        )
    else:
        total = sum(stats.published.values())
        print(f"{args.bag}: {total} messages on {len(stats.published)} topics in {stats.duration_s:.1f} s")
        for topic, count in sorted(stats.skipped.items()):
            print(f"  {topic}: {count} skipped (unknown type or undecodable)")
    return 0
