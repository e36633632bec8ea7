"""A short run of the demo home through the robot double, recorded as a ROS 2 bag and replayed into a
fresh stack (bridge + memory), finds the bed in the memory within 1 m of where it stands.

Every part is its own process over a real Zenoh router (`sage run robot-double`, `sage record`, `sage
replay`, `sage run ros2-bridge`, `sage run memory`, `sage memory query`); the bag is read back with the
``mcap`` package's ROS 2 decoder. A few frames of one view at the bed keep it to tens of seconds.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from sage.common.config import ZenohConfig
from sage.common.scene import Scene, save_scene
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.launcher import ProcessGroup, start_stack
from sage.scenes.generator import generate_scene
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

pytestmark = pytest.mark.slow

RECORD_S = 4.0


def view_of(scene: Scene, category: str) -> tuple[tuple[float, float, float], tuple[float, float]]:
    """A collision-free base pose 1.5 to 2.5 m from the object that sees most of it, and its position."""
    target = next(o for o in scene.objects if o.category == category)
    core = SimCore(scene, SimConfig(), seed=0)
    cx, cy = target.pose.x_m, target.pose.y_m
    best: tuple[int, tuple[float, float, float]] = (0, (0.0, 0.0, 0.0))
    for radius in (1.5, 2.0, 2.5):
        for angle in np.linspace(-math.pi, math.pi, 16, endpoint=False):
            x, y = cx + radius * math.cos(angle), cy + radius * math.sin(angle)
            if core.ground_truth.collides(x, y):
                continue
            pose = (x, y, math.atan2(cy - y, cx - x))
            seen = core.visible_pixels([target.id], pose).get(target.id, 0)
            if seen > best[0]:
                best = (seen, pose)
    assert best[0] > 2000, f"no view of the {category}"
    return best[1], (cx, cy)


def sage(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "sage", *args], capture_output=True, text=True, timeout=timeout_s, check=False
    )


def wait_alive(router: str, services: list[str], group: ProcessGroup, timeout_s: float = 90.0) -> None:
    session = open_session(ZenohConfig(mode="client", connect=[router]))
    tracker = Transport(session, "robot0").presence()
    try:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            assert not group.failed(), group.failed()
            if {p.service for p in tracker.alive()} >= set(services):
                return
            time.sleep(0.2)
        raise AssertionError(f"{services} not alive after {timeout_s} s")
    finally:
        tracker.close()
        session.close()


@pytest.mark.timeout(300)
def test_record_replay_and_find_the_bed_in_the_memory(tmp_path: Path) -> None:
    scene = generate_scene(1)
    save_scene(scene, tmp_path / "scene")
    pose, bed_xy = view_of(scene, "bed")

    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    double_env = {
        "SAGE_ROBOT_DOUBLE__SCENE_DIR": str(tmp_path / "scene"),
        "SAGE_ROBOT_DOUBLE__SIM__START_POSE": json.dumps(list(pose)),
        "SAGE_ROBOT_DOUBLE__PACING__FOLLOW": "[]",
    }
    group = start_stack(["robot-double"], router, log_dir=tmp_path / "record-logs", extra_env=double_env)
    try:
        wait_alive(router, ["robot-double"], group)
        recorded = sage(
            "record", str(tmp_path / "bag"), "--duration-s", str(RECORD_S), "--json", "--connect", router
        )
    finally:
        group.stop()
    assert recorded.returncode == 0, recorded.stderr
    written = json.loads(recorded.stdout)["written"]
    assert written["/camera/color/image_raw"] >= 10 and written["/camera/instance_segmentation/labels"] >= 10

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    (bag_file,) = (tmp_path / "bag").glob("*.mcap")
    with bag_file.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        schemas = {
            c.topic: reader.get_summary().schemas[c.schema_id].name
            for c in reader.get_summary().channels.values()
        }  # type: ignore[union-attr]
        first_depth = next(
            m
            for _, c, _, m in reader.iter_decoded_messages(
                topics=["/camera/aligned_depth_to_color/image_raw"]
            )
        )
    assert schemas["/camera/color/image_raw"] == "sensor_msgs/msg/Image"
    assert schemas["/tf"] == "tf2_msgs/msg/TFMessage" and schemas["/map"] == "nav_msgs/msg/OccupancyGrid"
    assert first_depth.encoding == "16UC1" and first_depth.header.frame_id == "camera_color_optical_frame"

    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    stack_env = {"SAGE_ROS2_BRIDGE__TRUTH": "true"}
    group = start_stack(
        ["ros2-bridge", "memory"], router, log_dir=tmp_path / "replay-logs", extra_env=stack_env
    )
    try:
        wait_alive(router, ["ros2-bridge", "memory"], group)
        replayed = sage("replay", str(tmp_path / "bag"), "--json", "--connect", router)
        assert replayed.returncode == 0, replayed.stderr
        assert json.loads(replayed.stdout)["published"] == written
        answer = None
        for _ in range(20):  # the memory integrates keyframes at its own rate
            answer = sage("memory", "query", "bed", "--json", "--connect", router)
            if answer.returncode == 0:
                break
            time.sleep(1.0)
    finally:
        group.stop()
    assert answer is not None and answer.returncode == 0, (
        answer.stdout if answer else "",
        answer.stderr if answer else "",
    )
    nodes = json.loads(answer.stdout)["nodes"]
    best = nodes[0]["position"]
    distance = math.hypot(best[0] - bed_xy[0], best[1] - bed_xy[1])
    assert distance <= 1.0, (distance, nodes[:3], bed_xy)
