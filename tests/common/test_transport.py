"""Transport over real Zenoh sessions in separate processes on loopback."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time
import urllib.request

import pytest

from sage.common import schemas as s
from sage.common.config import ServiceSettings, ZenohConfig
from sage.common.errors import ErrorCode, RpcError
from sage.common.service import Service
from sage.common.transport import LatestSubscriber, Transport, open_session

pytestmark = pytest.mark.slow

PEER = textwrap.dedent(
    """
    import sys, time, numpy as np
    from sage.common import schemas as s
    from sage.common.config import ZenohConfig
    from sage.common.errors import ErrorCode, SageError
    from sage.common.transport import Transport, open_session
    session = open_session(ZenohConfig(mode="peer", connect=[sys.argv[1]]))
    t = Transport(session, "r1")
    def goto(req):
        if req.x < 0:
            raise SageError(ErrorCode.BAD_REQUEST, "x must not be negative")
        return s.NavResult(state="succeeded", path_length_m=req.x, final_pose=s.Pose.from_xy_yaw(req.x, req.y, 0))
    t.serve("nav/goto", s.NavGoal, goto)
    t.declare_alive("peer", "p1")
    pub = t.publisher("sensors/rgbd")
    K = s.CameraIntrinsics.from_hfov(640, 480, 79.0)
    for seq in range(int(sys.argv[2])):
        rgb = np.full((480, 640, 3), seq % 256, np.uint8)
        depth = np.full((480, 640), 1.0 + seq, np.float32)
        pub(s.RGBDFrame(header=s.Header(seq=seq), intrinsics=K, camera_pose=s.Pose(), rgb=rgb, depth=depth))
        time.sleep(0.05)
    time.sleep(float(sys.argv[3]))
    """
)


def _spawn(endpoint: str, frames: int, linger_s: float) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", PEER, endpoint, str(frames), str(linger_s)])


def test_frames_and_rpc_between_processes(endpoint: str) -> None:
    session = open_session(ZenohConfig(listen=[endpoint]))
    transport = Transport(session, "r1")
    frames: list[s.RGBDFrame] = []
    transport.subscribe("sensors/rgbd", s.RGBDFrame, frames.append)
    peer = _spawn(endpoint, frames=40, linger_s=30)
    try:
        deadline = time.monotonic() + 30
        while len(frames) < 20 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(frames) >= 20
        for f in frames:
            assert f.rgb.shape == (480, 640, 3) and f.depth.shape == (480, 640)
            assert (f.rgb == f.header.seq % 256).all() and (f.depth == 1.0 + f.header.seq).all()
        reply = transport.call("nav/goto", s.NavGoal(x=2.0, y=1.0), s.NavResult, timeout_s=10)
        assert reply.state == "succeeded" and reply.path_length_m == 2.0
        with pytest.raises(RpcError) as info:
            transport.call("nav/goto", s.NavGoal(x=-1.0, y=1.0), s.NavResult, timeout_s=10)
        assert info.value.code == ErrorCode.BAD_REQUEST and "negative" in info.value.message
    finally:
        peer.kill()
        peer.wait()
        transport.close()
        session.close()


def test_killed_process_leaves_presence_within_2s(endpoint: str) -> None:
    session = open_session(ZenohConfig(listen=[endpoint]))
    tracker = Transport(session, "r1").presence()
    peer = _spawn(endpoint, frames=0, linger_s=60)
    try:
        deadline = time.monotonic() + 30
        while not tracker.is_alive("peer") and time.monotonic() < deadline:
            time.sleep(0.05)
        assert tracker.is_alive("peer")
        peer.kill()
        killed = time.monotonic()
        while tracker.is_alive("peer") and time.monotonic() - killed < 5:
            time.sleep(0.02)
        gone_after = time.monotonic() - killed
        assert not tracker.is_alive("peer")
        assert gone_after < 2.0, f"presence kept a dead process for {gone_after:.2f} s"
    finally:
        peer.kill()
        peer.wait()
        tracker.close()
        session.close()


def test_malformed_payloads_are_counted_not_fatal(endpoint: str) -> None:
    from sage.common.metrics import ServiceMetrics

    metrics = ServiceMetrics("test", "t1")
    a = open_session(ZenohConfig(listen=[endpoint]))
    b = open_session(ZenohConfig(connect=[endpoint]))
    receiver = Transport(a, "r1", metrics)
    got: list[s.PoseStamped] = []
    receiver.subscribe("state/pose", s.PoseStamped, got.append)
    time.sleep(0.5)
    try:
        raw = b.declare_publisher("sage/r1/state/pose")
        for payload in (b"\x00garbage", b"", b"\x81\xa1s\xa3bad"):
            raw.put(payload)
        Transport(b, "r1").publisher("state/pose")(s.PoseStamped(header=s.Header(), pose=s.Pose()))
        deadline = time.monotonic() + 5
        while not got and time.monotonic() < deadline:
            time.sleep(0.05)
        assert len(got) == 1
        rejected = metrics.registry.get_sample_value(
            "sage_messages_rejected_total",
            {"service": "test", "instance": "t1", "key": "sage/r1/state/pose", "reason": "malformed"},
        )
        assert rejected == 3
    finally:
        receiver.close()
        a.close()
        b.close()


def test_latest_subscriber_keeps_newest_and_counts_drops() -> None:
    from sage.common.metrics import ServiceMetrics

    metrics = ServiceMetrics("test", "t1")
    latest: LatestSubscriber[s.Empty] = LatestSubscriber("sensors/rgbd", metrics)
    first, second, third = s.Ack(message="1"), s.Ack(message="2"), s.Ack(message="3")
    latest.offer(first)  # type: ignore[arg-type]
    latest.offer(second)  # type: ignore[arg-type]
    assert latest.take() is second
    assert latest.take() is None
    latest.offer(third)  # type: ignore[arg-type]
    assert latest.take(timeout_s=0.1) is third
    dropped = metrics.registry.get_sample_value(
        "sage_frames_dropped_total", {"service": "test", "instance": "t1", "stream": "sensors/rgbd"}
    )
    assert dropped == 1


class _Ticker(Service[ServiceSettings]):
    name = "ticker"

    def on_activate(self) -> None:
        self.add_loop("tick", 50.0, lambda: None)


def _counter(port: int) -> float:
    text = urllib.request.urlopen(f"http://127.0.0.1:{port}/metrics", timeout=5).read().decode()
    for line in text.splitlines():
        if line.startswith("sage_loop_iterations_total{") and 'loop="tick"' in line:
            return float(line.rsplit(" ", 1)[1])
    raise AssertionError("no loop counter in the metrics")


def test_metrics_endpoint_shows_increasing_loop_counter(endpoint: str) -> None:
    service = _Ticker(
        ServiceSettings(instance="t1", metrics_host="127.0.0.1", zenoh=ZenohConfig(listen=[endpoint]))
    )
    service.configure()
    service.activate()
    try:
        time.sleep(0.3)
        first = _counter(service.metrics_port)
        time.sleep(0.3)
        second = _counter(service.metrics_port)
        assert 0 < first < second
        health = service.health()
        assert health.state == "active" and health.loop_rates_hz["tick"] > 10
    finally:
        service.deactivate()
        service.cleanup()
