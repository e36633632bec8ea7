"""``sage eval report RUN``: a Markdown report with tables and plots, recomputed from the run's files.

Sections: provenance and throughput; SR and SPL per arm (plain means, and median with IQR over
per-episode means, thesis eq. 42) for both success definitions; the paired comparison with the ``sage`` arm
(bootstrap intervals over episodes, queries won and lost, SPL per query position: ``report_paired.py``);
time to find and total path of fleet arms (E7: ``report_fleet.py``); curves over swept parameters (E2 beta,
E3 top-k); failure modes; detection confusion matrices (thesis table 12) at tau 0.5, 0.6, 0.8 and
precision-recall curves (E4); per-stage latency, implied rates and memory (E5); example trajectories
against the shortest path. Every number comes from the simulator's sensor models, and the report says so.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from sage.runner import stage_rates
from sage.scenes.drawing import top_down_figure
from sage.scenes.generator import generate_scene
from sage.services.sim.core import SimCore
from sage.stack import StackConfig

from .config import EvalConfig, expand_arms
from .figures import save_figure
from .metrics import (
    FAILURE_MODES,
    LABELS,
    ArmSummary,
    Label,
    Record,
    component_time,
    confusion,
    detection_scores,
    fp_target_never_seen,
    group_by_arm,
    online_label,
    posthoc_label,
    pr_curve,
    stage_latency,
    summarize_arm,
)
from .paths import any_angle_path
from .report_fleet import fleet_section
from .report_paired import paired_section
from .results import ResultStore, finite_json, read_run_json
from .stale import changing_homes_section
from .success_region import success_region

REPORT_FILE = "report.md"
CONFUSION_THRESHOLDS = (0.5, 0.6, 0.8)
LABEL_TEXT = (
    "All numbers are **results of the simulator's sensor models** (DESIGN.md section 5.3): they show how the "
    "method behaves in the built-in simulator, not how BLIP-2, YOLO-E or OpenFusion would perform."
)
RATE_OF_STAGE = {
    "sim.render_rgbd": "camera",
    "scorer.score": "scorer",
    "detector.detect": "detector",
    "memory.integrate": "memory",
    "coordinator.tick": "coordinator",
    "coordinator.on_occupancy": "map",
}


def write_report(run_dir: Path, out_dir: Path | None = None) -> tuple[Path, dict[str, Any]]:
    """Write ``report.md`` and its PNG figures for the run in ``run_dir``; returns the path and a summary."""
    info = read_run_json(run_dir)
    if info is None:
        raise ValueError(f"{run_dir} holds no run.json: not a run directory")
    records = ResultStore(run_dir).load()
    if not records:
        raise ValueError(f"{run_dir} holds no results yet")
    out = out_dir or run_dir
    out.mkdir(parents=True, exist_ok=True)
    config = EvalConfig.model_validate(info["config"])
    arms = group_by_arm(records, [a.name for a in expand_arms(config.arms)])
    summaries = {a: summarize_arm(a, rs) for a, rs in arms.items()}
    perceiving = {a: rs for a, rs in arms.items() if info["arms"].get(a, {}).get("policy") != "oracle"}

    lines = _header(info, config, records)
    lines += _navigation(summaries, out)
    paired_lines, paired = paired_section(arms, out, config.reference_arm)
    lines += paired_lines
    fleet_lines, fleet = fleet_section(arms, config.time_limit_s, out, config.reference_arm)
    lines += fleet_lines
    lines += _sweeps(config, summaries, out)
    lines += _failures(summaries, out)
    changing_lines, changing = changing_homes_section(arms, config.reference_arm)
    lines += changing_lines
    detection = _detection(perceiving, out) if perceiving else {}
    lines += detection.pop("lines", [])
    lines += _latency(perceiving, info)
    lines += _trajectories(records, info, config, out)
    path = out / REPORT_FILE
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    summary = {
        "run": str(run_dir),
        "arms": {a: {**s.to_json(), **paired["arms"][a]} for a, s in summaries.items()},
        "reference_arm": paired["reference"],
        "detection": detection,
        "latency": stage_latency(records),
        **({"changing_homes": changing} if changing else {}),
        **({"fleet": fleet} if fleet else {}),
    }
    return path, finite_json(summary)


# ------------------------------------------------------------------------------ sections


def _header(info: Mapping[str, Any], config: EvalConfig, records: Sequence[Record]) -> list[str]:
    sessions = info.get("sessions", [])
    wall = sum(float(s.get("wall_s", 0.0)) for s in sessions)
    queries = sum(int(s.get("queries_written", 0)) for s in sessions)
    episodes = len({r["episode"] for r in records})
    lines = [
        f"# Evaluation report: {config.name}",
        "",
        config.description,
        "",
        LABEL_TEXT,
        "",
        f"- code version: `{info.get('sessions', [{}])[-1].get('code_version', 'unknown')}`; config digest "
        f"`{str(info.get('config_digest', ''))[:12]}`",
        f"- split `{config.split}`, scene seeds {_seed_list(config.scene_seeds)}, {config.starts_per_scene} start "
        f"pose(s) per scene (sim seeds 0..{config.starts_per_scene - 1}), {config.queries_per_episode} queries per "
        f"episode drawn with seed {config.query_seed}, time limit {config.time_limit_s:.0f} s (sim time)",
        f"- results: {len(records)} queries in {episodes} episodes; {len(sessions)} session(s), {wall / 60:.1f} min "
        f"wall time, {queries} queries written; machine: {info.get('machine', {}).get('cpu_count')} CPUs "
        f"({info.get('machine', {}).get('platform', '')})",
        "",
    ]
    for s in sessions:
        lines.append(
            f"  - session {s.get('started')}: {s.get('workers')} workers, {s.get('episodes_run')} episodes, "
            f"{s.get('queries_written')} queries, {float(s.get('wall_s', 0)) / 60:.1f} min, "
            f"{float(s.get('episodes_per_hour', 0)):.1f} episodes/h, "
            f"{float(s.get('five_query_episodes_per_hour', 0)):.1f} five-query episodes/h, "
            f"{float(s.get('sim_s_per_wall_s', 0)):.2f} sim s per wall s"
            + (" (interrupted)" if s.get("interrupted") else "")
        )
    return [*lines, ""]


def _navigation(summaries: Mapping[str, ArmSummary], out: Path) -> list[str]:
    lines = [
        "## Success rate and SPL",
        "",
        "Standard success: declared found, within 1.0 m of a target instance, the instance visible in the "
        "final frame. Thesis success: declared found (correct termination; a timeout is no success) with "
        "a target instance visible in the final frame, wherever the robot stands. SPL (eq. 41) uses the "
        "any-angle shortest path to the nearest cell from which success is possible. *Mean*: over all "
        "queries; *median [IQR]*: over per-episode means (eq. 42); *p < l*: queries whose executed path "
        "is shorter than the shortest one (their l / max(l, p) is capped at 1).",
        "",
        "| arm | episodes | queries | SR mean | SR median [IQR] | SPL mean | SPL median [IQR] | SR (thesis) | "
        "SPL (thesis) | path (m) | time (s) | p < l |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries.values():
        lines.append(
            f"| {s.arm} | {s.episodes} | {s.queries} | {s.sr:.3f} | {_spread(s.sr_episodes)} | {s.spl:.3f} | "
            f"{_spread(s.spl_episodes)} | {s.sr_thesis:.3f} | {s.spl_thesis:.3f} | {s.mean_path_m:.1f} | "
            f"{s.mean_sim_time_s:.0f} | {s.path_below_shortest} |"
        )
    _plot_sr_spl(summaries, out / "sr_spl.png")
    return [*lines, "", "![SR and SPL per arm](sr_spl.png)", ""]


def _sweeps(config: EvalConfig, summaries: Mapping[str, ArmSummary], out: Path) -> list[str]:
    lines: list[str] = []
    for arm in config.arms:
        numeric = [k for k, v in arm.sweep.items() if all(isinstance(x, int | float) for x in v)]
        if not numeric:
            continue
        x_key = numeric[-1]
        others = [k for k in arm.sweep if k != x_key]
        figure = f"sweep_{arm.name}_{x_key.rsplit('.', 1)[-1]}.png"
        series: dict[str, list[tuple[float, ArmSummary]]] = {}
        for expanded in expand_arms([arm]):
            if expanded.name not in summaries:
                continue
            label = ", ".join(f"{k.rsplit('.', 1)[-1]}={expanded.overrides[k]}" for k in others) or arm.name
            series.setdefault(label, []).append((float(expanded.overrides[x_key]), summaries[expanded.name]))
        if not series:
            continue
        _plot_sweep(series, x_key.rsplit(".", 1)[-1], out / figure)
        lines += [
            f"## Sweep of `{x_key}` ({arm.name})",
            "",
            f"Median over episodes with the IQR as a band; dots are plain means. ![sweep]({figure})",
            "",
        ]
    return lines


def _failures(summaries: Mapping[str, ArmSummary], out: Path) -> list[str]:
    lines = [
        "## Failure modes",
        "",
        "Share of all queries of each arm (thesis section 5.1 categories).",
        "",
        "| arm | " + " | ".join(m.replace("_", " ") for m in FAILURE_MODES) + " |",
        "|---|" + "---|" * len(FAILURE_MODES),
    ]
    for s in summaries.values():
        lines.append(
            f"| {s.arm} | "
            + " | ".join(f"{s.failure_modes[m] / s.queries:.1%}" for m in FAILURE_MODES)
            + " |"
        )
    _plot_failures(summaries, out / "failure_modes.png")
    return [*lines, "", "![failure modes](failure_modes.png)", ""]


def _detection(arms: Mapping[str, Sequence[Record]], out: Path) -> dict[str, Any]:
    lines = [
        "## Detection fusion: confusion matrices and precision-recall",
        "",
        "Thesis table 12 per query, post hoc at threshold tau, replaying the robot's own commitment rule "
        "on each track's recorded s_fused: a track counts once it stayed at or above the candidate "
        "threshold (the run's soft threshold, at most tau) for the sustain time and was then observed at "
        "or above tau. **TP** the first such track is a target instance, **FP** it is another object or a "
        "hallucination, **FN** none although the target was observed, **TN** none and the target was "
        "never observed. *Online* labels come from the run's own outcome at its confirmation threshold "
        "(TP success, FP stopped at a wrong object, FN ignored target, TN the neutral cases). Precision, "
        "recall, F1 and FPR are eqs. 43 to 46. *FPR (all)* is FP / (FP + TN) over all queries, so a wrong "
        "object committed while the target was in view counts and TN can be 0; *FPR (unseen)* counts only "
        "the FP of queries whose target was never observed, the thesis's false-commit rate under "
        "non-observability.",
        "",
        "| arm | tau | P | R | F1 | FPR (all) | FPR (unseen) | TP | FP | FN | TN | FP unseen |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    table: dict[str, Any] = {}
    for arm, records in arms.items():
        labelers: list[tuple[str, Callable[[Record], Label]]] = [
            (f"{tau:.1f}", functools.partial(posthoc_label, tau=tau)) for tau in CONFUSION_THRESHOLDS
        ]
        labelers.append(("online", online_label))
        table[arm] = {}
        for tau_label, label in labelers:
            counts = confusion(label(r) for r in records)
            unseen = fp_target_never_seen(records, label)
            sc = detection_scores(counts, unseen)
            entry: dict[str, float] = {**asdict(sc)}
            entry.update({str(k): float(v) for k, v in counts.items()})
            entry["FP_never_seen"] = float(unseen)
            table[arm][tau_label] = entry
            lines.append(
                f"| {arm} | {tau_label} | {_num(sc.precision)} | {_num(sc.recall)} | {_num(sc.f1)} | "
                f"{_num(sc.fpr)} | {_num(sc.fpr_never_seen)} | "
                + " | ".join(str(counts[k]) for k in LABELS)
                + f" | {unseen} |"
            )
    curves = {arm: pr_curve(records) for arm, records in arms.items()}
    _plot_pr(curves, out / "pr_curves.png")
    _plot_confusion(arms, out / "confusion.png")
    lines += [
        "",
        "![precision-recall curves](pr_curves.png)",
        "",
        "![confusion matrices at tau 0.8](confusion.png)",
        "",
    ]
    return {"lines": lines, "confusion": table, "pr_curves": curves}


def _latency(perceiving: Mapping[str, Sequence[Record]], info: Mapping[str, Any]) -> list[str]:
    timed = [r for rs in perceiving.values() for r in rs]
    if not timed:
        return []
    latency = stage_latency(timed)
    sim_s = sum(float(r["sim_time_s"]) for r in timed)
    timed_s = sum(s["total_s"] for s in latency.values())
    first_arm = next(iter(perceiving))
    rates = stage_rates(StackConfig.model_validate(info["arms"][first_arm]["stack"]))
    lines = [
        "## Loop rates, latency and memory per component (E5)",
        "",
        f"Wall-clock time of every stage call in the synchronous runner, {len(timed)} queries, "
        f"{sim_s:.0f} s of sim time; the timed stages took {timed_s:.0f} s ({timed_s / max(sim_s, 1e-9):.2f} s per "
        "sim second). *Max rate* is what one call at a time sustains (1 / mean latency); *configured* is "
        "the sim-time rate the services' configs give (of the first arm).",
        "",
        "| stage | calls | total (s) | share | mean (ms) | median (ms) | max rate (Hz) | configured (Hz) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for stage, s in latency.items():
        configured = rates.get(RATE_OF_STAGE.get(stage, ""), "")
        lines.append(
            f"| {stage} | {s['calls']} | {s['total_s']:.1f} | {s['share']:.1%} | {s['mean_ms']:.2f} | "
            f"{s['median_ms']:.2f} | {s['max_rate_hz']:.1f} | {configured} |"
        )
    per_component = component_time(latency)
    lines += [
        "",
        "Time per component: "
        + ", ".join(
            f"{c} {t:.0f} s ({t / max(timed_s, 1e-9):.0%})" for c, t in sorted(per_component.items())
        ),
        "",
        "The memory's own accounting after each query (`MemoryCore.stats()`: bytes held by the TSDF "
        "volume, semantic slots, regions and keyframe poses). Arms with memory *off* still integrate "
        "keyframes (the runner offers them) but never query them.",
        "",
        "| arm | memory | MB held (max) | TSDF blocks (max) | regions (max) | keyframes (max) |",
        "|---|---|---|---|---|---|",
    ]
    for arm, rs in perceiving.items():
        mem = [r["memory"] for r in rs if r.get("memory")]
        if mem:
            lines.append(
                f"| {arm} | {info['arms'].get(arm, {}).get('memory', '')} | "
                f"{max(m['bytes_held'] for m in mem) / 1e6:.0f} | {max(m['blocks_used'] for m in mem)} | "
                f"{max(m['regions'] for m in mem)} | {max(m['keyframes_integrated'] for m in mem)} |"
            )
    return [*lines, ""]


def _trajectories(
    records: Sequence[Record], info: Mapping[str, Any], config: EvalConfig, out: Path
) -> list[str]:
    picks = example_queries(records, info, config.example_trajectories)
    if not picks:
        return []
    lines = [
        "## Example trajectories",
        "",
        "The successful queries with the longest shortest paths, one per episode, of the first configured "
        "arm that perceives: executed path (red; start green, end square) against the shortest path "
        "(any-angle, blue, dashed).",
        "",
    ]
    for r in picks:
        stack = StackConfig.model_validate(info["arms"][r["arm"]]["stack"])
        scene = generate_scene(int(r["scene_seed"]))
        sim = SimCore(scene, stack.sim, int(r["start_index"]))
        start = (float(r["start_pose"][0]), float(r["start_pose"][1]))
        shortest, _ = any_angle_path(
            sim.ground_truth, success_region(sim, r.get("categories") or r["category"]).mask, start
        )
        figure = f"trajectory_{r['scene_seed']}_{r['start_index']}_{r['query_index']}_{_slug(r['arm'])}.png"
        fig = top_down_figure(scene, [tuple(p) for p in r["trajectory"]])
        if shortest:
            xs, ys = zip(*shortest, strict=True)
            fig.axes[0].plot(xs, ys, "--", color="#1f77b4", linewidth=1.5, zorder=7)
        fig.axes[0].set_title(
            f"{r['arm']}: '{r['category']}' in scene {r['scene_seed']}, SPL {r['spl']:.2f} "
            f"({r['path_length_m']:.1f} m vs {r['shortest_path_m']:.1f} m)"
        )
        fig.savefig(out / figure, dpi=90)
        plt.close(fig)
        lines += [f"![{r['arm']} {r['category']}]({figure})", ""]
    return lines


def example_queries(records: Sequence[Record], info: Mapping[str, Any], count: int) -> list[Record]:
    """Up to ``count`` successes of one arm (the first that is not the oracle), one per episode,
    longest shortest path first: the pictures where the policy had the most room to go wrong."""
    arms = list(group_by_arm(records, list(info["arms"])))
    perceiving = [a for a in arms if info["arms"].get(a, {}).get("policy") != "oracle"] or arms
    chosen = sorted(
        (r for r in records if r["arm"] == perceiving[0] and r["success"]),
        key=lambda r: -float(r["shortest_path_m"] or 0.0),
    )
    picks: list[Record] = []
    for r in chosen:
        if all(p["episode"] != r["episode"] for p in picks):
            picks.append(r)
    return picks[:count]


# ------------------------------------------------------------------------------ plots


def _plot_sr_spl(summaries: Mapping[str, ArmSummary], path: Path) -> None:
    names = list(summaries)
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(names) + 2), 3.8))
    for offset, metric, color in ((-0.2, "sr", "#1f77b4"), (0.2, "spl", "#ff7f0e")):
        spreads = [getattr(summaries[n], f"{metric}_episodes") for n in names]
        med = np.array([s.median for s in spreads])
        err = np.array([[s.median - s.q25 for s in spreads], [s.q75 - s.median for s in spreads]])
        ax.bar(
            x + offset, med, 0.38, yerr=err, capsize=3, color=color, label=f"{metric.upper()} median [IQR]"
        )
        ax.plot(x + offset, [getattr(summaries[n], metric) for n in names], "k.", markersize=6)
    ax.set_xticks(x, names, rotation=30, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("per-episode value")
    ax.legend(fontsize=8)
    ax.set_title("SR and SPL (bars: median over episodes, dots: mean over queries)", fontsize=9)
    save_figure(fig, path)


def _plot_sweep(series: Mapping[str, list[tuple[float, ArmSummary]]], x_label: str, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, metric in zip(axes, ("sr", "spl"), strict=True):
        for label, points in series.items():
            points = sorted(points, key=lambda p: p[0])
            xs = [p[0] for p in points]
            spreads = [getattr(p[1], f"{metric}_episodes") for p in points]
            (line,) = ax.plot(xs, [s.median for s in spreads], marker="o", label=label)
            ax.fill_between(
                xs, [s.q25 for s in spreads], [s.q75 for s in spreads], alpha=0.2, color=line.get_color()
            )
            ax.plot(xs, [getattr(p[1], metric) for p in points], ".", color=line.get_color())
        ax.set_xlabel(x_label)
        ax.set_ylabel(metric.upper())
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=8)
    save_figure(fig, path)


def _plot_failures(summaries: Mapping[str, ArmSummary], path: Path) -> None:
    names = list(summaries)
    fig, ax = plt.subplots(figsize=(max(5.0, 1.1 * len(names) + 2), 3.8))
    bottom = np.zeros(len(names))
    for mode in FAILURE_MODES:
        share = np.array([summaries[n].failure_modes[mode] / summaries[n].queries for n in names])
        ax.bar(names, share, bottom=bottom, label=mode.replace("_", " "))
        bottom += share
    ax.set_ylabel("share of queries")
    ax.set_ylim(0, 1.0)
    ax.tick_params(axis="x", labelrotation=30, labelsize=8)
    ax.legend(fontsize=7)
    save_figure(fig, path)


def _plot_pr(curves: Mapping[str, list[dict[str, float]]], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(5, 4))
    for (arm, rows), style in zip(curves.items(), itertools.cycle(("-", "--", "-.", ":")), strict=False):
        points = [
            (r["recall"], r["precision"])
            for r in rows
            if math.isfinite(r["precision"]) and math.isfinite(r["recall"])
        ]
        if points:
            ax.plot(*zip(*points, strict=True), style, marker=".", markersize=3, label=arm)
    ax.set_xlabel("recall")
    ax.set_ylabel("precision")
    ax.set_xlim(0, 1.02)
    ax.set_ylim(0, 1.02)
    ax.set_title("post-hoc sweep of tau from 0 to 1 (step 0.01)", fontsize=9)
    ax.legend(fontsize=7)
    save_figure(fig, path)


def _plot_confusion(arms: Mapping[str, Sequence[Record]], path: Path, tau: float = 0.8) -> None:
    fig, axes = plt.subplots(1, len(arms), figsize=(2.8 * len(arms), 2.9), squeeze=False)
    for ax, (arm, records) in zip(axes[0], arms.items(), strict=True):
        c = confusion(posthoc_label(r, tau) for r in records)
        grid = np.array([[c["TP"], c["FP"]], [c["FN"], c["TN"]]])
        ax.imshow(grid, cmap="Blues")
        for (i, j), v in np.ndenumerate(grid):
            color = "white" if v > grid.max() / 2 else "black"
            label = ("TP", "FP", "FN", "TN")[2 * i + j]
            ax.text(j, i, f"{label}\n{v}", ha="center", va="center", fontsize=9, color=color)
        ax.set_xticks([0, 1], ["target", "other / unseen"], fontsize=7)
        ax.set_yticks([0, 1], ["committed", "none committed"], fontsize=7)
        ax.set_title(f"{arm}\ntau {tau}", fontsize=8)
    save_figure(fig, path)


# ------------------------------------------------------------------------------ formatting


def _spread(s: Any) -> str:
    return f"{s.median:.3f} [{s.q25:.2f}, {s.q75:.2f}]" if math.isfinite(s.median) else "n/a"


def _num(value: float) -> str:
    return f"{value:.3f}" if math.isfinite(value) else "n/a"


def _seed_list(seeds: Sequence[int]) -> str:
    return (
        f"{seeds[0]}..{seeds[-1]}"
        if len(seeds) > 3 and list(seeds) == list(range(seeds[0], seeds[-1] + 1))
        else str(list(seeds))
    )


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in text)
