"""The report's paired section: SR and SPL per arm with 95 % intervals, each arm's paired difference to
the reference arm (``sage``) with its interval and the queries won and lost, and SPL per query position.

Kept apart from ``report.py`` because it is the part a reader uses to decide whether a difference is real;
the statistics themselves live in :mod:`sage.evaluation.paired`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from .figures import save_figure
from .metrics import Record
from .paired import Interval, arm_interval, episode_key, paired_comparisons, reference_arm, spl_by_position

FEW_EPISODES = 20
"""Below this many episodes the report warns that its bootstrap intervals understate the uncertainty."""


def paired_section(
    arms: Mapping[str, Sequence[Record]], out: Path, configured: str | None = None
) -> tuple[list[str], dict[str, Any]]:
    """Markdown lines and the JSON: the reference arm's name (``configured``, else :func:`reference_arm`'s
    default) and, per arm, ``sr_ci`` and ``spl_ci``, ``spl_by_query_position`` and (except for the
    reference) ``paired_to_reference``."""
    reference = reference_arm(list(arms), configured)
    comparisons = {c.arm: c for c in paired_comparisons(arms, reference)}
    positions = {a: spl_by_position(rs) for a, rs in arms.items()}
    per_arm: dict[str, Any] = {}
    lines = [
        "## Paired comparison",
        "",
        f"Every arm ran the same episodes, so each is compared with `{reference}` query by query. Intervals are "
        "95 % percentile intervals of a bootstrap over episodes (an episode's queries are drawn together, since "
        "they share the memory). *won / lost*: queries this arm succeeded at and the reference failed, and the "
        "reverse; *p*: exact McNemar test on those. **A difference whose interval includes 0 is not shown by "
        "this run.**",
        "",
        f"| arm | SR [95 % CI] | SPL [95 % CI] | SR - {reference} | SPL - {reference} | won / lost | p |",
        "|---|---|---|---|---|---|---|",
    ]
    for arm, records in arms.items():
        sr, spl = arm_interval(records, "success"), arm_interval(records, "spl")
        entry: dict[str, Any] = {
            "sr_ci": interval_json(sr),
            "spl_ci": interval_json(spl),
            "spl_by_query_position": [interval_json(i) for i in positions[arm]],
        }
        row = f"| {arm} | {ci_text(sr)} | {ci_text(spl)} |"
        c = comparisons.get(arm)
        if c is None:
            row += " reference | reference | | |"
        else:
            entry["paired_to_reference"] = c.to_json()
            row += (
                f" {ci_text(c.sr_difference, signed=True)} | {ci_text(c.spl_difference, signed=True)} | "
                f"{c.success.won} / {c.success.lost} | {c.success.p_value:.3f} |"
            )
        per_arm[arm] = entry
        lines.append(row)
    _plot_positions(positions, out / "spl_by_position.png")
    episodes = len({episode_key(r) for r in arms[reference]})
    if episodes < FEW_EPISODES:
        lines += [
            "",
            f"With {episodes} episodes a bootstrap over episodes can only recombine {episodes} values: its "
            "intervals are too narrow and some collapse to a point. Read them as a lower bound on the uncertainty.",
        ]
    lines += [
        "",
        "SPL of the k-th query of an episode (later queries can reuse what the earlier ones saw):",
        "",
        "![SPL per query position](spl_by_position.png)",
        "",
    ]
    return lines, {"reference": reference, "arms": per_arm}


def _plot_positions(positions: Mapping[str, Sequence[Interval]], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    width = 0.8 / max(1, len(positions))
    for i, (arm, intervals) in enumerate(positions.items()):
        x = np.arange(len(intervals)) + (i - (len(positions) - 1) / 2) * width
        values = np.array([v.value for v in intervals])
        err = np.array([values - [v.low for v in intervals], [v.high for v in intervals] - values])
        ax.errorbar(x, values, yerr=err, fmt="o", capsize=3, markersize=4, label=arm)
    ax.set_xlabel("query position in the episode")
    ax.set_ylabel("SPL (mean, 95 % CI)")
    ax.set_ylim(0, 1.05)
    ax.set_xticks(range(max((len(v) for v in positions.values()), default=0)))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    save_figure(fig, path)


def ci_text(i: Interval, signed: bool = False, digits: int = 3) -> str:
    """``value [low, high]`` with ``digits`` decimals (a sign on each with ``signed``)."""
    fmt = f"+.{digits}f" if signed else f".{digits}f"
    return f"{i.value:{fmt}} [{i.low:{fmt}}, {i.high:{fmt}}]"


def interval_json(i: Interval) -> dict[str, float]:
    return {"value": i.value, "low": i.low, "high": i.high}
