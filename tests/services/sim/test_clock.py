"""Sim-time timers and the clock pacer: when the sim clock may advance."""

from __future__ import annotations

import pytest

from sage.services.sim.clock import ClockPacer, PacingConfig, SimTimer


def test_timer_fires_once_per_period_and_skips_missed_ones() -> None:
    timer = SimTimer(10.0)
    fired = [t for t in (0.0, 0.05, 0.1, 0.12, 0.2) if timer.due(t)]
    assert fired == [0.0, 0.1, 0.2]
    assert timer.due(0.95) and not timer.due(0.99) and timer.due(1.0)


def test_timer_rejects_a_non_positive_rate() -> None:
    with pytest.raises(ValueError, match="positive rate"):
        SimTimer(0.0)


def test_pacer_holds_while_a_live_stream_lags() -> None:
    pacer = ClockPacer(PacingConfig(follow=["scorer/similarity", "detector/nodes"], max_lead_s=1.0))
    assert pacer.holding(sim_time_s=50.0, wall_s=0.0) == []  # nothing heard yet: not waited for
    pacer.observe("scorer/similarity", stamp_s=10.0, wall_s=0.0)
    pacer.observe("detector/nodes", stamp_s=10.5, wall_s=0.0)
    assert pacer.holding(10.9, wall_s=1.0) == []
    assert pacer.holding(11.2, wall_s=1.0) == ["scorer/similarity"]
    assert pacer.holding(12.0, wall_s=1.0) == ["detector/nodes", "scorer/similarity"]
    pacer.observe("scorer/similarity", stamp_s=11.9, wall_s=1.5)
    assert pacer.holding(12.0, wall_s=1.5) == ["detector/nodes"]


def test_pacer_keeps_the_newest_stamp_and_forgets_silent_streams() -> None:
    pacer = ClockPacer(PacingConfig(follow=["scorer/similarity"], max_lead_s=1.0, stale_after_s=5.0))
    pacer.observe("scorer/similarity", stamp_s=20.0, wall_s=0.0)
    pacer.observe("scorer/similarity", stamp_s=3.0, wall_s=0.1)  # a late, older result changes nothing
    assert pacer.holding(20.5, wall_s=0.2) == []
    assert pacer.holding(30.0, wall_s=5.0) == ["scorer/similarity"]
    assert pacer.holding(30.0, wall_s=5.2) == []  # silent for over 5 s: a stopped service frees the clock


def test_pacer_refuses_a_stream_it_does_not_follow() -> None:
    pacer = ClockPacer(PacingConfig(follow=["scorer/similarity"]))
    with pytest.raises(ValueError, match="not followed"):
        pacer.observe("detector/nodes", 1.0, 0.0)
