"""Which services exist and where their adapters live (imported lazily: ``sage --help`` stays fast)."""

from __future__ import annotations

import importlib
from typing import Any

SERVICES: dict[str, str] = {
    "router": "sage.services.router.adapter:RouterService",
    "sim": "sage.scenes.service:SeededSimService",
    "scorer": "sage.services.scorer.adapter:ScorerService",
    "detector": "sage.services.detector.adapter:DetectorService",
    "memory": "sage.services.memory.adapter:MemoryService",
    "coordinator": "sage.services.coordinator.adapter:CoordinatorService",
    "ros2-bridge": "sage.services.ros2_bridge.adapter:Ros2BridgeService",
    "robot-double": "sage.ros2.robot_double:RobotDouble",
}

#: benchmark name -> (module with ``add_arguments`` and ``run``, one-line description)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "transport": (
        "sage.bench.transport",
        "a 640x480 RGB-D frame between processes: our codec against raw Zenoh",
    ),
    "sim": ("sage.bench.sim", "simulator: rendering rate, scene generation, sim-time speed"),
    "fleet-sim": (
        "sage.bench.fleet_sim",
        "several robots in one simulator: seeing the others, lock-step loop",
    ),
    "fleet-runner": (
        "sage.bench.fleet_runner",
        "the synchronous fleet runner: cost per robot-step, 1 to N robots",
    ),
    "perception": ("sage.bench.perception", "per-frame latency of every scorer and detector backend"),
    "memory": ("sage.bench.memory", "memory: integration rate, query latency by size, bytes per block"),
    "coordinator": ("sage.bench.coordinator", "one coordinator cycle on a 1000x1000 map"),
    "ros2-bridge": ("sage.bench.ros2_bridge", "ROS 2 bridge: CDR decoding and conversion of one RGB-D frame"),
}


def service_class(name: str) -> Any:
    """The Service subclass registered as ``name``; a clear error for an unknown one."""
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")
    module, _, attr = SERVICES[name].partition(":")
    return getattr(importlib.import_module(module), attr)
