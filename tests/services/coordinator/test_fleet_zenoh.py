"""Two coordinators' fleet links over a loopback Zenoh router: claims, liveliness loss and found-by-other.

Each robot is a real coordinator core behind the adapter's real :class:`FleetLink`, on its own Zenoh
session (client mode) through a router on 127.0.0.1; the robots' motion and sensing are the scripted
world of the core tests. Robot r2's map frame is 1 m along x from the common frame, r1's is the common
frame, so every position that crosses checks the alignment too.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest

from sage.common import codec
from sage.common.config import ZenohConfig
from sage.common.manifest import load_manifest
from sage.common.ports import Ports
from sage.common.schemas import FleetClaim, Header
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.services.coordinator.commands import GotoCommand
from sage.services.coordinator.config import CoordinatorConfig, FusionConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.fleet import FleetConfig
from sage.services.coordinator.fleet_link import FleetLink


def wait_for(predicate: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.02)
    return predicate()


def test_two_coordinators_exchange_claims_and_end_a_query_the_other_found(harness):
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    router = open_session(ZenohConfig(mode="router", listen=[endpoint]))
    sessions = [open_session(ZenohConfig(mode="client", connect=[endpoint])) for _ in range(2)]
    manifest = load_manifest("sage.services.coordinator")
    robots = []
    try:
        for robot_id, session, shift in (("r1", sessions[0], 0.0), ("r2", sessions[1], 1.0)):
            fleet = FleetConfig(enabled=True, map_from_robot=(shift, 0.0, 0.0))
            core = CoordinatorCore(
                CoordinatorConfig(fusion=FusionConfig(variant="detector"), fleet=fleet), robot_id
            )
            sofa = harness.obj((20.0, 3.0), lambda w: 0.9 if w.core.fleet.table.robot_id == "r2" else 0.0)
            world = harness.world(core, harness.room(24.0, 6.0), (12.0, 3.0, 0.0), objects=[sofa])
            transport = Transport(session, robot_id)
            token = transport.declare_alive("coordinator", robot_id)
            lock = threading.RLock()
            link = FleetLink(
                core,
                Ports(transport, manifest),
                session,
                lock,
                lambda rid=robot_id, w=world: Header(robot_id=rid, stamp_s=w.now_s),
                lambda w=world: w.now_s,
            )
            robots.append((core, world, link, lock, token))
        (core_a, world_a, link_a, lock_a, _), (core_b, world_b, link_b, lock_b, token_b) = robots
        core_a.start_task("a1", "sofa", now_s=0.0, time_limit_s=120.0)
        core_b.start_task("b1", "Sofa", now_s=0.0, time_limit_s=120.0)
        assert wait_for(lambda: "r2" in link_a._instances)  # r1 follows r2's coordinator token

        def step_b(until: Callable[[object], bool], max_s: float) -> bool:
            def after(w: object) -> bool:
                with lock_b:
                    link_b.after_tick()
                return until(w)

            return world_b.run_until(after, max_s=max_s)

        # r2 claims its first goal before it drives there; r1 hears it in the common frame.
        assert step_b(lambda w: bool(world_b.of_type(GotoCommand)), 30.0)
        goal = core_b._bb.claim
        assert goal is not None
        expected = (goal.position[0] + 1.0, goal.position[1], goal.position[2])

        def heard_r2() -> list[tuple[float, float, float]]:
            with lock_a:
                return [c.position for c in core_a.fleet.table.live(world_a.now_s) if c.robot_id == "r2"]

        assert wait_for(lambda: heard_r2() == [pytest.approx(expected)])

        # Refused: a message on r2's key that says it is from r3 (by the transport), and r5's claim in
        # another frame than the fleet's (by the link). r4's passes; sent last, so once it is in, the
        # other two have been handled.
        def claim(robot_id: str, frame_id: str = "fleet") -> bytes:
            header = Header(robot_id=robot_id, frame_id=frame_id)
            return codec.encode(
                FleetClaim(header=header, task_id="x", prompt="sofa", position=(1, 1, 0), ttl_s=9)
            )

        sessions[1].put("sage/r2/fleet/claim", claim("r3"))
        sessions[1].put("sage/r5/fleet/claim", claim("r5", frame_id="map"))
        sessions[1].put("sage/r4/fleet/claim", claim("r4"))

        def heard() -> list[str]:
            with lock_a:
                return [c.robot_id for c in core_a.fleet.table.live(world_a.now_s)]

        assert wait_for(lambda: len(heard()) == 2)
        assert heard() == ["r2", "r4"]

        # r2's coordinator token goes: r1 drops the claim at once (r1's clock has not moved: no expiry).
        token_b.undeclare()
        assert wait_for(lambda: heard_r2() == [])
        transport_b_token = Transport(sessions[1], "r2").declare_alive("coordinator", "r2-again")
        assert wait_for(lambda: "r2-again" in link_a._instances["r2"])

        # r2 confirms the sofa; r1's search for the same prompt ends, found by robot r2.
        assert step_b(lambda w: not core_b.running, 90.0)
        assert core_b.status().outcome == "found"
        assert wait_for(lambda: not core_a.running)
        status = core_a.status()
        assert (status.outcome, status.reason) == ("found_by_other", "found by robot r2")
        record = core_a.record()
        assert record is not None and record.found_position is not None
        assert record.found_position[:2] == pytest.approx((21.0, 3.0))
        transport_b_token.undeclare()
    finally:
        for *_, link, _lock, _token in robots:
            link.close()
        for session in sessions:
            session.close()
        router.close()
