"""The memory service over real Zenoh: frames in, queries and administration answered, bad requests refused."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgpack
import pytest

from sage.common import codec
from sage.common.errors import ErrorCode, RpcError
from sage.common.schemas import (
    Ack,
    CameraIntrinsics,
    Empty,
    ErrorReply,
    Header,
    MemoryQuery,
    MemoryReply,
    MemorySnapshot,
    MemoryStats,
    Pose,
    RGBDFrame,
    SimTruthMsg,
)
from sage.common.transport import Transport
from sage.scenes.generator import generate_scene
from sage.services.memory.adapter import MemoryService, MemoryServiceConfig
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

pytestmark = pytest.mark.slow


@pytest.fixture
def memory(
    tmp_path: Path, endpoint: str, service_runner: Callable[..., Any]
) -> Iterator[tuple[MemoryService, Transport]]:
    config = MemoryServiceConfig.model_validate(
        {
            "instance": "mem-test",
            "metrics_host": "127.0.0.1",
            "integrate_rate_hz": 20.0,
            "zenoh": {"listen": [endpoint]},
            "snapshot": {"directory": str(tmp_path / "snaps")},
        }
    )
    service = MemoryService(config)
    with service_runner(service, endpoint) as transport:
        yield service, transport


def _tour(transport: Transport) -> SimCore:
    """Publish frames of a full turn in place from the start pose of a generated home."""
    sim = SimCore(generate_scene(3), SimConfig(), seed=0)
    publish = transport.publisher("sensors/rgbd")
    K = sim.K
    for k in range(12):
        sim.spin(2 * math.pi / 12)
        for _ in range(20):
            sim.step(0.1)
        obs = sim.render_rgbd()
        publish(
            RGBDFrame(
                header=Header(seq=k + 1, stamp_s=obs.stamp_s),
                intrinsics=CameraIntrinsics.from_K(K, obs.rgb.shape[1], obs.rgb.shape[0]),
                camera_pose=Pose.from_matrix(obs.T_map_cam),
                rgb=obs.rgb,
                depth=obs.depth,
                truth=SimTruthMsg(
                    instance_ids=obs.instance_ids, categories=obs.categories, room_type=obs.room_type
                ),
            )
        )
        time.sleep(0.15)
    return sim


def test_integrates_frames_and_answers_queries(memory: tuple[MemoryService, Transport]) -> None:
    _, transport = memory
    sim = _tour(transport)
    deadline = time.monotonic() + 30
    stats = transport.call("memory/stats", Empty(), MemoryStats)
    while stats.keyframes_integrated < 3 and time.monotonic() < deadline:
        time.sleep(0.5)
        stats = transport.call("memory/stats", Empty(), MemoryStats)
    assert stats.keyframes_integrated >= 3 and stats.blocks_used > 0 and stats.regions > 0
    seen = sorted({o.category for o in sim.scene.objects})
    reply = transport.call(
        "memory/query", MemoryQuery(prompt=seen[0], top_k=5, with_points=True), MemoryReply
    )
    assert all(0.0 <= n.score <= 1.0 and n.source == "memory" for n in reply.nodes)
    if reply.nodes:
        assert reply.points is not None and reply.points.shape[1] == 3

    saved = transport.call("memory/save", MemorySnapshot(), Ack)
    assert saved.ok and "saved" in saved.message
    before = transport.call("memory/query", MemoryQuery(prompt=seen[0]), MemoryReply)
    assert transport.call("memory/clear", Empty(), Ack).ok
    assert transport.call("memory/stats", Empty(), MemoryStats).blocks_used == 0
    assert transport.call("memory/load", MemorySnapshot(), Ack).ok
    after = transport.call("memory/query", MemoryQuery(prompt=seen[0]), MemoryReply)
    assert [n.position for n in after.nodes] == [n.position for n in before.nodes]


def test_bad_requests_are_refused_and_the_service_goes_on(memory: tuple[MemoryService, Transport]) -> None:
    service, transport = memory
    payload = msgpack.packb({"s": "sage.MemoryQuery", "v": 1, "b": {"prompt": "bed", "top_k": 0}})
    replies = list(transport.session.get(transport.key("memory/query"), payload=payload, timeout=10))
    error = codec.decode(replies[0].err.payload.to_bytes(), ErrorReply)
    assert error.code == ErrorCode.INVALID and "top_k" in error.message
    with pytest.raises(RpcError) as info:
        transport.call("memory/load", MemorySnapshot(name="nonexistent"), Ack)
    assert info.value.code == ErrorCode.NOT_FOUND and "nonexistent" in info.value.message
    assert transport.call("memory/stats", Empty(), MemoryStats).device == "CPU:0"
    assert service.state == "active"
