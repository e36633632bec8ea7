"""The report's fleet section (E7, issue 22): what a second and third robot buy, query by query.

An arm of N robots searches every query with N robots at once (:mod:`sage.fleet_runner`); its records
carry the field ``fleet`` (:func:`sage.evaluation.episode.fleet_json`). Two numbers per query decide
whether a fleet is worth it, each paired with the reference arm (the single robot) over the same
queries and given an interval from the bootstrap over episodes (:mod:`.paired`):

* **time to find**: sim seconds from the query's start until a robot confirmed the right target; a
  query not found counts as the time limit (censored there, so a lower mean can also come from more
  successes);
* **total path**: metres driven by all robots together during the query (the cost side of the fleet).

The speed-up is the ratio of the reference's mean time to find to the arm's (above 1: faster), with its
own interval; N robots finding N times faster would be perfect scaling, which a shared home rarely
allows (the robots start in one region and the first queries' frontiers are shared).
"""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from sage.scenes.drawing import top_down_figure
from sage.scenes.generator import generate_scene

from .figures import save_figure
from .metrics import Record
from .paired import (
    Interval,
    arm_interval,
    by_position,
    matched_queries,
    paired_difference,
    paired_ratio,
    reference_arm,
)
from .report_paired import ci_text, interval_json


def time_to_find_s(record: Record, time_limit_s: float) -> float:
    """Sim seconds until the right target was confirmed; the time limit when the query failed.

    A query succeeds only on the confirming robot's stop, and its judged run ends at that confirmation,
    so the record's ``sim_time_s`` is the time to find for one robot and for a fleet alike."""
    return float(record["sim_time_s"]) if record["success"] else time_limit_s


def total_path_m(record: Record) -> float:
    """Metres driven by every robot during the query (one robot: its own path)."""
    fleet = record.get("fleet")
    return float(fleet["total_path_length_m"]) if fleet else float(record["path_length_m"])


def finder_of(record: Record) -> str:
    """The robot whose confirmation ended the query (right or wrong target), ``none`` when none did."""
    fleet = record.get("fleet")
    if fleet:
        return str(fleet["finder"] or "none")
    return "robot0" if record["outcome"] == "found" else "none"


def robots_of(record: Record) -> int:
    fleet = record.get("fleet")
    return len(fleet["robots"]) if fleet else 1


def fleet_section(
    arms: Mapping[str, Sequence[Record]], time_limit_s: float, out: Path, configured: str | None = None
) -> tuple[list[str], dict[str, Any]]:
    """Markdown lines and JSON of the fleet section; nothing when no arm ran more than one robot."""
    if not any(robots_of(r) > 1 for records in arms.values() for r in records):
        return [], {}
    reference = reference_arm(list(arms), configured)

    def find(record: Record) -> float:
        return time_to_find_s(record, time_limit_s)

    lines = [
        "## Fleet: time to find and total path",
        "",
        f"Each arm's robots searched every query at once from one start region, sharing one memory; each is "
        f"paired with `{reference}` query by query. *Time to find*: sim seconds until a robot confirmed the right "
        f"target, a failed query counted as the time limit ({time_limit_s:g} s). *Total path*: metres driven by all "
        "robots during the query. *Speed-up*: the reference's mean time to find over the arm's. Intervals: 95 %, "
        "bootstrap over episodes. **A difference whose interval includes 0 (a speed-up whose interval includes 1) "
        "is not shown by this run.**",
        "",
        f"| arm | robots | time to find (s) | total path (m) | time - {reference} | path - {reference} | speed-up |",
        "|---|---|---|---|---|---|---|",
    ]
    per_arm: dict[str, Any] = {}
    for arm, records in arms.items():
        time, path = arm_interval(records, find), arm_interval(records, total_path_m)
        robots = max((robots_of(r) for r in records), default=1)
        entry: dict[str, Any] = {
            "robots": robots,
            "time_to_find_s": interval_json(time),
            "median_time_to_find_s": float(np.median([find(r) for r in records])),
            "total_path_m": interval_json(path),
            "finders": dict(Counter(finder_of(r) for r in records)),
            "time_to_find_by_query_position": [interval_json(i) for i in by_position(records, find)],
        }
        row = f"| {arm} | {robots} | {ci_text(time, digits=1)} | {ci_text(path, digits=1)} |"
        if arm == reference:
            row += " reference | reference | |"
        else:
            matched = matched_queries(arm, records, reference, arms[reference])
            dt, dp = paired_difference(matched, find), paired_difference(matched, total_path_m)
            speed = paired_ratio(matched, find)
            entry |= {
                "time_to_find_difference_s": interval_json(dt),
                "total_path_difference_m": interval_json(dp),
                "speed_up": interval_json(speed),
            }
            row += (
                f" {ci_text(dt, signed=True, digits=1)} | {ci_text(dp, signed=True, digits=1)} |"
                f" {ci_text(speed, digits=2)} |"
            )
        per_arm[arm] = entry
        lines.append(row)
    lines += [
        "",
        "Mean time to find (s) of the k-th query of an episode (later queries can use the memory):",
        "",
    ]
    lines += [
        f"- `{arm}`: " + " / ".join(f"{i['value']:.1f}" for i in e["time_to_find_by_query_position"])
        for arm, e in per_arm.items()
    ]
    lines += [
        "",
        "Which robot's confirmation ended the query (right or wrong target; the judged stop), per arm:",
        "",
    ]
    lines += [
        f"- `{arm}`: " + ", ".join(f"{k} {v}" for k, v in sorted(e["finders"].items()))
        for arm, e in per_arm.items()
    ]
    _plot_fleet(per_arm, out / "fleet.png")
    lines += ["", "![Time to find and total path per arm](fleet.png)", ""]
    lines += _example(arms, reference, time_limit_s, out)
    return lines, {"reference": reference, "arms": per_arm}


