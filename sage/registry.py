"""Which services exist and where their adapters live (imported lazily: ``sage --help`` stays fast)."""

from __future__ import annotations

import importlib
from typing import Any

SERVICES: dict[str, str] = {
    "router": "sage.services.router.adapter:RouterService",
    "sim": "sage.services.sim.adapter:SimService",
    "scorer": "sage.services.scorer.adapter:ScorerService",
    "detector": "sage.services.detector.adapter:DetectorService",
    "memory": "sage.services.memory.adapter:MemoryService",
    "coordinator": "sage.services.coordinator.adapter:CoordinatorService",
}

BENCHMARKS: dict[str, str] = {
    "transport": "sage.bench.transport",
    "sim": "sage.bench.sim",
    "perception": "sage.bench.perception",
    "memory": "sage.bench.memory",
    "coordinator": "sage.bench.coordinator",
}


def service_class(name: str) -> Any:
    """The Service subclass registered as ``name``; a clear error for an unknown one."""
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")
    module, _, attr = SERVICES[name].partition(":")
    return getattr(importlib.import_module(module), attr)
