"""Stamp bounds: finite, within the skew, never moving a clock backwards or far forwards."""

from __future__ import annotations

import math

import pytest

from sage.common.config import StampLimits
from sage.common.errors import ErrorCode, SageError
from sage.common.stamps import StampClock, check_not_ahead, check_stamp


def test_a_1e300_stamp_is_refused_and_the_clock_goes_on() -> None:
    clock = StampClock(StampLimits(max_skew_s=2.0, max_rate=10.0))
    assert clock.advance(5.0, wall_s=100.0) == 5.0
    with pytest.raises(SageError) as info:
        clock.advance(1e300, wall_s=100.1)
    assert info.value.code == ErrorCode.INVALID and "ahead of this clock" in info.value.message
    assert clock.advance(5.1, wall_s=100.1) == 5.1  # the real stream still drives it
    assert clock.advance(3.0, wall_s=100.2) == 5.1  # never backwards
    assert clock.advance(5.1 + 10 * 1.0 + 2.0, wall_s=101.1) == 17.1  # what a 10x sender may run, + skew
    with pytest.raises(SageError):
        clock.advance(17.1 + 2.5, wall_s=101.1)


@pytest.mark.parametrize("stamp", [math.inf, -math.inf, math.nan, -1.0, True, "5"])
def test_only_finite_non_negative_numbers_are_stamps(stamp: object) -> None:
    with pytest.raises(SageError):
        check_stamp(stamp)  # type: ignore[arg-type]


def test_a_stamp_may_lead_a_reference_clock_by_the_skew_only() -> None:
    assert check_not_ahead(11.9, 10.0, 2.0) == 11.9
    with pytest.raises(SageError, match="1e\\+300 s is 1e\\+300 s ahead"):
        check_not_ahead(1e300, 10.0, 2.0)
