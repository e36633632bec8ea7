"""A fleet memory over real Zenoh: each robot's keys, health and liveliness declared, answers in each
robot's frame, one admin."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from sage.common.errors import ErrorCode, RpcError
from sage.common.geometry.frames import planar_transform
from sage.common.schemas import (
    CameraIntrinsics,
    Empty,
    Header,
    MemoryQuery,
    MemoryReply,
    MemoryStats,
    Pose,
    RGBDFrame,
    ServiceHealth,
    SimTruthMsg,
)
from sage.common.transport import Transport
from sage.scenes.generator import generate_scene
from sage.services.memory.adapter import MemoryService, MemoryServiceConfig
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

pytestmark = pytest.mark.slow

ROBOT1_IN_COMMON = (1.0, 2.0, 90.0)


def _frames(sim: SimCore, robot: str, count: int) -> list[RGBDFrame]:
    """A turn in place, as ``robot`` would publish it (its map is the sim's world frame)."""
    frames = []
    for k in range(count):
        sim.spin(2 * math.pi / count)
        for _ in range(20):
            sim.step(0.1)
        obs = sim.render_rgbd()
        frames.append(
            RGBDFrame(
                header=Header(robot_id=robot, seq=k + 1, stamp_s=obs.stamp_s),
                intrinsics=CameraIntrinsics.from_K(sim.K, obs.rgb.shape[1], obs.rgb.shape[0]),
                camera_pose=Pose.from_matrix(obs.T_map_cam),
                rgb=obs.rgb,
                depth=obs.depth,
                truth=SimTruthMsg(
                    instance_ids=obs.instance_ids, categories=obs.categories, room_type=obs.room_type
                ),
            )
        )
    return frames


def _wait_keyframes(transport: Transport, at_least: int) -> MemoryStats:
    deadline = time.monotonic() + 30
    stats = transport.call("memory/stats", Empty(), MemoryStats)
    while stats.keyframes_integrated < at_least and time.monotonic() < deadline:
        time.sleep(0.3)
        stats = transport.call("memory/stats", Empty(), MemoryStats)
    return stats


def test_a_fleet_memory_serves_each_robot_in_its_frame(
    endpoint: str, service_runner: Callable[..., Any]
) -> None:
    config = MemoryServiceConfig.model_validate(
        {
            "robot_id": "robot0",
            "instance": "fleet-test",
            "metrics_host": "127.0.0.1",
            "integrate_rate_hz": 20.0,
            "zenoh": {"listen": [endpoint]},
            "fleet": {"robots": ["robot0", "robot1"], "map_from_robot": {"robot1": list(ROBOT1_IN_COMMON)}},
        }
    )
    service = MemoryService(config)
    with service_runner(service, endpoint) as robot0:
        robot1 = robot0.for_robot("robot1")
        tracker = robot1.presence()
        deadline = time.monotonic() + 10
        while not tracker.is_alive("memory") and time.monotonic() < deadline:
            time.sleep(0.1)
        assert tracker.is_alive("memory")  # robot1's coordinator sees the shared memory
        tracker.close()
        assert robot1.call("health/memory/fleet-test", Empty(), ServiceHealth).state == "active"  # sage ping

        sim = SimCore(generate_scene(3), SimConfig(), seed=0)
        publish0 = robot0.publisher("sensors/rgbd")
        for frame in _frames(sim, "robot0", 8):
            publish0(frame)
            time.sleep(0.15)
        stats = _wait_keyframes(robot1, 3)
        assert stats.keyframes_integrated >= 3

        prompt = sorted({o.category for o in sim.scene.objects})[0]
        in_common = robot0.call("memory/query", MemoryQuery(prompt=prompt, with_points=True), MemoryReply)
        for_robot1 = robot1.call("memory/query", MemoryQuery(prompt=prompt, with_points=True), MemoryReply)
        assert in_common.nodes and len(for_robot1.nodes) == len(in_common.nodes)
        T = np.linalg.inv(planar_transform(*ROBOT1_IN_COMMON))
        for a, b in zip(in_common.nodes, for_robot1.nodes, strict=True):
            np.testing.assert_allclose(b.position, (T @ (*a.position, 1.0))[:3], atol=1e-5)
            assert a.origins == b.origins == ["robot0"]
        assert in_common.points is not None and for_robot1.points is not None
        np.testing.assert_allclose(for_robot1.points, in_common.points @ T[:3, :3].T + T[:3, 3], atol=1e-4)

        with pytest.raises(RpcError) as refused:  # one admin: robot1 cannot clear the shared map
            robot1.call("memory/clear", Empty(), MemoryStats, timeout_s=1.0)
        assert refused.value.code in (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT)

        impostor = _frames(sim, "robot0", 1)[0]  # robot0's header on robot1's key
        robot1.publisher("sensors/rgbd")(impostor)
        labels = {
            "service": "memory",
            "instance": "fleet-test",
            "key": robot1.key("sensors/rgbd"),
            "reason": "invalid",
        }

        def rejected() -> float | None:
            return service.metrics.registry.get_sample_value("sage_messages_rejected_total", labels)

        deadline = time.monotonic() + 5
        while rejected() is None and time.monotonic() < deadline:
            time.sleep(0.1)
        assert rejected() == 1.0 and service.state == "active"
