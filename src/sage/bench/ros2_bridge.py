"""The ROS 2 bridge's cost per RGB-D frame: CDR decoding, conversion, synchronisation and the TF lookup.

Messages are what the robot double sends (``sage.ros2.messages``: rgb8 colour, 16UC1 or 32FC1 depth,
CameraInfo, ``/tf`` at every frame), serialised to CDR once. Each timed frame is what the bridge does
for it: decode the three payloads (rosbags, as the subscriber callbacks do), queue them, and build the
``RGBDFrame`` (:meth:`BridgeCore.frames`: colour and depth conversion, intrinsics, the TF lookup at the
image stamp, the message's own validation). Zenoh's transfer is not included: ``sage bench transport``
measures it for the same frame size.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np

from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.ros2.types import deserialize, serialize, time_from_s
from sage.ros2 import messages
from sage.ros2.config import DoubleFrames
from sage.services.ros2_bridge.config import Ros2BridgeConfig
from sage.services.ros2_bridge.core import BridgeCore

OPTICAL_IN_BASE = np.array(
    [[0.0, 0.0, 1.0, 0.1], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 0.9], [0, 0, 0, 1.0]]
)
"""A camera 0.1 m ahead of the base and 0.9 m up, looking along base +x (REP 103 optical axes)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``sage bench ros2-bridge``."""
    parser.add_argument("--width", type=int, default=640, help="image width (px)")
    parser.add_argument("--height", type=int, default=480, help="image height (px)")
    parser.add_argument("--frames", type=int, default=200, help="frames to time")
    parser.add_argument(
        "--depth-encoding", choices=["16UC1", "32FC1"], default="16UC1", help="depth encoding"
    )


def _percentiles(samples_s: list[float]) -> dict[str, float]:
    a = np.array(samples_s) * 1e3
    return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)), "n": int(a.size)}


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Time ``args.frames`` frames through the bridge core and return the figures."""
    w, h = args.width, args.height
    frames = DoubleFrames()
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 8.0, (h, w)).astype(np.float32)
    K = pinhole_from_hfov(w, h, 79.0)
    rejected: list[str] = []
    core = BridgeCore(Ros2BridgeConfig(instance="bench"), lambda *r: rejected.append(r[2]), lambda *_: None)
    core.add_tf(messages.static_tf(0.0, OPTICAL_IN_BASE, frames), True)
    payloads = {
        "color": (
            "sensor_msgs/msg/Image",
            serialize(messages.color_image(0.0, frames.camera, rgb), "sensor_msgs/msg/Image"),
        ),
        "depth": (
            "sensor_msgs/msg/Image",
            serialize(
                messages.depth_image(0.0, frames.camera, depth, args.depth_encoding), "sensor_msgs/msg/Image"
            ),
        ),
        "camera_info": (
            "sensor_msgs/msg/CameraInfo",
            serialize(messages.camera_info(0.0, frames.camera, K, w, h), "sensor_msgs/msg/CameraInfo"),
        ),
    }
    decode: list[float] = []
    convert: list[float] = []
    for i in range(args.frames):
        stamp = 1.0 + 0.1 * i
        core.add_tf(messages.dynamic_tf(stamp, (0.01 * i, 0.0, 0.001 * i), frames), False)
        t0 = time.perf_counter()
        decoded = {stream: deserialize(data, typename) for stream, (typename, data) in payloads.items()}
        t1 = time.perf_counter()
        for stream, msg in decoded.items():
            msg.header.stamp = time_from_s(stamp)  # the payloads were serialised once, at stamp 0
            core.add_image(stream, msg)
        out = core.frames()
        t2 = time.perf_counter()
        if len(out) != 1:
            raise RuntimeError(f"frame {i}: the bridge produced {len(out)} frames ({'; '.join(rejected)})")
        decode.append(t1 - t0)
        convert.append(t2 - t1)
    total = [a + b for a, b in zip(decode, convert, strict=True)]
    return {
        "benchmark": "ros2-bridge",
        "image": f"{w}x{h} rgb8 + {args.depth_encoding}",
        "payload_bytes": sum(len(data) for _, data in payloads.values()),
        "cdr_decode": _percentiles(decode),
        "convert_sync_tf": _percentiles(convert),
        "per_frame": _percentiles(total),
        "frames_per_s_at_p50": 1e3 / _percentiles(total)["p50_ms"],
        "load_average_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        },
    }
