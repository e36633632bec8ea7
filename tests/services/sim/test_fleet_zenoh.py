"""One simulator process serves two robots over real Zenoh: each robot's streams on its own keys, a goto
on robot1 moves robot1 alone."""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import pytest
import scene_helpers

from sage.common.config import ZenohConfig, env_prefix
from sage.common.scene import save_scene
from sage.common.schemas import Empty, NavGoal, NavResult, PoseStamped, RGBDFrame, ServiceHealth
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.launcher import fleet_env, run_args, start_router

pytestmark = [pytest.mark.slow, pytest.mark.timeout(180)]

STARTS = {"robot0": (1.0, 1.0, 0.0), "robot1": (1.0, 3.0, 0.0)}


def test_one_sim_process_serves_two_robots(tmp_path: Path) -> None:
    save_scene(scene_helpers.room_scene(6.0, 4.0), tmp_path / "scene")
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    sim = env_prefix("sim")
    settings = {
        sim + "SCENE_DIR": str(tmp_path / "scene"),
        sim + "TIME_SCALE": "4.0",
        sim + "PACING__FOLLOW": "[]",
        sim + "FLEET__START_POSES": json.dumps(STARTS),
        sim + "INSTANCE": "fleet-sim",
    }
    group = start_router(router, "robot0", tmp_path / "logs")
    try:
        group.start(
            "sim", run_args("sim", None), fleet_env("sim", router, list(STARTS), settings), tmp_path / "logs"
        )
        session = open_session(ZenohConfig(mode="client", connect=[router]))
        try:
            robots = {robot: Transport(session, robot) for robot in STARTS}
            poses = {robot: t.latest("state/pose", PoseStamped) for robot, t in robots.items()}
            frames = {robot: t.latest("sensors/rgbd", RGBDFrame) for robot, t in robots.items()}
            first = {}
            for robot in STARTS:
                pose = poses[robot].take(timeout_s=90.0)
                frame = frames[robot].take(timeout_s=30.0)
                assert pose is not None and frame is not None, (robot, group.failed())
                assert pose.header.robot_id == frame.header.robot_id == robot
                assert pose.pose.position[:2] == pytest.approx(STARTS[robot][:2], abs=1e-6)
                first[robot] = pose.header.stamp_s
                health = robots[robot].call("health/sim/fleet-sim", Empty(), ServiceHealth, timeout_s=5.0)
                assert health.detail["robots"] == list(STARTS)  # the one process answers for each robot

            reply = robots["robot1"].call("nav/goto", NavGoal(x=4.0, y=3.0), NavResult, timeout_s=90.0)
            assert reply.state == "succeeded", reply
            assert math.dist(reply.final_pose.position[:2], (4.0, 3.0)) < 0.2
            time.sleep(0.5)  # a pose or two after the goal
            robot0 = poses["robot0"].take(timeout_s=5.0)
            assert robot0 is not None
            assert robot0.pose.position[:2] == pytest.approx(STARTS["robot0"][:2], abs=1e-6)
            assert robot0.header.stamp_s > first["robot0"] + 1.0  # robot0 stood still while the clock ran
            for transport in robots.values():
                transport.close()
        finally:
            session.close()
        assert not group.failed(), group.failed()
    finally:
        group.stop()
