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
    """The Service subclass registered as ``name``; a clear error for an unknown or missing one."""
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")
    module, _, attr = SERVICES[name].partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except ModuleNotFoundError as exc:
        raise KeyError(f"service {name!r} is not available in this build ({exc})") from exc


def available_services() -> list[str]:
    """Registered services whose adapters exist in this build."""
    out = []
    for name in SERVICES:
        try:
            service_class(name)
        except KeyError:
            continue
        out.append(name)
    return out
