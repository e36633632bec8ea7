"""Sim-time schedules and clock pacing: how sim time relates to the wall clock when the sim is a service.

The synchronous runner steps every stage on sim time, so perception can never fall behind. As a
service the simulator advances on the wall clock, and on a loaded machine (two cores, a GPU shared by
three models) the scorer and detector would see fewer frames per sim second than in the runner: the
robot drives on while its perception lags, and results depend on the machine instead of the method.

:class:`ClockPacer` closes that gap the way a lockstep simulator does. The simulator follows the
streams its consumers publish (their headers carry the stamp of the frame they processed) and holds
its clock while any of them is more than ``max_lead_s`` of sim time behind. A stream that has been
silent for ``stale_after_s`` wall seconds is not waited for, so a stopped, idle (no task) or very slow
service never freezes the robot; it only stops pacing it. Both classes are pure: callers pass the
times in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pydantic import Field

from sage.common.config import StrictModel


class SimTimer:
    """Fires every ``1 / rate_hz`` of sim time, first at ``t = 0``; missed periods are skipped, not queued."""

    def __init__(self, rate_hz: float) -> None:
        if rate_hz <= 0:
            raise ValueError(f"a sim timer needs a positive rate, got {rate_hz}")
        self.period_s = 1.0 / rate_hz
        self.next_s = 0.0

    def due(self, now_s: float) -> bool:
        if now_s + 1e-9 < self.next_s:
            return False
        self.next_s += self.period_s * max(1, math.floor((now_s - self.next_s) / self.period_s) + 1)
        return True


class PacingConfig(StrictModel):
    """Which consumer streams hold the sim clock, and how far sim time may run ahead of them."""

    follow: list[str] = Field(
        default_factory=lambda: ["scorer/similarity", "detector/nodes"],
        description="robot-relative keys whose header stamps pace the clock; empty: wall-clock time only",
    )
    max_lead_s: float = Field(
        default=1.0, gt=0.0, le=60.0, description="sim seconds the clock may lead the slowest live stream"
    )
    stale_after_s: float = Field(
        default=5.0,
        gt=0.0,
        le=600.0,
        description="wall seconds of silence after which a stream is not waited for",
    )


@dataclass
class _Stream:
    stamp_s: float
    received_wall_s: float


class ClockPacer:
    """Says whether the sim clock may advance, given the newest stamp seen on each followed stream."""

    def __init__(self, config: PacingConfig) -> None:
        self.config = config
        self._streams: dict[str, _Stream] = {}

    def observe(self, stream: str, stamp_s: float, wall_s: float) -> None:
        """A consumer published a result for the frame stamped ``stamp_s``."""
        if stream not in self.config.follow:
            raise ValueError(f"stream {stream!r} is not followed; followed: {self.config.follow}")
        last = self._streams.get(stream)
        newest = stamp_s if last is None else max(last.stamp_s, stamp_s)
        self._streams[stream] = _Stream(newest, wall_s)

    def holding(self, sim_time_s: float, wall_s: float) -> list[str]:
        """The live streams more than ``max_lead_s`` behind ``sim_time_s``: while any, the clock holds."""
        cfg = self.config
        return [
            name
            for name, s in sorted(self._streams.items())
            if wall_s - s.received_wall_s <= cfg.stale_after_s and sim_time_s - s.stamp_s > cfg.max_lead_s
        ]