ROBOT_COLOURS = ("#d62728", "#1f77b4", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2")


def _example(
    arms: Mapping[str, Sequence[Record]], reference: str, time_limit_s: float, out: Path
) -> list[str]:
    """The query where the largest fleet saved the most time against the reference, every robot's path
    drawn over the home (the reference's in grey): where splitting the search showed, if it did."""
    fleets = [a for a in arms if a != reference and any(robots_of(r) > 1 for r in arms[a])]
    if not fleets:
        return []
    arm = max(fleets, key=lambda a: max(robots_of(r) for r in arms[a]))
    matched = [(m, r) for m, r in matched_queries(arm, arms[arm], reference, arms[reference]) if m["success"]]
    if not matched:
        return []
    mine, ref = max(
        matched,
        key=lambda pair: time_to_find_s(pair[1], time_limit_s) - time_to_find_s(pair[0], time_limit_s),
    )
    fig = top_down_figure(generate_scene(int(mine["scene_seed"])))
    ax = fig.axes[0]
    xs, ys = zip(*ref["trajectory"], strict=True)
    ax.plot(xs, ys, color="#7f7f7f", linewidth=2.5, alpha=0.6, zorder=7, label=f"{reference} (alone)")
    for colour, (robot, run) in zip(itertools.cycle(ROBOT_COLOURS), mine["fleet"]["robots"].items()):
        xs, ys = zip(*run["trajectory"], strict=True)
        ax.plot(xs, ys, color=colour, linewidth=1.5, zorder=8, label=f"{robot}: {run['outcome']}")
        ax.plot(xs[0], ys[0], "o", color=colour, markersize=6, zorder=9)
        ax.plot(xs[-1], ys[-1], "s", color=colour, markersize=6, zorder=9)
    ax.legend(fontsize=7, loc="best", framealpha=0.85)
    ax.set_title(
        f"{arm}: '{mine['category']}' in scene {mine['scene_seed']}, query {mine['query_index']}: found in "
        f"{time_to_find_s(mine, time_limit_s):.0f} s against {time_to_find_s(ref, time_limit_s):.0f} s alone"
    )
    name = f"fleet_example_{mine['scene_seed']}_{mine['query_index']}.png"
    save_figure(fig, out / name)
    return [
        f"Where `{arm}` saved the most time: each robot's path (start circle, end square) and the reference's "
        "(grey).",
        "",
        f"![fleet example]({name})",
        "",
    ]


def _plot_fleet(per_arm: Mapping[str, Mapping[str, Any]], path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 3.4))
    names = list(per_arm)
    for ax, key, label in zip(
        axes,
        ("time_to_find_s", "total_path_m"),
        ("time to find (s, mean, 95 % CI)", "total path (m, mean, 95 % CI)"),
        strict=True,
    ):
        values = [Interval(**per_arm[a][key]) for a in names]
        mid = np.array([v.value for v in values])
        err = np.array([mid - [v.low for v in values], [v.high for v in values] - mid])
        ax.bar(range(len(names)), mid, yerr=err, capsize=4, color="tab:blue", alpha=0.8)
        ax.set_xticks(range(len(names)), names, rotation=20, ha="right", fontsize=8)
        ax.set_ylabel(label)
    save_figure(fig, path)
