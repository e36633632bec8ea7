"""Bounds on message time stamps, and a service clock that message stamps drive.

A service that runs on sim time takes its clock from the stamps of the messages it receives (the
coordinator from the pose stream). It once kept the largest stamp it had seen, so one message stamped
``1e300`` froze its clock: a search with a 10 s limit still read "running, elapsed 0.0" after 40 s.
Here a stamp must be finite and non-negative, and may lead the clock by at most what the sender's
clock could have run since the last accepted stamp (``max_rate`` times the wall time elapsed) plus
``max_skew_s``; a stamp behind the clock never moves it back. A refused stamp raises a
:class:`~sage.common.errors.SageError` (INVALID), which the transport counts and logs as a rejection.
"""

from __future__ import annotations

import math

from sage.common.config import StampLimits
from sage.common.errors import ErrorCode, SageError


def check_stamp(stamp_s: float, what: str = "stamp") -> float:
    """``stamp_s`` if it is a finite number >= 0; INVALID otherwise."""
    if isinstance(stamp_s, bool) or not isinstance(stamp_s, int | float) or not math.isfinite(stamp_s):
        raise SageError(ErrorCode.INVALID, f"{what} must be a finite number of seconds, got {stamp_s!r:.40}")
    if stamp_s < 0:
        raise SageError(ErrorCode.INVALID, f"{what} must not be negative, got {stamp_s!r:.40}")
    return float(stamp_s)


def check_not_ahead(stamp_s: float, clock_s: float, max_skew_s: float, what: str = "stamp") -> float:
    """``stamp_s`` if it is valid and at most ``max_skew_s`` ahead of ``clock_s``; INVALID otherwise."""
    check_stamp(stamp_s, what)
    if stamp_s > clock_s + max_skew_s:
        raise SageError(
            ErrorCode.INVALID,
            f"{what} {stamp_s:.6g} s is {stamp_s - clock_s:.3g} s ahead of this clock ({clock_s:.3f} s); "
            f"at most {max_skew_s:g} s is accepted",
        )
    return float(stamp_s)


class StampClock:
    """A clock that message stamps advance: never backwards, never faster than a sender can run.

    The first stamp sets it. Callers pass the wall (monotonic) time, so the class stays pure.
    """

    def __init__(self, limits: StampLimits) -> None:
        self.limits = limits
        self.now_s = 0.0
        self._wall_s: float | None = None

    def advance(self, stamp_s: float, wall_s: float, what: str = "stamp") -> float:
        """Move the clock to ``stamp_s`` if it is ahead (and not too far ahead); returns the clock."""
        check_stamp(stamp_s, what)
        if self._wall_s is None:
            self.now_s, self._wall_s = float(stamp_s), wall_s
            return self.now_s
        elapsed = max(0.0, wall_s - self._wall_s)
        expected = self.now_s + elapsed * self.limits.max_rate
        check_not_ahead(stamp_s, expected, self.limits.max_skew_s, what)
        if stamp_s > self.now_s:
            self.now_s, self._wall_s = float(stamp_s), wall_s
        return self.now_s
