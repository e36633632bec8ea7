"""Liveliness means working: a stalled service withdraws its token, a frozen one loses it to the lease."""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable
from typing import Any, ClassVar

import pytest

from sage.common.config import ServiceSettings, ZenohConfig
from sage.common.service import Service
from sage.common.transport import PresenceTracker, open_session

pytestmark = pytest.mark.slow


class Stuck(Service[ServiceSettings]):
    """A service whose one loop blocks while ``gate`` is closed."""

    name: ClassVar[str] = "router"  # borrows a manifest; declares no ports
    gate = threading.Event()

    def on_activate(self) -> None:
        self.add_loop("work", 20.0, lambda: self.gate.wait())


def _wait(predicate: Callable[[], bool], timeout_s: float) -> float:
    start = time.monotonic()
    while not predicate() and time.monotonic() - start < timeout_s:
        time.sleep(0.02)
    assert predicate()
    return time.monotonic() - start


def test_a_stalled_loop_withdraws_the_token_until_it_recovers(
    endpoint: str, service_runner: Callable[..., Any]
) -> None:
    Stuck.gate.set()
    service = Stuck(
        ServiceSettings(instance="stuck", stall_after_s=1.0, zenoh=ZenohConfig(listen=[endpoint]))
    )
    with service_runner(service, endpoint) as transport:
        tracker = transport.presence()
        _wait(lambda: tracker.is_alive("router"), 10)
        Stuck.gate.clear()
        withdrawn_after = _wait(lambda: not tracker.is_alive("router"), 10)
        assert service.state == "stalled" and withdrawn_after < 3.5
        Stuck.gate.set()
        _wait(lambda: tracker.is_alive("router"), 10)
        assert service.state == "active"
        tracker.close()


PEER = textwrap.dedent(
    """
    import sys, time
    from sage.common.config import ZenohConfig
    from sage.common.transport import Transport, open_session
    t = Transport(open_session(ZenohConfig(mode="client", connect=[sys.argv[1]])), "r1")
    t.declare_alive("frozen", "f1")
    time.sleep(120)
    """
)


def test_a_frozen_process_loses_its_token_within_the_lease(endpoint: str) -> None:
    session = open_session(ZenohConfig(mode="router", listen=[endpoint]))
    tracker = PresenceTracker(session, "r1")
    peer = subprocess.Popen([sys.executable, "-c", PEER, endpoint])
    try:
        _wait(lambda: tracker.is_alive("frozen"), 30)
        peer.send_signal(signal.SIGSTOP)
        gone_after = _wait(lambda: not tracker.is_alive("frozen"), 15)
        assert gone_after < ZenohConfig().lease_s + 1.5, f"a frozen process kept its token {gone_after:.1f} s"
    finally:
        peer.kill()
        peer.wait()
        tracker.close()
        session.close()
