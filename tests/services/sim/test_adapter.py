"""The simulator service over real Zenoh: sensors are published, navigation requests are answered."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgpack
import pytest

from sage.common import codec
from sage.common.config import ZenohConfig
from sage.common.errors import ErrorCode, RpcError
from sage.common.scene import save_scene
from sage.common.schemas import (
    Ack,
    ErrorReply,
    Header,
    NavGoal,
    NavResult,
    NavSpin,
    OccupancyGrid,
    Pose,
    PoseStamped,
    RGBDFrame,
    Similarity,
)
from sage.common.transport import Transport
from sage.scenes.generator import generate_scene
from sage.services.sim.adapter import SimService, SimServiceConfig
from sage.services.sim.config import SimConfig

pytestmark = pytest.mark.slow


@pytest.fixture
def stack(
    tmp_path: Path, endpoint: str, service_runner: Callable[..., Any], request: pytest.FixtureRequest
) -> Iterator[tuple[SimService, Transport]]:
    """The sim service on a generated home; an indirect parameter names the camera backend."""
    save_scene(generate_scene(3), tmp_path / "scene")
    config = SimServiceConfig(
        instance="sim-test",
        metrics_host="127.0.0.1",
        scene_dir=str(tmp_path / "scene"),
        time_scale=4.0,
        zenoh=ZenohConfig(listen=[endpoint]),
        sim=SimConfig(renderer=getattr(request, "param", "raycast")),
    )
    service = SimService(config)
    with service_runner(service, endpoint) as transport:
        yield service, transport


@pytest.mark.parametrize("stack", ["raycast", "raster"], indirect=True)
def test_publishes_frames_map_and_pose(stack: tuple[SimService, Transport]) -> None:
    _, transport = stack
    frames = transport.latest("sensors/rgbd", RGBDFrame)
    grids = transport.latest("map/occupancy", OccupancyGrid)
    poses = transport.latest("state/pose", PoseStamped)
    frame = frames.take(timeout_s=20)
    grid = grids.take(timeout_s=20)
    pose = poses.take(timeout_s=20)
    assert frame is not None and grid is not None and pose is not None
    assert frame.rgb.shape == (240, 320, 3) and frame.truth is not None
    assert (frame.truth.instance_ids > 0).any() or frame.truth.categories == {}
    assert grid.resolution_m == 0.05 and (grid.data == 0).any() and (grid.data == -1).any()


def test_goto_spin_and_errors(stack: tuple[SimService, Transport]) -> None:
    service, transport = stack
    x, y, yaw = service.core.base_pose()
    reply = transport.call("nav/spin", NavSpin(angle_rad=math.pi / 2), NavResult, timeout_s=60)
    assert reply.state == "succeeded"
    assert abs(math.remainder(reply.final_pose.yaw - (yaw + math.pi / 2), 2 * math.pi)) < 0.15
    reply = transport.call("nav/goto", NavGoal(x=1000.0, y=1000.0), NavResult, timeout_s=60)
    assert reply.state == "failed" and reply.reason
    # a NaN goal never reaches the core: the codec refuses it with a message naming the field
    payload = msgpack.packb({"s": "sage.NavGoal", "v": 1, "b": {"x": float("nan"), "y": 1.0}})
    replies = list(transport.session.get(transport.key("nav/goto"), payload=payload, timeout=10))
    assert len(replies) == 1 and replies[0].err is not None
    error = codec.decode(replies[0].err.payload.to_bytes(), ErrorReply)
    assert error.code == ErrorCode.INVALID and "x" in error.message and "finite" in error.message
    reply = transport.call("nav/goto", NavGoal(x=x + 3.0, y=y, timeout_s=0.01), NavResult, timeout_s=30)
    assert reply.state in ("timeout", "failed")
    with pytest.raises(RpcError) as info:
        transport.call(
            "nav/spin",
            NavSpin(angle_rad=0.0, timeout_s=1.0).model_copy(update={"angle_rad": 99.0}),
            NavResult,
            timeout_s=30,
        )
    assert info.value.code == ErrorCode.INVALID and "angle_rad" in info.value.message
    assert service.state == "active"


def _wait(predicate: Callable[[], bool], timeout_s: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_clock_holds_while_the_scorer_lags(stack: tuple[SimService, Transport]) -> None:
    service, transport = stack
    publish = transport.publisher("scorer/similarity")

    def scored(stamp_s: float) -> None:
        header = Header(robot_id="robot0", stamp_s=stamp_s)
        publish(
            Similarity(
                header=header, task_id="t", prompts=["bed"], values=[0.1], camera_pose=Pose(), frame_seq=0
            )
        )

    assert _wait(lambda: service.core.time_s > 3.0)
    scored(0.5)
    assert _wait(lambda: service.health_detail()["clock_held_by"] == ["scorer/similarity"])
    held_at = service.core.time_s
    time.sleep(0.5)
    assert service.core.time_s == held_at  # no motion, no new frames while the scorer catches up
    scored(held_at)
    assert _wait(lambda: service.core.time_s > held_at + 1.5)
    # a message with no header on a followed key is refused and counted; the clock is unaffected
    transport.publisher("detector/nodes")(Ack())
    key = {
        "service": "sim",
        "instance": "sim-test",
        "key": transport.key("detector/nodes"),
        "reason": "invalid",
    }
    assert _wait(
        lambda: service.metrics.registry.get_sample_value("sage_messages_rejected_total", key) == 1.0
    )
    assert service.state == "active"


def test_a_1e300_stamp_is_refused_and_the_clock_still_waits_for_the_scorer(
    stack: tuple[SimService, Transport],
) -> None:
    service, transport = stack
    publish = transport.publisher("scorer/similarity")

    def scored(stamp_s: float) -> None:
        header = Header(robot_id="robot0", stamp_s=stamp_s)
        publish(
            Similarity(
                header=header, task_id="t", prompts=["bed"], values=[0.1], camera_pose=Pose(), frame_seq=0
            )
        )

    assert _wait(lambda: service.core.time_s > 3.0)
    scored(1e300)  # once kept as the stream's newest stamp: pacing was off for good
    key = {"service": "sim", "instance": "sim-test", "key": transport.key("scorer/similarity")}
    assert _wait(
        lambda: (
            service.metrics.registry.get_sample_value(
                "sage_messages_rejected_total", key | {"reason": "invalid"}
            )
            == 1.0
        )
    )
    scored(0.5)
    assert _wait(lambda: service.health_detail()["clock_held_by"] == ["scorer/similarity"])


def test_pacing_lead_must_span_two_frames() -> None:
    with pytest.raises(ValueError, match="at least two frame periods"):
        SimServiceConfig.model_validate({"pacing": {"max_lead_s": 0.1}, "sim": {"camera": {"rate_hz": 10.0}}})
    SimServiceConfig.model_validate({"pacing": {"follow": [], "max_lead_s": 0.1}})
