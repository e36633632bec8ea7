"""Changing homes (E6): how much a query suffers from a memory of where its target used to be.

In a home whose objects change between queries (``home_changes`` in the config), a query's target is
*changed* when an instance of a category it names was moved or removed before it (in this change set or
an earlier one of the episode). The places those instances left, unless an instance of the target
stands there now, are its *stale places*; ``stale_time_s`` is the sim time the robot spent within
``STALE_RADIUS_M`` of one of them (the failure the issue names: a persistent memory sending the robot to
where things used to be). The report section compares arms on the changed-target queries, paired by
query, with the same episode bootstrap as the paired comparison (:mod:`.paired`).
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from sage.services.sim.core import SimCore

from .metrics import Record
from .paired import EpisodeKey, Interval, arm_interval, cluster_bootstrap, episode_key, reference_arm

STALE_RADIUS_M = 1.5
"""A pose this close to a stale place counts as time spent there: the success distance (1 m), which is
where an approach to the remembered object ends, plus half a typical object."""


def stale_fields(
    history: Sequence[Mapping[str, Any]],
    categories: set[str],
    sim: SimCore,
    trajectory: Sequence[tuple[float, float, float]],
    step_s: float,
) -> dict[str, Any]:
    """The record fields of one query: ``target_changed``, ``stale_places`` and ``stale_time_s``.

    ``history`` holds every change of the episode so far (record JSON), ``trajectory`` the query's
    poses (its start, then one per step of ``step_s``)."""
    left = [
        c["before_xy"]
        for c in history
        if c["applied"] and c["kind"] in ("move", "remove") and c["category"] in categories
    ]
    here = np.array(
        [i.centroid_xyz[:2] for c in categories for i in sim.ground_truth.instances_of(c)], float
    ).reshape(-1, 2)
    places = [p for p in left if not here.size or np.hypot(*(here - np.asarray(p)).T).min() > STALE_RADIUS_M]
    time_s = 0.0
    if places and len(trajectory) > 1:
        xy = np.array([pose[:2] for pose in trajectory[1:]], float)
        spots = np.array(places, float)
        near = (
            np.hypot(xy[:, None, 0] - spots[None, :, 0], xy[:, None, 1] - spots[None, :, 1]) <= STALE_RADIUS_M
        ).any(axis=1)
        time_s = float(near.sum()) * step_s
    return {"target_changed": bool(left), "stale_places": len(places), "stale_time_s": round(time_s, 3)}


def changing_homes_section(
    arms: Mapping[str, Sequence[Record]], configured: str | None = None
) -> tuple[list[str], dict[str, Any]]:
    """Markdown lines and JSON for a run in changing homes (differences paired with the reference arm,
    ``configured`` or :func:`reference_arm`'s default); nothing for a run in static homes."""
    if not any("home_changes" in r for rs in arms.values() for r in rs):
        return [], {}
    changed = {a: [r for r in rs if r.get("target_changed")] for a, rs in arms.items()}
    reference = reference_arm(list(arms), configured)
    lines = [
        "## Changing homes: queries whose target was moved or removed",
        "",
        "Objects changed before every query after the first (the records' `home_changes`). A query's target "
        "is *changed* when an instance of it was moved or removed before the query; *stale time* is the sim "
        f"time spent within {STALE_RADIUS_M} m of a place such an instance left (where a memory that never "
        f"forgets sends the robot). Differences are paired with `{reference}` query by query; 95 % intervals "
        "bootstrap over episodes.",
        "",
        f"| arm | queries | SR [95 % CI] | SPL [95 % CI] | stale time (s) | SR - {reference} | SPL - {reference} "
        f"| stale time - {reference} (s) | visited a stale place |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    summary: dict[str, Any] = {}
    for arm, records in changed.items():
        if not records:
            lines.append(f"| {arm} | 0 | | | | | | | |")
            continue
        sr, spl, stale = (arm_interval(records, f) for f in ("success", "spl", "stale_time_s"))
        visited = sum(1 for r in records if r["stale_time_s"] > 0) / len(records)
        row = f"| {arm} | {len(records)} | {_ci(sr)} | {_ci(spl)} | {_ci(stale, 1)} |"
        entry: dict[str, Any] = {"queries": len(records), "sr": sr, "spl": spl, "stale_time_s": stale}
        if arm == reference:
            row += " reference | reference | reference |"
        else:
            diffs = {f: _paired(records, changed[reference], f) for f in ("success", "spl", "stale_time_s")}
            entry["paired_to_reference"] = diffs
            row += f" {_ci(diffs['success'], 3, True)} | {_ci(diffs['spl'], 3, True)} | {_ci(diffs['stale_time_s'], 1, True)} |"
        lines.append(row + f" {visited:.0%} |")
        summary[arm] = entry
    lines.append("")
    return lines, {"reference": reference, "arms": _json(summary)}


def _paired(records: Sequence[Record], reference: Sequence[Record], field: str) -> Interval:
    """Mean of ``field`` minus the reference's over the queries both ran, bootstrapped over episodes."""
    theirs = {(*episode_key(r), int(r["query_index"])): r for r in reference}
    groups: dict[EpisodeKey, list[float]] = defaultdict(list)
    for r in records:
        other = theirs.get((*episode_key(r), int(r["query_index"])))
        if other is not None:
            groups[episode_key(r)].append(float(r[field]) - float(other[field]))
    return cluster_bootstrap(list(groups.values()))


def _ci(i: Interval, digits: int = 3, signed: bool = False) -> str:
    if math.isnan(i.value):
        return "n/a"
    sign = "+" if signed else ""
    return f"{i.value:{sign}.{digits}f} [{i.low:{sign}.{digits}f}, {i.high:{sign}.{digits}f}]"


def _json(tree: Any) -> Any:
    if isinstance(tree, Interval):
        return {"value": tree.value, "low": tree.low, "high": tree.high}
    if isinstance(tree, dict):
        return {k: _json(v) for k, v in tree.items()}
    return tree
