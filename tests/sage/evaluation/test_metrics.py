"""Aggregation against hand-computed numbers: eq. 42, median and IQR, plain means, table 12 labels,
eqs. 43 to 46, and the latency summary."""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import pytest

from sage.evaluation.metrics import (
    committed_track,
    confirmation_time,
    confusion,
    detection_scores,
    episode_mean,
    fp_target_never_seen,
    online_label,
    posthoc_label,
    pr_curve,
    spread,
    stage_latency,
    summarize_arm,
)

Make = Callable[..., dict[str, Any]]
COMMIT_RULE = {"soft_threshold": 0.6, "hard_threshold": 0.8, "sustained_s": 1.0, "max_gap_s": 1.0}


def _episodes(record: Make) -> list[dict[str, Any]]:
    """Three episodes of two queries: per-episode SR 1.0, 0.5, 0.0 and SPL 0.7, 0.2, 0.0."""
    return [
        record("a/1/0", 0, True, 0.8),
        record("a/1/0", 1, True, 0.6),
        record("a/2/0", 0, True, 0.4),
        record("a/2/0", 1, False, 0.0, "timeout"),
        record("a/3/0", 0, False, 0.0, "stopped_at_wrong_object", success_thesis=True, spl_thesis=0.5),
        record("a/3/0", 1, False, 0.0, "did_not_see_goal"),
    ]


def test_eq_42_and_spread() -> None:
    assert episode_mean([1.0, 0.0, 1.0, 1.0]) == 0.75
    with pytest.raises(ValueError):
        episode_mean([])
    s = spread([1.0, 0.5, 0.0])
    assert (s.median, s.q25, s.q75, s.iqr) == (0.5, 0.25, 0.75, 0.5)
    assert math.isnan(spread([]).median)


def test_summary_of_hand_computed_episodes(record: Make) -> None:
    s = summarize_arm("a", _episodes(record))
    assert (s.episodes, s.queries) == (3, 6)
    assert s.sr == pytest.approx(3 / 6)
    assert s.spl == pytest.approx((0.8 + 0.6 + 0.4) / 6)
    assert s.sr_episodes.median == pytest.approx(0.5)
    assert s.sr_episodes.iqr == pytest.approx(0.5)  # 25th and 75th percentile of {0, 0.5, 1}
    assert s.spl_episodes.median == pytest.approx(0.2)  # per-episode SPL 0.7, 0.2, 0.0
    assert (s.spl_episodes.q25, s.spl_episodes.q75) == pytest.approx((0.1, 0.45))
    assert s.sr_thesis == pytest.approx(4 / 6)
    assert s.spl_thesis == pytest.approx((0.8 + 0.6 + 0.4 + 0.5) / 6)
    assert s.failure_modes == {
        "stopped_at_wrong_object": 1,
        "did_not_see_goal": 1,
        "ignored_target": 0,
        "navigation_failure": 0,
        "timeout": 1,
    }
    assert s.to_json()["sr_episodes"]["iqr"] == pytest.approx(0.5)


def test_episode_order_does_not_matter(record: Make) -> None:
    records = _episodes(record)
    assert summarize_arm("a", records[::-1]) == summarize_arm("a", records)


def _track(target: bool, observations: list[list[float]]) -> dict[str, Any]:
    """A recorded track: (time, s_fused) of every observation."""
    return {
        "track": 1,
        "truth": 1 if target else 7,
        "target": target,
        "observations": observations,
    }


