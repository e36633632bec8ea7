"""The coordinator's clock over real Zenoh: one pose stamped 1e300 is refused and the clock goes on.

The coordinator takes its clock from pose stamps and stamps its own publications with it; it once kept
the largest stamp it had seen, so a single forged pose froze its clock (and every search's elapsed time).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import pytest

from sage.common.config import ZenohConfig
from sage.common.schemas import Header, Pose, PoseStamped, SearchStatus
from sage.services.coordinator.adapter import CoordinatorService
from sage.services.coordinator.config import CoordinatorServiceConfig

pytestmark = pytest.mark.slow


def test_a_forged_1e300_pose_stamp_does_not_freeze_the_clock(
    endpoint: str, service_runner: Callable[..., Any]
) -> None:
    config = CoordinatorServiceConfig(
        instance="coord-clock", status_rate_hz=20.0, zenoh=ZenohConfig(listen=[endpoint])
    )
    service = CoordinatorService(config)
    with service_runner(service, endpoint) as transport:
        stamps: list[float] = []
        transport.subscribe("search/status", SearchStatus, lambda m: stamps.append(m.header.stamp_s))
        publish = transport.publisher("state/pose")

        def pose(stamp_s: float) -> None:
            publish(PoseStamped(header=Header(stamp_s=stamp_s), pose=Pose()))
            time.sleep(0.1)

        for stamp in (1.0, 1.1, 1e300, 1.2, 1.3):
            pose(stamp)
        deadline = time.monotonic() + 10
        while (not stamps or stamps[-1] != 1.3) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert stamps[-1] == 1.3 and max(stamps) == 1.3  # the forged stamp never reached the clock
        rejected = service.metrics.registry.get_sample_value(
            "sage_messages_rejected_total",
            {
                "service": "coordinator",
                "instance": "coord-clock",
                "key": transport.key("state/pose"),
                "reason": "invalid",
            },
        )
        assert rejected == 1.0
