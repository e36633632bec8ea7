"""One 640x480 RGB-D frame between two processes: SAGE codec + transport against a raw Zenoh put.

The receiver runs in a child process. Latency is one-way, from the sender's ``time.monotonic()``
(system-wide on Linux) to the receiver's after decoding and validating the frame; frames per second
come from a burst sent back to back. The raw baseline puts the same number of bytes with no codec,
measured in the same run, with shared memory on and off.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import struct
import subprocess
import sys
import textwrap
import time
from typing import Any

import numpy as np

from sage.common import codec
from sage.common import schemas as s
from sage.common.config import ZenohConfig
from sage.common.transport import free_tcp_port, open_session

RECEIVER = textwrap.dedent(
    """
    import json, struct, sys, time, threading
    from sage.common import codec, schemas as s
    from sage.common.config import ZenohConfig
    from sage.common.transport import free_tcp_port, open_session
    endpoint, mode, shm, total = sys.argv[1], sys.argv[2], sys.argv[3] == "1", int(sys.argv[4])
    session = open_session(ZenohConfig(connect=[endpoint], shared_memory=shm))
    lat, times, done = [], [], threading.Event()
    def on_sample(sample):
        data = sample.payload.to_bytes()
        if mode == "sage":
            frame = codec.decode(data, s.RGBDFrame)
            sent, seq = frame.header.stamp_s, frame.header.seq
        else:
            sent, seq = struct.unpack_from("<dq", data)
        now = time.monotonic()
        lat.append(now - sent); times.append(now)
        if len(lat) >= total:
            done.set()
    sub = session.declare_subscriber("bench/frames", on_sample)
    print("ready", flush=True)
    done.wait(120)
    print(json.dumps({"latency_s": lat, "times": times}), flush=True)
    session.close()
    """
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--frames", type=int, default=200, help="frames per latency run")
    parser.add_argument("--burst", type=int, default=300, help="frames per throughput burst")
    parser.add_argument("--rate-hz", type=float, default=30.0, help="send rate of the latency run")


def _frame(seq: int) -> s.RGBDFrame:
    rng = np.random.default_rng(seq)
    return s.RGBDFrame(
        header=s.Header(seq=seq, stamp_s=time.monotonic()),
        intrinsics=s.CameraIntrinsics.from_hfov(640, 480, 79.0),
        camera_pose=s.Pose(),
        rgb=rng.integers(0, 255, (480, 640, 3), dtype=np.uint8),
        depth=rng.uniform(0.2, 8.0, (480, 640)).astype(np.float32),
    )


def _run_case(mode: str, shm: bool, frames: int, burst: int, rate_hz: float, port: int) -> dict[str, float]:
    endpoint = f"tcp/127.0.0.1:{port}"
    session = open_session(ZenohConfig(listen=[endpoint], shared_memory=shm))
    template = _frame(0)
    payload_size = len(codec.encode(template))
    raw_body = bytearray(payload_size)
    pub = session.declare_publisher("bench/frames")

    def send(seq: int) -> None:
        if mode == "sage":
            template.header.seq = seq
            template.header.stamp_s = time.monotonic()
            pub.put(codec.encode(template))
        else:
            struct.pack_into("<dq", raw_body, 0, time.monotonic(), seq)
            pub.put(bytes(raw_body))

    results: dict[str, float] = {"payload_bytes": float(payload_size)}
    for phase, count in (("latency", frames), ("burst", burst)):
        child = subprocess.Popen(
            [sys.executable, "-c", RECEIVER, endpoint, mode, "1" if shm else "0", str(count)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert child.stdout is not None
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("benchmark receiver did not start")
        time.sleep(1.0)
        for seq in range(count):
            send(seq)
            if phase == "latency":
                time.sleep(1.0 / rate_hz)
        out = json.loads(child.stdout.readline())
        child.wait(30)
        lat = sorted(out["latency_s"])
        if phase == "latency":
            results["received"] = float(len(lat))
            results["p50_ms"] = 1000 * statistics.median(lat)
            results["p99_ms"] = 1000 * lat[min(len(lat) - 1, int(0.99 * len(lat)))]
        else:
            span = out["times"][-1] - out["times"][0]
            results["fps"] = (len(out["times"]) - 1) / span if span > 0 else float("nan")
    session.close()
    return results


def run(args: argparse.Namespace) -> dict[str, Any]:
    out: dict[str, Any] = {
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "frame": "640x480 uint8 RGB + float32 depth",
    }
    for shm in (True, False):
        label = "shm_on" if shm else "shm_off"
        sage = _run_case("sage", shm, args.frames, args.burst, args.rate_hz, free_tcp_port())
        raw = _run_case("raw", shm, args.frames, args.burst, args.rate_hz, free_tcp_port())
        out[label] = {
            "sage": sage,
            "raw": raw,
            "fps_ratio_sage_over_raw": sage["fps"] / raw["fps"],
            "p50_ratio_sage_over_raw": sage["p50_ms"] / raw["p50_ms"],
        }
    return out
