"""``sage perception calibrate``: the sim detector's per-query figures beside the thesis's, and per-view
statistics of the sim scorer and sim detector.

Two parts, on generated scenes whose seeds lie outside both evaluation splits (the defaults start at
``CALIBRATION_SEED``; seeds of ``dev`` or ``test`` are refused, so nothing is tuned on them):

- :mod:`.queries`: search-like tours (:mod:`.tours`) with every scene category as a prompt, the
  detector's tracks formed by the coordinator's tracker, and per query the share of tracks peaking at
  or above τ 0.5 / 0.6 / 0.8, next to thesis table 14's detector-only row (the calibration target);
- :mod:`.views`: random views, detection rates and confidences by instance class and distance, and the
  scorer's similarity with and without a target in view.

Plots go to ``--out`` (docs/img by default); ``--json`` prints the summary.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from .views import CLASSES, Samples, gather, plot, summarise

__all__ = [
    "CALIBRATION_SEED",
    "CLASSES",
    "Samples",
    "add_commands",
    "gather",
    "plot",
    "scene_seeds",
    "summarise",
]

CALIBRATION_SEED = 5000
"""First calibration scene seed: clear of the dev (1000 to 1019) and test (2000 to 2049) splits."""


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``calibrate`` under ``sage perception``."""
    parser = subparsers.add_parser(
        "calibrate",
        help="per-query calibration of the sim detector against the thesis, and per-view statistics",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--out", type=Path, default=Path("docs/img"), help="folder for the plots")
    parser.add_argument("--scenes", type=int, default=20, help="generated scenes, seeds from --seed on")
    parser.add_argument("--tours", type=int, default=2, help="search-like tours per scene (per-query part)")
    parser.add_argument(
        "--views", type=int, default=15, help="random views per scene (per-view part; 0: skip)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=CALIBRATION_SEED,
        help="first scene seed (outside the evaluation splits); also seeds tours and views",
    )
    parser.add_argument(
        "--similar-cosine",
        type=float,
        default=0.55,
        help="prompt-category text cosine from which a non-target counts as a similar distractor",
    )
    parser.set_defaults(func=cmd_calibrate)


def scene_seeds(first: int, count: int) -> list[int]:
    """``count`` seeds from ``first`` on; ValueError naming the split if one is an evaluation scene."""
    from sage.evaluation.config import SPLITS

    seeds = list(range(first, first + count))
    for name, split in SPLITS.items():
        clash = sorted(set(seeds) & set(split))
        if clash:
            raise ValueError(
                f"scene seeds {clash[0]}..{clash[-1]} belong to the {name} split; calibrate on other "
                f"scenes (--seed {CALIBRATION_SEED})"
            )
    return seeds


def cmd_calibrate(args: argparse.Namespace) -> int:
    """Run both parts, draw the plots, print the summary."""
    from tqdm import tqdm

    from . import queries

    if args.scenes < 1 or args.tours < 1 or args.views < 0:
        raise ValueError("--scenes and --tours must be at least 1 and --views at least 0")
    seeds = scene_seeds(args.seed, args.scenes)  # the CLI turns its ValueError into a usage error
    args.out.mkdir(parents=True, exist_ok=True)
    with tqdm(total=len(seeds) * args.tours, desc="tours", unit="tour") as progress:
        outcomes = queries.simulate(seeds, args.tours, args.seed, progress.update)
    summary: dict[str, Any] = queries.summarise(outcomes)
    plots = [queries.plot_peaks(outcomes, args.out / "detector_per_query.png")]
    if args.views:
        samples = gather(seeds, args.views, args.seed, args.similar_cosine)
        summary.update(summarise(samples))
        plots.extend(plot(samples, args.out))
    summary["settings"] = {
        "scene_seeds": [seeds[0], seeds[-1]],
        "tours_per_scene": args.tours,
        "views_per_scene": args.views,
        "seed": args.seed,
        "similar_cosine": args.similar_cosine,
    }
    summary["plots"] = [str(p) for p in plots]
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    return 0


def format_summary(summary: dict[str, Any]) -> str:
    """A short human-readable version of the summary."""
    per_query = summary["per_query"]
    lines = ["sim detector per query (thesis table 14, detector only, in brackets):"]
    for condition, what in (
        ("target_observed", "target observed, its track peaks >= tau"),
        ("target_never_seen", "target never seen, another track peaks >= tau"),
    ):
        entry = per_query[condition]
        rates = ", ".join(
            f"{tau}: {entry['peak_rate'][tau]:.2f} ({entry['thesis'][tau]:.2f})" for tau in entry["thesis"]
        )
        ok = "within" if entry["within_tolerance"] else "OUTSIDE"
        lines.append(f"  {what}: {rates}  [{entry['queries']} queries, {ok} +-{per_query['tolerance']}]")
    lines.append("  fusion rows: not computed here (" + summary["fusion_validation"]["why"] + ")")
    if "frames" in summary:
        lines.append(f"{summary['frames']} random views")
        for kind in CLASSES:
            entry = summary["detector"][kind]
            if entry["instances"]:
                lines.append(
                    f"detector {kind:9s}: {entry['instances']:6d} instance views, detected "
                    f"{entry['detection_rate']:.1%}, >= 0.6 {entry['above_soft_threshold_rate']:.1%}, "
                    f">= 0.8 {entry['above_hard_threshold_rate']:.1%}"
                )
        lines.append(
            f"detector hallucinations per call: {summary['detector']['hallucinations_per_call']:.3f}"
        )
        scorer = summary["scorer"]
        lines.append(
            f"scorer median: target in view {scorer['median_when_target_visible']:.3f}, "
            f"not in view {scorer['median_when_target_not_visible']:.3f}, "
            f"Spearman vs distance {scorer['spearman_similarity_vs_distance']:.2f} "
            f"(median within one scene and prompt {scorer['spearman_per_scene_prompt_median']:.2f})"
        )
    lines.append("plots: " + ", ".join(summary["plots"]))
    return "\n".join(lines)
