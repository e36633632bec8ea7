"""Shared test fixtures: free loopback ports and Zenoh configs with multicast off and explicit endpoints."""

from __future__ import annotations

import os

import pytest

from sage.common.transport import free_tcp_port

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("MPLBACKEND", "Agg")


@pytest.fixture
def endpoint() -> str:
    """A fresh loopback TCP endpoint for one test's router or listening peer."""
    return f"tcp/127.0.0.1:{free_tcp_port()}"
