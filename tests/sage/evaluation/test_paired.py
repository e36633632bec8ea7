"""Paired statistics against hand-worked numbers: the cluster bootstrap's point estimate and degenerate
cases, the exact McNemar p-value, matching of queries across arms, and SPL per query position."""

from __future__ import annotations

from typing import Any

import pytest

from sage.evaluation.paired import (
    cluster_bootstrap,
    compare,
    mcnemar,
    paired_comparisons,
    reference_arm,
    spl_by_position,
)


def _record(arm: str, scene: int, query: int, success: bool, spl: float) -> dict[str, Any]:
    return {
        "arm": arm,
        "scene_seed": scene,
        "start_index": 0,
        "query_index": query,
        "episode": f"{arm}/{scene}/0",
        "success": success,
        "spl": spl,
    }


def test_the_estimate_is_the_mean_over_queries_not_over_episodes() -> None:
    interval = cluster_bootstrap([[1.0, 1.0], [0.0]])
    assert interval.value == pytest.approx(2 / 3)
    assert interval.low <= interval.value <= interval.high


def test_identical_episodes_give_a_point_and_opposite_ones_a_wide_interval() -> None:
    same = cluster_bootstrap([[0.5, 0.5]] * 10)
    assert (same.low, same.high) == pytest.approx((0.5, 0.5))
    split = cluster_bootstrap([[1.0]] * 10 + [[0.0]] * 10)
    assert split.low < 0.35 and split.high > 0.65 and split.value == pytest.approx(0.5)


def test_mcnemar_counts_discordant_pairs_and_gives_the_exact_p_value() -> None:
    d = mcnemar([(False, True)] * 5 + [(True, True)] * 3 + [(False, False)] * 2)
    assert (d.won, d.lost, d.both_succeeded, d.both_failed) == (0, 5, 3, 2)
    assert d.p_value == pytest.approx(2 / 32)
    assert mcnemar([(True, False), (False, True)]).p_value == 1.0
    assert mcnemar([(True, True)]).p_value == 1.0


def test_an_arm_better_on_every_query_has_an_interval_above_zero() -> None:
    sage = [_record("sage", s, q, False, 0.0) for s in range(12) for q in range(2)]
    better = [_record("other", s, q, True, 0.5) for s in range(12) for q in range(2)]
    c = compare("other", better, "sage", sage)
    assert (c.queries, c.episodes) == (24, 12)
    assert c.sr_difference.value == pytest.approx(1.0) and c.sr_difference.excludes_zero
    assert c.spl_difference.low == pytest.approx(0.5)
    assert c.success.won == 24 and c.success.p_value < 1e-6


def test_queries_are_matched_by_scene_start_and_position_and_unmatched_ones_left_out() -> None:
    sage = [_record("sage", 1, 0, True, 0.8), _record("sage", 1, 1, False, 0.0)]
    other = [_record("other", 1, 1, True, 0.4), _record("other", 2, 0, True, 1.0)]
    c = compare("other", other, "sage", sage)
    assert c.queries == 1 and c.sr_difference.value == 1.0 and c.spl_difference.value == pytest.approx(0.4)
    with pytest.raises(ValueError, match="share no queries"):
        compare("other", [_record("other", 9, 0, True, 1.0)], "sage", sage)


def test_sage_is_the_reference_when_present() -> None:
    assert reference_arm(["vlfm", "sage"]) == "sage"
    assert reference_arm(["fusion[a]", "fusion[b]"]) == "fusion[a]"
    arms = {"vlfm": [_record("vlfm", 1, 0, True, 1.0)], "sage": [_record("sage", 1, 0, True, 1.0)]}
    assert [c.arm for c in paired_comparisons(arms)] == ["vlfm"]


def test_a_configured_reference_arm_replaces_the_default() -> None:
    arms = {f"s[beta={b}]": [_record(f"s[beta={b}]", 1, 0, b > 0.5, 1.0)] for b in (0.0, 0.6)}
    (c,) = paired_comparisons(arms, "s[beta=0.6]")
    assert c.arm == "s[beta=0.0]" and c.reference == "s[beta=0.6]" and c.sr_difference.value == -1.0
    with pytest.raises(ValueError, match="not one of the run's arms"):
        reference_arm(list(arms), "s[beta=0.8]")


def test_spl_by_position_averages_the_kth_query_of_every_episode() -> None:
    records = [_record("sage", s, q, True, 0.2 * q + 0.1 * s) for s in range(2) for q in range(3)]
    means = [i.value for i in spl_by_position(records)]
    assert means == pytest.approx([0.05, 0.25, 0.45])
