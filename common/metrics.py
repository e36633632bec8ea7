"""Prometheus metrics every service exports (DESIGN.md rule 8).

Names are in base units, counters end in ``_total`` and latencies are histograms in seconds. Every
series carries ``service`` and ``instance`` labels so replicas stay apart on one dashboard (the
Prometheus scrape config uses ``honor_labels`` so these win over the target's own labels).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    ProcessCollector,
    start_http_server,
)

from sage.common.gpu_memory import ProcessGpuMemory, torch_memory

log = logging.getLogger(__name__)

BYTE_BUCKETS = tuple(float(2**k) for k in range(8, 27, 2))
LATENCY_BUCKETS_S = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0)


class ServiceMetrics:
    """The metric families of one service instance, in a registry of its own."""

    def __init__(self, service: str, instance: str) -> None:
        self.service = service
        self.instance = instance
        self.registry = CollectorRegistry()
        ProcessCollector(registry=self.registry)
        labels = ["service", "instance"]
        r = self.registry
        self._loop_iterations = Counter(
            "sage_loop_iterations_total", "Iterations of a service loop", [*labels, "loop"], registry=r
        )
        self._loop_overruns = Counter(
            "sage_loop_overruns_total",
            "Loop iterations that took longer than their period",
            [*labels, "loop"],
            registry=r,
        )
        self._latency = Histogram(
            "sage_stage_latency_seconds",
            "Time spent in one processing stage",
            [*labels, "stage"],
            buckets=LATENCY_BUCKETS_S,
            registry=r,
        )
        self._dropped = Counter(
            "sage_frames_dropped_total",
            "Frames overwritten before a consumer took them",
            [*labels, "stream"],
            registry=r,
        )
        self._rejected = Counter(
            "sage_messages_rejected_total",
            "Messages or requests rejected, by reason",
            [*labels, "key", "reason"],
            registry=r,
        )
        self._received = Counter(
            "sage_messages_received_total", "Messages received and accepted", [*labels, "key"], registry=r
        )
        self._bytes = Histogram(
            "sage_message_bytes",
            "Size of received payloads (bandwidth per frame for a remote consumer)",
            [*labels, "key"],
            buckets=BYTE_BUCKETS,
            registry=r,
        )
        self._gpu = Gauge(
            "sage_gpu_memory_bytes",
            "GPU memory of this process: kind=process from NVML's per-process query (every framework), "
            "torch_allocated/torch_reserved/torch_peak from torch's allocator",
            [*labels, "kind"],
            registry=r,
        )
        self._gpu_process = ProcessGpuMemory()
        self._up = Gauge("sage_service_up", "1 while the service is active", labels, registry=r)
        self._extra: dict[str, Gauge | Counter] = {}

    def _l(self) -> dict[str, str]:
        return {"service": self.service, "instance": self.instance}

    def loop_iteration(self, loop: str, overrun: bool) -> None:
        self._loop_iterations.labels(**self._l(), loop=loop).inc()
        if overrun:
            self._loop_overruns.labels(**self._l(), loop=loop).inc()

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        """Time the block as one observation of stage ``name``."""
        start = time.perf_counter()
        try:
            yield
        finally:
            self._latency.labels(**self._l(), stage=name).observe(time.perf_counter() - start)

    def observe_latency(self, stage: str, seconds: float) -> None:
        self._latency.labels(**self._l(), stage=stage).observe(seconds)

    def frame_dropped(self, stream: str, count: int = 1) -> None:
        self._dropped.labels(**self._l(), stream=stream).inc(count)

    def message_rejected(self, key: str, reason: str) -> None:
        self._rejected.labels(**self._l(), key=key, reason=reason).inc()

    def message_received(self, key: str) -> None:
        self._received.labels(**self._l(), key=key).inc()

    def observe_message_bytes(self, key: str, size: int) -> None:
        self._bytes.labels(**self._l(), key=key).observe(size)

    def set_up(self, up: bool) -> None:
        self._up.labels(**self._l()).set(1.0 if up else 0.0)

    def _family(
        self, kind: type[Gauge] | type[Counter], name: str, documentation: str, labels: tuple[str, ...]
    ) -> Any:
        family = self._extra.get(name)
        if family is None:
            family = kind(name, documentation, ["service", "instance", *labels], registry=self.registry)
            self._extra[name] = family
        return family

    def set_gauge(self, name: str, documentation: str, value: float, **labels: str) -> None:
        """Set a service-specific gauge (for example memory blocks used), labelled like the rest."""
        family = self._family(Gauge, name, documentation, tuple(labels))
        family.labels(**self._l(), **labels).set(value)

    def count(self, name: str, documentation: str, amount: float = 1.0, **labels: str) -> None:
        """Increment a service-specific counter (``name`` ends in ``_total``)."""
        family = self._family(Counter, name.removesuffix("_total"), documentation, tuple(labels))
        family.labels(**self._l(), **labels).inc(amount)

    def update_gpu_memory(self) -> None:
        """This process's GPU memory (:mod:`sage.common.gpu_memory`); no series where no source can say."""
        figures: dict[str, int] = dict(torch_memory())
        used = self._gpu_process.used_bytes()
        if used is not None:
            figures["process"] = used
        for kind, value in figures.items():
            self._gpu.labels(**self._l(), kind=kind).set(value)

    def serve(self, port: int, host: str = "0.0.0.0") -> int:
        """Start the HTTP endpoint; returns the bound port (``port`` 0 picks a free one)."""
        server, _thread = start_http_server(port, addr=host, registry=self.registry)
        bound = int(server.server_address[1])
        self._server = server
        log.info("metrics for %s/%s on http://%s:%d/metrics", self.service, self.instance, host, bound)
        return bound

    def close(self) -> None:
        server = getattr(self, "_server", None)
        if server is not None:
            server.shutdown()
            server.server_close()
