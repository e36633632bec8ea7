"""Shared test fixtures: free loopback ports and Zenoh configs with multicast off and explicit endpoints."""

from __future__ import annotations

import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import pytest

from sage.common.config import ZenohConfig
from sage.common.service import Service
from sage.common.transport import Transport, free_tcp_port, open_session

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# the text encoder's vectors on disk: a fresh folder per test session, so tests never read or write the
# user's own cache (services started as subprocesses inherit it)
os.environ.setdefault("SAGE_CACHE_DIR", tempfile.mkdtemp(prefix="sage-test-cache-"))


@pytest.fixture
def endpoint() -> str:
    """A fresh loopback TCP endpoint for one test's router or listening peer."""
    return f"tcp/127.0.0.1:{free_tcp_port()}"


@contextmanager
def running_service(service: Service[Any], endpoint: str, timeout_s: float = 60.0) -> Iterator[Transport]:
    """Run ``service`` (listening on ``endpoint``) on a thread; yield a client transport once it is alive."""
    thread = threading.Thread(target=service.run, daemon=True)
    thread.start()
    session = open_session(ZenohConfig(connect=[endpoint]))
    transport = Transport(session, service.config.robot_id)
    tracker = transport.presence()
    deadline = time.monotonic() + timeout_s
    while not tracker.is_alive(service.name) and time.monotonic() < deadline:
        time.sleep(0.1)
    tracker.close()
    try:
        yield transport
    finally:
        transport.close()
        session.close()
        service.request_stop()
        thread.join(20)


@pytest.fixture
def service_runner() -> Callable[..., Any]:
    """:func:`running_service` as a fixture (test modules cannot import conftest under importlib mode)."""
    return running_service
