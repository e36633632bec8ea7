"""``memory/save`` and ``memory/load`` as an attacker would call them, over real Zenoh.

Traversal, absolute paths, links out of the folder, FIFOs and oversized files are refused with error
replies that carry a code and never a path, nothing is written outside the snapshot folder, and the
health query (what ``sage ping`` asks) keeps answering throughout.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgpack
import pytest

from sage.common import codec
from sage.common.errors import ErrorCode, RpcError
from sage.common.schemas import Ack, Empty, ErrorReply, MemorySnapshot, ServiceHealth
from sage.common.transport import Transport
from sage.services.memory.adapter import MemoryService, MemoryServiceConfig

pytestmark = pytest.mark.slow

LIMIT = 1 << 20


@pytest.fixture
def memory(
    tmp_path: Path, endpoint: str, service_runner: Callable[..., Any], monkeypatch: pytest.MonkeyPatch
) -> Iterator[tuple[Transport, Path]]:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    config = MemoryServiceConfig.model_validate(
        {
            "instance": "mem-attack",
            "metrics_host": "127.0.0.1",
            "zenoh": {"listen": [endpoint]},
            "snapshot": {"directory": str(tmp_path / "snaps"), "max_file_bytes": LIMIT},
        }
    )
    with service_runner(MemoryService(config), endpoint) as transport:
        yield transport, tmp_path


def _raw(transport: Transport, key: str, name: object) -> ErrorReply:
    """Send a request body the client-side schema would refuse to build; return the error reply."""
    payload = msgpack.packb({"s": "sage.MemorySnapshot", "v": 1, "b": {"name": name}})
    replies = list(transport.session.get(transport.key(key), payload=payload, timeout=10))
    assert replies and replies[0].err is not None
    return codec.decode(replies[0].err.payload.to_bytes(), ErrorReply)


class HealthProbe:
    """Asks the memory's health every 50 ms on a thread and records each answer's latency."""

    def __init__(self, transport: Transport) -> None:
        self._transport = transport
        self.latencies: list[float] = []
        self.failures = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> HealthProbe:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join(10)

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            start = time.perf_counter()
            try:
                self._transport.call("health/memory/mem-attack", Empty(), ServiceHealth, timeout_s=2.0)
                self.latencies.append(time.perf_counter() - start)
            except RpcError:
                self.failures += 1


def test_paths_links_fifos_and_oversized_files_are_refused_while_health_answers(
    memory: tuple[Transport, Path],
) -> None:
    transport, root = memory
    snaps = root / "snaps"
    snaps.mkdir()
    (root / "secret.sagemem").write_bytes(b"not yours")
    os.symlink(root / "secret.sagemem", snaps / "link.sagemem")
    os.mkfifo(snaps / "pipe.sagemem")
    with open(snaps / "big.sagemem", "wb") as big:
        big.truncate(LIMIT + 1)
    before = sorted(p.relative_to(root) for p in root.rglob("*"))
    with HealthProbe(transport) as probe:
        for key in ("memory/save", "memory/load"):
            for name in ("../../x", "/etc/hostname", "a/b", "..", ".hidden", "x" * 100, "\x00"):
                error = _raw(transport, key, name)
                assert error.code == ErrorCode.INVALID and "name" in error.message
        refused = {}
        for name in ("link", "pipe", "big", "absent"):
            start = time.perf_counter()
            with pytest.raises(RpcError) as info:
                transport.call("memory/load", MemorySnapshot(name=name), Ack, timeout_s=5.0)
            assert time.perf_counter() - start < 2.0
            refused[name] = info.value
        with pytest.raises(RpcError) as saving:
            transport.call("memory/save", MemorySnapshot(name="memory-00000007"), Ack)
        time.sleep(0.3)
    assert refused["link"].code == refused["pipe"].code == ErrorCode.BAD_REQUEST
    assert "not a regular file" in refused["pipe"].message
    assert refused["big"].code == ErrorCode.OVERSIZED and str(LIMIT) in refused["big"].message
    assert refused["absent"].code == ErrorCode.NOT_FOUND
    assert saving.value.code == ErrorCode.BAD_REQUEST
    for error in refused.values():
        assert str(root) not in error.message and "magic" not in error.message
    assert sorted(p.relative_to(root) for p in root.rglob("*")) == before  # nothing written anywhere
    assert probe.failures == 0 and len(probe.latencies) >= 5
    assert max(probe.latencies) < 1.0


def test_a_named_snapshot_round_trips_inside_the_folder(memory: tuple[Transport, Path]) -> None:
    transport, root = memory
    saved = transport.call("memory/save", MemorySnapshot(name="before-demo"), Ack)
    assert (
        saved.message == "saved snapshot before-demo" and (root / "snaps" / "before-demo.sagemem").is_file()
    )
    assert transport.call("memory/load", MemorySnapshot(name="before-demo"), Ack).ok
    (root / "snaps" / "corrupt.sagemem").write_bytes(b"SAGEMEM\0garbage")
    with pytest.raises(RpcError) as info:
        transport.call("memory/load", MemorySnapshot(name="corrupt"), Ack)
    assert info.value.code == ErrorCode.FAILED and str(root) not in info.value.message
