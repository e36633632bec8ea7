"""Metrics over judged queries: SR and SPL (thesis eqs. 40 to 42), failure modes, the detection
confusion labels of thesis table 12 with precision, recall, F1 and FPR (eqs. 43 to 46), and per-stage
latency (E5).

Everything here is a pure function of result records (the dicts of ``results.jsonl``), so a report
can be recomputed from the file alone.
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from sage.services.coordinator.detections import advance_sustain, sustained

Record = Mapping[str, Any]
Label = Literal["TP", "FP", "FN", "TN"]

FAILURE_MODES = (
    "stopped_at_wrong_object",
    "did_not_see_goal",
    "ignored_target",
    "navigation_failure",
    "timeout",
)
LABELS: tuple[Label, ...] = ("TP", "FP", "FN", "TN")
PR_THRESHOLDS = tuple(round(i / 100, 2) for i in range(101))
"""The threshold sweep of E4: tau from 0 to 1 in steps of 0.01 (thesis section 4.5)."""


@dataclass(frozen=True)
class Spread:
    """Median and interquartile range of per-episode values (thesis eq. 42 and the text after it)."""

    median: float
    q25: float
    q75: float

    @property
    def iqr(self) -> float:
        return self.q75 - self.q25


def episode_mean(values: Sequence[float]) -> float:
    """Thesis eq. 42: the mean of SR (or SPL) over the Q queries of one episode."""
    if not values:
        raise ValueError("an episode needs at least one query")
    return float(np.mean(values))


def spread(values: Sequence[float]) -> Spread:
    """Median, 25th and 75th percentile (linear interpolation); NaN for no values."""
    if not values:
        return Spread(math.nan, math.nan, math.nan)
    q25, median, q75 = np.percentile(np.asarray(values, dtype=float), [25, 50, 75])
    return Spread(float(median), float(q25), float(q75))


def by_episode(records: Iterable[Record]) -> dict[str, list[Record]]:
    """Records grouped by episode id, each group in query order."""
    groups: dict[str, list[Record]] = defaultdict(list)
    for r in records:
        groups[str(r["episode"])].append(r)
    return {k: sorted(v, key=lambda r: int(r["query_index"])) for k, v in groups.items()}


def episode_values(records: Iterable[Record], field: str) -> list[float]:
    """Eq. 42 applied to every episode: one within-episode mean of ``field`` per episode."""
    return [episode_mean([float(r[field]) for r in group]) for group in by_episode(records).values()]


@dataclass(frozen=True)
class ArmSummary:
    """Navigation metrics of one arm."""

    arm: str
    episodes: int
    queries: int
    sr: float
    spl: float
    sr_thesis: float
    spl_thesis: float
    sr_episodes: Spread
    spl_episodes: Spread
    sr_thesis_episodes: Spread
    spl_thesis_episodes: Spread
    failure_modes: dict[str, int]
    mean_path_m: float
    mean_sim_time_s: float
    path_below_shortest: int
    """Queries whose executed path is shorter than the shortest one (SPL capped at 1 there)."""

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        for key in ("sr_episodes", "spl_episodes", "sr_thesis_episodes", "spl_thesis_episodes"):
            out[key]["iqr"] = getattr(self, key).iqr
        return out


def summarize_arm(arm: str, records: Sequence[Record]) -> ArmSummary:
    """SR and SPL (both success definitions) as plain means over queries (eqs. 40, 41) and as
    median and IQR over per-episode means (eq. 42), with failure-mode counts."""
    if not records:
        raise ValueError(f"arm {arm!r} has no results")
    modes = Counter(str(r["failure_mode"]) for r in records if r["failure_mode"] is not None)
    return ArmSummary(
        arm=arm,
        episodes=len(by_episode(records)),
        queries=len(records),
        sr=float(np.mean([r["success"] for r in records])),
        spl=float(np.mean([r["spl"] for r in records])),
        sr_thesis=float(np.mean([r["success_thesis"] for r in records])),
        spl_thesis=float(np.mean([r["spl_thesis"] for r in records])),
        sr_episodes=spread(episode_values(records, "success")),
        spl_episodes=spread(episode_values(records, "spl")),
        sr_thesis_episodes=spread(episode_values(records, "success_thesis")),
        spl_thesis_episodes=spread(episode_values(records, "spl_thesis")),
        failure_modes={m: modes.get(m, 0) for m in FAILURE_MODES},
        mean_path_m=float(np.mean([r["path_length_m"] for r in records])),
        mean_sim_time_s=float(np.mean([r["sim_time_s"] for r in records])),
        path_below_shortest=sum(1 for r in records if r.get("path_below_shortest")),
    )


def group_by_arm(records: Iterable[Record], order: Sequence[str] = ()) -> dict[str, list[Record]]:
    """Records per arm, arms in ``order`` first (as configured), then any others alphabetically."""
    groups: dict[str, list[Record]] = defaultdict(list)
    for r in records:
        groups[str(r["arm"])].append(r)
    names = [a for a in order if a in groups] + sorted(a for a in groups if a not in order)
    return {a: groups[a] for a in names}


# ------------------------------------------------------------------------------ detection (E4)


def _rule(record: Record) -> Mapping[str, float]:
    rule = record.get("commit_rule")
    if rule is None:
        raise ValueError(
            f"query {record.get('episode')}#{record.get('query_index')} has no commit_rule: it was recorded "
            "before post-hoc labels replayed the robot's commitment rule; rerun the experiment"
        )
    return rule


def confirmation_time(
    observations: Sequence[Sequence[float]], tau: float, rule: Mapping[str, float]
) -> tuple[float, float] | None:
    """When a robot confirming at ``tau`` could first have acted on a track: (time, s_fused), or None.

    The behavior tree's two stages, replayed on the track's observations: the track must stay at or
    above the candidate threshold (the run's soft threshold, at most ``tau``) for ``sustained_s`` without
    a gap longer than ``max_gap_s`` (the tree's own sustain rule, :func:`advance_sustain`), and then, at or
    after that moment, be observed at or above ``tau`` (the verification). A single frame lifted over
    ``tau`` is never sustained, so it is never a commitment.
    """
    candidate = min(float(rule["soft_threshold"]), tau)
    sustained_s, max_gap_s = float(rule["sustained_s"]), float(rule["max_gap_s"])
    above: float | None = None
    previous = -math.inf
    committed = False
    for t, s in observations:
        above = advance_sustain(above, previous, t, s, candidate, max_gap_s)
        previous = t
        committed = committed or sustained(above, t, t, sustained_s, max_gap_s)
        if committed and s >= tau:
            return float(t), float(s)
    return None


def committed_track(tracks: Sequence[Record], tau: float, rule: Mapping[str, float]) -> Record | None:
    """The track a robot confirming at ``tau`` would have committed to: the first that passes both
    stages of :func:`confirmation_time` (ties: the higher score)."""
    best: tuple[float, float, Record] | None = None
    for track in tracks:
        if "observations" not in track:
            raise ValueError("a track without observations was recorded by an older harness; rerun it")
        confirmed = confirmation_time(track["observations"], tau, rule)
        if confirmed is not None and (best is None or (confirmed[0], -confirmed[1]) < (best[0], -best[1])):
            best = (confirmed[0], confirmed[1], track)
    return None if best is None else best[2]


def target_observed(record: Record) -> bool:
    """The target was in view in some frame, or behind some track (the condition that makes FN, not TN)."""
    return bool(record["target_seen"]) or any(t["target"] for t in record.get("tracks") or [])


def posthoc_label(record: Record, tau: float) -> Label:
    """Thesis table 12 at threshold ``tau`` from the recorded tracks of one query.

    TP: the committed track (:func:`committed_track`, the robot's own rule) is a target; FP: it is
    another object (or a hallucination); FN: no track was committed although the target was observed
    (:func:`target_observed`); TN: nothing committed and the target never observed.
    """
    tracks = record.get("tracks") or []
    chosen = committed_track(tracks, tau, _rule(record)) if tracks else None
    if chosen is not None:
        return "TP" if chosen["target"] else "FP"
    return "FN" if target_observed(record) else "TN"


def online_label(record: Record) -> Label:
    """Thesis table 12 at the run's own threshold, from the query's outcome.

    TP: success; FP: stopped at a wrong object; FN: saw the target and ignored it; TN: the neutral cases
    (did not see the goal, navigation failure, timeout), which the thesis keeps out of the detection
    evaluation except for the false-positive rate.
    """
    if record["success"]:
        return "TP"
    mode = record["failure_mode"]
    if mode == "stopped_at_wrong_object":
        return "FP"
    if mode == "ignored_target":
        return "FN"
    return "TN"


def confusion(labels: Iterable[Label]) -> dict[Label, int]:
    counts = Counter(labels)
    return {label: counts.get(label, 0) for label in LABELS}


def fp_target_never_seen(records: Iterable[Record], label: Callable[[Record], Label]) -> int:
    """FP labels among the queries whose target was never observed: the numerator of the restricted FPR."""
    return sum(1 for r in records if not target_observed(r) and label(r) == "FP")


@dataclass(frozen=True)
class DetectionScores:
    """Precision, recall, F1 and false-positive rate (thesis eqs. 43 to 46); NaN where undefined.

    ``fpr`` is eq. 46 over all queries: FP / (FP + TN), where FP also counts queries in which the target
    was observed (a wrong object committed before the target), so TN can be 0 and FPR 1.
    ``fpr_never_seen`` restricts FP to the queries whose target was never observed, the thesis's
    "false-commit rate under non-observability" (section 4.5): FP_unseen / (FP_unseen + TN).
    """

    precision: float
    recall: float
    f1: float
    fpr: float
    fpr_never_seen: float


def detection_scores(counts: Mapping[Label, int], fp_never_seen: int | None = None) -> DetectionScores:
    """Thesis eqs. 43 (precision), 44 (recall), 45 (F1) and 46 (FPR, both readings) from confusion
    counts; ``fp_never_seen`` (:func:`fp_target_never_seen`) gives the restricted FPR, NaN without it."""
    tp, fp, fn, tn = (counts[k] for k in LABELS)
    precision = tp / (tp + fp) if tp + fp else math.nan
    recall = tp / (tp + fn) if tp + fn else math.nan
    f1 = (
        2 * precision * recall / (precision + recall)
        if math.isfinite(precision) and math.isfinite(recall) and precision + recall > 0
        else math.nan
    )
    fpr = fp / (fp + tn) if fp + tn else math.nan
    unseen = math.nan
    if fp_never_seen is not None:
        if not 0 <= fp_never_seen <= fp:
            raise ValueError(f"fp_never_seen ({fp_never_seen}) must lie between 0 and FP ({fp})")
        unseen = fp_never_seen / (fp_never_seen + tn) if fp_never_seen + tn else math.nan
    return DetectionScores(precision, recall, f1, fpr, unseen)


def pr_curve(
    records: Sequence[Record], thresholds: Sequence[float] = PR_THRESHOLDS
) -> list[dict[str, float]]:
    """Post-hoc precision and recall at each threshold (the E4 sweep), with the counts."""
    out: list[dict[str, float]] = []
    for tau in thresholds:
        counts = confusion(posthoc_label(r, tau) for r in records)
        scores = detection_scores(counts)
        row: dict[str, float] = {"tau": tau, "precision": scores.precision, "recall": scores.recall}
        row.update({label: float(n) for label, n in counts.items()})
        out.append(row)
    return out


# ------------------------------------------------------------------------------ latency (E5)


def stage_latency(records: Iterable[Record]) -> dict[str, dict[str, float]]:
    """Per stage over all queries: calls, total seconds, share of the timed total, mean and median
    milliseconds (median of the per-query medians) and the rate one call at a time could sustain."""
    calls: dict[str, int] = defaultdict(int)
    total: dict[str, float] = defaultdict(float)
    medians: dict[str, list[float]] = defaultdict(list)
    for r in records:
        for stage, s in (r.get("stages") or {}).items():
            calls[stage] += int(s["calls"])
            total[stage] += float(s["total_s"])
            medians[stage].append(float(s["median_ms"]))
    grand = sum(total.values()) or 1.0
    out = {}
    for stage in sorted(calls):
        mean_ms = 1e3 * total[stage] / max(calls[stage], 1)
        out[stage] = {
            "calls": calls[stage],
            "total_s": total[stage],
            "share": total[stage] / grand,
            "mean_ms": mean_ms,
            "median_ms": float(np.median(medians[stage])),
            "max_rate_hz": 1e3 / mean_ms if mean_ms > 0 else math.inf,
        }
    return out


def component_time(latency: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """Seconds per component (the prefix of ``component.method``)."""
    out: dict[str, float] = defaultdict(float)
    for stage, s in latency.items():
        out[stage.split(".", 1)[0]] += float(s["total_s"])
    return dict(out)