def test_posthoc_labels_follow_table_12(record: Make) -> None:
    wrong_first = [_track(False, [[2.0, 0.55], [3.0, 0.65]]), _track(True, [[4.0, 0.7], [5.0, 0.9]])]
    r = record("a/1/0", 0, True, 0.5, tracks=wrong_first, target_seen=True)
    assert posthoc_label(r, 0.5) == "FP"  # the wrong object was sustained at 0.5 first
    assert posthoc_label(r, 0.7) == "TP"  # at 0.7 only the target's track is confirmed
    assert posthoc_label(r, 0.95) == "FN"  # nothing reached 0.95, but the target was observed
    unseen = record("a/1/0", 1, False, 0.0, tracks=[], target_seen=False)
    assert posthoc_label(unseen, 0.5) == "TN"
    seen_by_track_only = record(
        "a/1/0", 2, False, 0.0, tracks=[_track(True, [[1.0, 0.3]])], target_seen=False
    )
    assert posthoc_label(seen_by_track_only, 0.5) == "FN"
    assert committed_track(wrong_first, 0.5, COMMIT_RULE) is wrong_first[0]
    assert committed_track(wrong_first, 1.0, COMMIT_RULE) is None


def test_a_single_frame_lifted_over_tau_is_no_commitment(record: Make) -> None:
    """A hallucination fused once to 0.9 is never sustained for 1 s, so the robot could not have acted
    on it; the same score held for a second is a commitment (an FP, the target never seen)."""
    flash = _track(False, [[3.0, 0.9]])
    r = record("a/1/0", 0, False, 0.0, tracks=[flash], target_seen=False)
    assert [posthoc_label(r, tau) for tau in (0.5, 0.6, 0.8)] == ["TN", "TN", "TN"]
    held = _track(False, [[3.0, 0.9], [3.5, 0.9], [4.0, 0.9]])
    r = record("a/1/0", 0, False, 0.0, tracks=[held], target_seen=False)
    assert [posthoc_label(r, tau) for tau in (0.5, 0.6, 0.8)] == ["FP", "FP", "FP"]
    assert confirmation_time(held["observations"], 0.8, COMMIT_RULE) == (4.0, 0.9)


def test_confirmation_replays_both_stages_of_the_tree() -> None:
    """Soft 0.6 for 1 s (a gap over 1 s restarts the timer), then an observation at tau."""
    gap = [[0.0, 0.7], [0.5, 0.7], [2.0, 0.7], [2.5, 0.7], [3.0, 0.7]]  # 1.5 s gap: sustained at 3.0
    assert confirmation_time(gap, 0.6, COMMIT_RULE) == (3.0, 0.7)
    assert confirmation_time(gap, 0.8, COMMIT_RULE) is None  # never verified at the hard threshold
    verified = [*gap, [3.4, 0.85]]
    assert confirmation_time(verified, 0.8, COMMIT_RULE) == (3.4, 0.85)
    dip = [[0.0, 0.7], [0.5, 0.55], [1.0, 0.7], [1.5, 0.7], [2.0, 0.9]]  # below soft at 0.5: restart
    assert confirmation_time(dip, 0.8, COMMIT_RULE) == (2.0, 0.9)
    # tau below the soft threshold lowers the candidate threshold with it
    assert confirmation_time([[0.0, 0.55], [1.0, 0.55]], 0.5, COMMIT_RULE) == (1.0, 0.55)
    assert confirmation_time([[0.0, 0.85], [0.5, 0.85]], 0.8, COMMIT_RULE) is None  # 0.5 s is not 1 s


def test_records_without_the_commit_rule_are_refused(record: Make) -> None:
    r = record("a/1/0", 0, True, 0.5, tracks=[_track(True, [[1.0, 0.9]])], target_seen=True)
    del r["commit_rule"]
    with pytest.raises(ValueError, match="rerun"):
        posthoc_label(r, 0.5)


