"""``sage demo``: the main job, a multi-object search over Zenoh processes on the built-in simulator."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from .options import DeprecatedAlias


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--scene-seed", type=int, default=1, help="seed of the generated home (its layout and objects)"
    )
    parser.add_argument("--scene", help="use this scene directory instead of generating one")
    parser.add_argument(
        "--targets",
        nargs="*",
        help="what to search for: category names or phrases ('a television', 'something to sleep on'), "
        "each mapped to the categories it names, mapping printed (default: picked from the scene)",
    )
    parser.add_argument("--queries", type=int, default=3, help="how many targets to pick")
    parser.add_argument(
        "--time-limit-s", type=float, default=300.0, help="time limit per query, in sim seconds"
    )
    parser.add_argument(
        "--episode-seed",
        type=int,
        default=0,
        help="seed of the robot's start pose and of the sensor noise (the home is --scene-seed's)",
    )
    parser.add_argument(
        "--seed", dest="episode_seed", action=DeprecatedAlias, replacement="--episode-seed", type=int
    )
    parser.add_argument(
        "--time-scale",
        type=float,
        default=2.0,
        help="sim seconds per wall second (2: the demo takes about 4 minutes); every service's rate "
        "scales with it",
    )
    parser.add_argument(
        "--via",
        choices=("sim", "ros2"),
        default="sim",
        help="sim: the simulator service; ros2: the ROS 2 robot double and the bridge in its place, every "
        "sensor message and Nav2 goal in ROS 2 wire formats (docs/robot.md)",
    )
    parser.add_argument("--out", help="output folder (default: runs/demo-TIME)")


def run(args: argparse.Namespace) -> int:
    from sage.demo import run_demo

    out = Path(args.out) if args.out else Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
    run_demo(
        out,
        scene_seed=args.scene_seed,
        scene_dir=Path(args.scene) if args.scene else None,
        targets=args.targets or None,
        num_queries=args.queries,
        time_limit_s=args.time_limit_s,
        seed=args.episode_seed,
        time_scale=args.time_scale,
        via=args.via,
    )
    return 0
