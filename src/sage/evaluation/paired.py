"""Paired statistics between arms: every arm runs the same episodes (same scene, start pose and queries),
so a difference between two arms is best judged query by query, not as two independent means.

Queries inside one episode are not independent (they share the robot's memory and its position after the
previous query), so every interval here is a *cluster bootstrap over episodes*: an episode is drawn with
replacement together with all of its queries, and the statistic is recomputed over the drawn queries. With
few episodes the intervals are wide, which is the point: they say how much the run can tell.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .metrics import Record

BOOTSTRAP_DRAWS = 4000
"""Resamples per interval: enough that a 95 % interval's ends move by well under 0.01 between seeds."""
LEVEL = 0.95

EpisodeKey = tuple[int, int]
"""An episode across arms: (scene seed, start index); the arm is not part of it."""


@dataclass(frozen=True)
class Interval:
    """A point estimate with its bootstrap confidence interval."""

    value: float
    low: float
    high: float

    @property
    def excludes_zero(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


@dataclass(frozen=True)
class Discordance:
    """Queries won and lost against the reference arm on success, with the exact two-sided McNemar p-value
    (a binomial test on the discordant pairs: under "no difference" a win and a loss are equally likely)."""

    won: int
    lost: int
    both_succeeded: int
    both_failed: int
    p_value: float


@dataclass(frozen=True)
class PairedComparison:
    """One arm against the reference arm on the queries both ran."""

    arm: str
    reference: str
    queries: int
    episodes: int
    sr_difference: Interval
    spl_difference: Interval
    success: Discordance

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


def episode_key(record: Record) -> EpisodeKey:
    return int(record["scene_seed"]), int(record["start_index"])


def _clusters(records: Sequence[Record], value: Callable[[Record], float]) -> dict[EpisodeKey, list[float]]:
    groups: dict[EpisodeKey, list[float]] = defaultdict(list)
    for r in records:
        groups[episode_key(r)].append(value(r))
    return dict(groups)


def cluster_bootstrap(
    clusters: Sequence[Sequence[float]], draws: int = BOOTSTRAP_DRAWS, seed: int = 0, level: float = LEVEL
) -> Interval:
    """The mean over all values, with a percentile interval from resampling whole clusters.

    A draw sums the values and counts of the drawn clusters, so the statistic stays the per-query mean
    (eqs. 40 and 41) while the resampling respects that queries of one episode move together.
    """
    if not clusters or not any(clusters):
        return Interval(math.nan, math.nan, math.nan)
    sums = np.array([sum(c) for c in clusters], dtype=float)
    counts = np.array([len(c) for c in clusters], dtype=float)
    return _ratio_interval(sums, counts, draws, seed, level)


def _ratio_interval(
    numerators: np.ndarray, denominators: np.ndarray, draws: int, seed: int, level: float
) -> Interval:
    """sum(numerators) / sum(denominators) over clusters, with the percentile interval of that ratio
    over ``draws`` resamples of whole clusters: a mean when the denominators are counts."""
    picks = np.random.default_rng(seed).integers(0, len(numerators), size=(draws, len(numerators)))
    ratios = numerators[picks].sum(axis=1) / np.maximum(denominators[picks].sum(axis=1), 1e-12)
    tail = (1.0 - level) / 2.0 * 100.0
    low, high = np.percentile(ratios, [tail, 100.0 - tail])
    return Interval(float(numerators.sum() / denominators.sum()), float(low), float(high))


def arm_interval(
    records: Sequence[Record], field: str | Callable[[Record], float], seed: int = 0
) -> Interval:
    """Mean of ``field`` (a record field, or a value computed from a record) over an arm's queries with
    its cluster-bootstrap interval."""
    value = field if callable(field) else (lambda r: float(r[field]))
    return cluster_bootstrap(list(_clusters(records, value).values()), seed=seed)


def mcnemar(pairs: Sequence[tuple[bool, bool]]) -> Discordance:
    """Wins, losses and the exact McNemar p-value of (arm success, reference success) pairs."""
    won = sum(1 for a, r in pairs if a and not r)
    lost = sum(1 for a, r in pairs if r and not a)
    n = won + lost
    if n == 0:
        p = 1.0
    else:
        k = min(won, lost)
        p = min(1.0, 2.0 * sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n)
    return Discordance(
        won=won,
        lost=lost,
        both_succeeded=sum(1 for a, r in pairs if a and r),
        both_failed=sum(1 for a, r in pairs if not a and not r),
        p_value=p,
    )


def matched_queries(
    arm: str, records: Sequence[Record], reference: str, reference_records: Sequence[Record]
) -> list[tuple[Record, Record]]:
    """(arm's record, reference's record) of every query both ran, matched by episode and index."""
    theirs = {(*episode_key(r), int(r["query_index"])): r for r in reference_records}
    matched = [
        (r, theirs[key]) for r in records if (key := (*episode_key(r), int(r["query_index"]))) in theirs
    ]
    if not matched:
        raise ValueError(
            f"arms {arm!r} and {reference!r} share no queries: were they run on the same episodes?"
        )
    return matched


def paired_difference(matched: Sequence[tuple[Record, Record]], value: Callable[[Record], float]) -> Interval:
    """Mean of ``value(arm) - value(reference)`` over matched queries, with its interval over episodes."""
    groups: dict[EpisodeKey, list[float]] = defaultdict(list)
    for mine, ref in matched:
        groups[episode_key(mine)].append(value(mine) - value(ref))
    return cluster_bootstrap(list(groups.values()))


def paired_ratio(
    matched: Sequence[tuple[Record, Record]],
    value: Callable[[Record], float],
    draws: int = BOOTSTRAP_DRAWS,
    level: float = LEVEL,
) -> Interval:
    """Ratio of the reference's mean ``value`` to the arm's over matched queries (above 1: the arm's is
    smaller, e.g. a speed-up), with a percentile interval from resampling whole episodes."""
    sums: dict[EpisodeKey, list[float]] = defaultdict(lambda: [0.0, 0.0])
    for mine, ref in matched:
        pair = sums[episode_key(mine)]
        pair[0] += value(ref)
        pair[1] += value(mine)
    totals = np.array(list(sums.values()), dtype=float)
    if totals.size == 0 or totals[:, 1].sum() <= 0.0:
        return Interval(math.nan, math.nan, math.nan)
    return _ratio_interval(totals[:, 0], totals[:, 1], draws, 0, level)


def compare(
    arm: str, records: Sequence[Record], reference: str, reference_records: Sequence[Record]
) -> PairedComparison:
    """``arm`` minus ``reference`` on SR and SPL over the queries both ran, matched by episode and index."""
    matched = matched_queries(arm, records, reference, reference_records)
    return PairedComparison(
        arm=arm,
        reference=reference,
        queries=len(matched),
        episodes=len({episode_key(m) for m, _ in matched}),
        sr_difference=paired_difference(matched, lambda r: float(r["success"])),
        spl_difference=paired_difference(matched, lambda r: float(r["spl"])),
        success=mcnemar([(bool(m["success"]), bool(r["success"])) for m, r in matched]),
    )


def reference_arm(arms: Sequence[str], configured: str | None = None) -> str:
    """The arm the others are compared with: the configured one (a sweep's default value), else ``sage``
    when the run has it, else the first configured arm."""
    if not arms:
        raise ValueError("a run without arms has nothing to compare")
    if configured is not None:
        if configured not in arms:
            raise ValueError(f"reference arm {configured!r} is not one of the run's arms {list(arms)}")
        return configured
    return "sage" if "sage" in arms else arms[0]


def paired_comparisons(
    arms: Mapping[str, Sequence[Record]], configured: str | None = None
) -> list[PairedComparison]:
    """Every arm against the reference arm, in the run's arm order."""
    reference = reference_arm(list(arms), configured)
    return [compare(a, rs, reference, arms[reference]) for a, rs in arms.items() if a != reference]


def spl_by_position(records: Sequence[Record]) -> list[Interval]:
    """Mean SPL of the k-th query of every episode, k = 0, 1, ..., with an episode-bootstrap interval.

    The thesis's claim about the memory is about later queries (they reuse what earlier ones saw), so the
    curve over query positions is where it shows, if it shows.
    """
    return by_position(records, lambda r: float(r["spl"]))


def by_position(records: Sequence[Record], value: Callable[[Record], float]) -> list[Interval]:
    """Mean ``value`` of the k-th query of every episode, k = 0, 1, ..., each with its interval (one
    query per episode and position, so the bootstrap over episodes is one over queries)."""
    positions: dict[int, list[list[float]]] = defaultdict(list)
    for r in records:
        positions[int(r["query_index"])].append([value(r)])
    return [cluster_bootstrap(positions[k], seed=k) for k in sorted(positions)]