def test_both_fpr_definitions(record: Make) -> None:
    """Two wrong-object commitments, one while the target was in view; one query with nothing.
    FPR (all) = 2 / (2 + 1); FPR (target never seen) = 1 / (1 + 1)."""
    wrong = _track(False, [[1.0, 0.9], [2.0, 0.9]])
    records = [
        record("a/1/0", 0, False, 0.0, tracks=[wrong], target_seen=True),
        record("a/1/0", 1, False, 0.0, tracks=[wrong], target_seen=False),
        record("a/1/0", 2, False, 0.0, tracks=[], target_seen=False),
    ]
    label = functools.partial(posthoc_label, tau=0.8)
    counts = confusion(label(r) for r in records)
    unseen = fp_target_never_seen(records, label)
    assert (counts["FP"], counts["TN"], unseen) == (2, 1, 1)
    scores = detection_scores(counts, unseen)
    assert scores.fpr == pytest.approx(2 / 3)
    assert scores.fpr_never_seen == pytest.approx(1 / 2)
    assert math.isnan(detection_scores(counts).fpr_never_seen)
    with pytest.raises(ValueError):
        detection_scores(counts, 3)


def test_online_labels(record: Make) -> None:
    assert online_label(record("a/1/0", 0, True, 0.5)) == "TP"
    assert online_label(record("a/1/0", 0, False, 0.0, "stopped_at_wrong_object")) == "FP"
    assert online_label(record("a/1/0", 0, False, 0.0, "ignored_target")) == "FN"
    for mode in ("did_not_see_goal", "navigation_failure", "timeout"):
        assert online_label(record("a/1/0", 0, False, 0.0, mode)) == "TN"


def test_eqs_43_to_46_reproduce_a_thesis_row() -> None:
    """Thesis table 14, single-source detection at tau 0.5: P 0.910, R 0.909, F1 0.910, FPR 0.364."""
    scores = detection_scores({"TP": 528, "FP": 52, "FN": 53, "TN": 91})
    assert round(scores.precision, 3) == 0.910
    assert round(scores.recall, 3) == 0.909
    assert round(scores.f1, 3) == 0.910
    assert round(scores.fpr, 3) == 0.364
    empty = detection_scores({"TP": 0, "FP": 0, "FN": 0, "TN": 0})
    assert all(math.isnan(v) for v in (empty.precision, empty.recall, empty.f1, empty.fpr))


def test_pr_curve_sweeps_101_thresholds(record: Make) -> None:
    records = [
        record("a/1/0", 0, True, 0.5, tracks=[_track(True, [[1.0, 0.9], [2.0, 0.9]])], target_seen=True),
        record("a/1/0", 1, False, 0.0, tracks=[_track(False, [[1.0, 0.6], [2.0, 0.6]])], target_seen=True),
    ]
    curve = pr_curve(records)
    assert len(curve) == 101 and curve[0]["tau"] == 0.0 and curve[-1]["tau"] == 1.0
    at = {row["tau"]: row for row in curve}
    assert (at[0.5]["precision"], at[0.5]["recall"]) == (0.5, 1.0)
    assert (at[0.7]["precision"], at[0.7]["recall"]) == (1.0, 0.5)  # the FP became an FN
    assert math.isnan(at[0.95]["precision"]) and at[0.95]["recall"] == 0.0
    assert confusion(["TP", "TP", "TN"]) == {"TP": 2, "FP": 0, "FN": 0, "TN": 1}


def test_stage_latency_aggregates_queries() -> None:
    records = [
        {"stages": {"sim.render_rgbd": {"calls": 10, "total_s": 0.5, "median_ms": 40.0, "p90_ms": 60.0}}},
        {
            "stages": {
                "sim.render_rgbd": {"calls": 30, "total_s": 1.5, "median_ms": 50.0, "p90_ms": 70.0},
                "scorer.score": {"calls": 40, "total_s": 2.0, "median_ms": 50.0, "p90_ms": 50.0},
            }
        },
    ]
    lat = stage_latency(records)
    render = lat["sim.render_rgbd"]
    assert render["calls"] == 40 and render["total_s"] == pytest.approx(2.0)
    assert render["mean_ms"] == pytest.approx(50.0) and render["max_rate_hz"] == pytest.approx(20.0)
    assert render["median_ms"] == pytest.approx(45.0)
    assert render["share"] == pytest.approx(0.5)
