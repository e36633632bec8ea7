"""Per-view statistics of the sim scorer and sim detector over random views of generated scenes.

The sensor models of DESIGN.md 5.3 are only useful if their outputs look like a real detector's and a
real BLIP-2's: confident on true targets, sometimes fooled by similar categories, rarely by unrelated
ones, and a scorer whose similarity rises as the robot nears a target. This module renders random
views of generated scenes (half of them turned toward a random object, so that objects are seen at
all distances), runs both sim backends with every category of the scene as the prompt, and reports:

- detector: detection rate and confidence distribution of visible instances that are the target, a
  similar distractor (text cosine with the prompt at or above ``similar_cosine``) or unrelated;
  detection rate of targets against distance; hallucinations per frame;
- scorer: similarity against the distance from the camera to the nearest target instance, split by
  whether a target is in view.

These are properties of the sensor models, not measurements of BLIP-2 or YOLO-E. The per-query
figures that the detector is calibrated on are :mod:`.queries`'.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

CLASSES = ("target", "similar", "unrelated")
DISTANCE_EDGES_M = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 12.0)
SOFT_THRESHOLD, HARD_THRESHOLD = 0.6, 0.8  # DESIGN.md section 6: candidate and confirmation


@dataclass
class Samples:
    """Raw per-instance and per-frame records gathered over the views."""

    instance_class: list[str] = field(default_factory=list)
    instance_detected: list[bool] = field(default_factory=list)
    instance_confidence: list[float] = field(default_factory=list)
    instance_distance_m: list[float] = field(default_factory=list)
    hallucinations: int = 0
    detector_calls: int = 0
    scorer_value: list[float] = field(default_factory=list)
    scorer_distance_m: list[float] = field(default_factory=list)
    scorer_target_visible: list[bool] = field(default_factory=list)
    scorer_prompt: list[str] = field(default_factory=list)
    frames: int = 0
    room_elsewhere: int = 0
    """Frames whose room context (the room the view mostly shows) is not the room of the camera."""


def gather(scene_seeds: Sequence[int], views: int, seed: int, similar_cosine: float) -> Samples:
    """Render views, run both sim backends with each scene category as the prompt, record outcomes."""
    from tqdm import tqdm

    from sage.common.text_encoder import shared_text_encoder
    from sage.scenes.generator import generate_scene
    from sage.services.detector.backend_sim import SimDetectorBackend
    from sage.services.detector.config import DetectorConfig
    from sage.services.scorer.config import ScorerConfig
    from sage.services.scorer.core import SCORER_BACKENDS, ScorerCore
    from sage.services.sim.config import SimConfig
    from sage.services.sim.core import SimCore

    encoder = shared_text_encoder()
    scorer_config, detector_config = ScorerConfig(), DetectorConfig()
    scorer = ScorerCore(scorer_config, SCORER_BACKENDS.build(scorer_config))
    detector = SimDetectorBackend(
        detector_config.sim,
        detector_config.conf_threshold,
        detector_config.max_detections,
        detector_config.depth_max_m,
        encoder,
    )
    rng = np.random.default_rng(seed)
    samples = Samples()
    seq = 0
    progress = tqdm(total=len(scene_seeds) * views, desc="views", unit="view")
    for scene_seed in scene_seeds:
        scene = generate_scene(scene_seed)
        sim = SimCore(scene, SimConfig(), scene_seed)
        prompts = scene.categories()
        index = {category: i for i, category in enumerate(prompts)}
        embeddings = encoder.encode(prompts)
        cosine = embeddings @ embeddings.T
        centroids = {
            c: np.array([i.centroid_xyz[:2] for i in sim.ground_truth.instances_of(c)]) for c in prompts
        }
        objects = np.array([o.centroid_xyz[:2] for o in sim.ground_truth.instances.values()])
        for _ in range(views):
            sim.reset()
            x, y, _ = sim.base_pose()
            if rng.random() < 0.5 and len(objects):
                near = objects[np.linalg.norm(objects - (x, y), axis=1) < 8.0]
                if len(near):
                    tx, ty = near[rng.integers(len(near))]
                    sim.reset((x, y, math.atan2(ty - y, tx - x)))
            obs = sim.render_rgbd()
            truth = obs.truth()
            samples.frames += 1
            camera_xy = obs.T_map_cam[:2, 3]
            here = sim.ground_truth.room_at(float(camera_xy[0]), float(camera_xy[1]))
            samples.room_elsewhere += int(obs.room_type != ("" if here is None else here.room_type))
            visible_categories = set(truth.categories.values())
            for start in range(0, len(prompts), scorer_config.max_prompts):
                chunk = prompts[start : start + scorer_config.max_prompts]
                values = scorer.score(obs.rgb, chunk, truth)
                for prompt, value in zip(chunk, values, strict=True):
                    samples.scorer_value.append(float(value))
                    samples.scorer_distance_m.append(
                        float(np.linalg.norm(centroids[prompt] - camera_xy, axis=1).min())
                    )
                    samples.scorer_target_visible.append(prompt in visible_categories)
                    samples.scorer_prompt.append(f"{scene_seed}:{prompt}")
            distances = _instance_distances(obs.depth, obs.instance_ids, truth.categories)
            view = detector.view(obs.depth, truth)  # what every prompt shares; no lifting needed here
            seq += detector_config.sim.hallucination_window_frames  # views are apart in time
            for prompt in prompts:
                detections = detector.detect_in(view, prompt, seq)
                samples.detector_calls += 1
                truth_ids = detections.truth_ids
                assert truth_ids is not None  # the sim backend always reports them
                samples.hallucinations += int((truth_ids == 0).sum())
                confidence = dict(zip(truth_ids.tolist(), detections.scores.tolist(), strict=True))
                for instance_id, category in truth.categories.items():
                    if category == prompt:
                        kind = "target"
                    elif cosine[index[prompt], index[category]] >= similar_cosine:
                        kind = "similar"
                    else:
                        kind = "unrelated"
                    samples.instance_class.append(kind)
                    samples.instance_detected.append(instance_id in confidence)
                    samples.instance_confidence.append(confidence.get(instance_id, 0.0))
                    samples.instance_distance_m.append(distances.get(instance_id, math.nan))
            progress.update()
    progress.close()
    return samples


def _instance_distances(
    depth: np.ndarray, ids: np.ndarray, categories: Mapping[int, str]
) -> dict[int, float]:
    """Median valid depth of each labelled instance in view (NaN when none of its pixels has depth)."""
    out: dict[int, float] = {}
    for instance_id in categories:
        values = depth[(ids == instance_id) & (depth > 0)]
        out[instance_id] = float(np.median(values)) if values.size else math.nan
    return out


def summarise(samples: Samples) -> dict[str, Any]:
    """Detection rates, confidence quantiles and scorer-distance medians as a JSON-able dict."""
    kinds = np.array(samples.instance_class)
    detected = np.array(samples.instance_detected, dtype=bool)
    confidence = np.array(samples.instance_confidence)
    distance = np.array(samples.instance_distance_m)
    detector: dict[str, Any] = {}
    for kind in CLASSES:
        mine = kinds == kind
        conf = confidence[mine & detected]
        detector[kind] = {
            "instances": int(mine.sum()),
            "detection_rate": float(detected[mine].mean()) if mine.any() else None,
            "above_soft_threshold_rate": float((confidence[mine] >= SOFT_THRESHOLD).mean())
            if mine.any()
            else None,
            "above_hard_threshold_rate": float((confidence[mine] >= HARD_THRESHOLD).mean())
            if mine.any()
            else None,
            "confidence_p10_p50_p90": [float(q) for q in np.quantile(conf, [0.1, 0.5, 0.9])]
            if conf.size
            else None,
        }
    targets = kinds == "target"
    detector["target_detection_rate_by_distance_m"] = _binned(
        distance[targets], detected[targets].astype(float)
    )
    detector["hallucinations_per_call"] = samples.hallucinations / max(1, samples.detector_calls)
    value = np.array(samples.scorer_value)
    near = np.array(samples.scorer_distance_m)
    visible = np.array(samples.scorer_target_visible, dtype=bool)
    scorer = {
        "median_when_target_visible": float(np.median(value[visible])) if visible.any() else None,
        "median_when_target_not_visible": float(np.median(value[~visible])) if (~visible).any() else None,
        "p10_p50_p90_when_target_visible": _quantiles(value[visible]),
        "p10_p50_p90_when_target_not_visible": _quantiles(value[~visible]),
        "median_by_distance_to_nearest_target_m": _binned(near, value, statistic=np.median),
        "spearman_similarity_vs_distance": _spearman(value, near),
        "spearman_per_scene_prompt_median": _median_spearman_per_group(value, near, samples.scorer_prompt),
    }
    scorer["room_context_not_the_cameras_room_share"] = samples.room_elsewhere / max(1, samples.frames)
    return {"frames": samples.frames, "detector": detector, "scorer": scorer}


def _quantiles(values: np.ndarray) -> list[float] | None:
    return [float(q) for q in np.quantile(values, [0.1, 0.5, 0.9])] if values.size else None


def _binned(x: np.ndarray, y: np.ndarray, statistic: Any = np.mean) -> list[dict[str, Any]]:
    out = []
    for low, high in itertools.pairwise(DISTANCE_EDGES_M):
        mine = (x >= low) & (x < high)
        out.append(
            {
                "from_m": low,
                "to_m": high,
                "n": int(mine.sum()),
                "value": float(statistic(y[mine])) if mine.any() else None,
            }
        )
    return out


def _spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    if len(a) < 3:
        return None
    from scipy.stats import spearmanr

    return float(spearmanr(a, b).statistic)


def _median_spearman_per_group(a: np.ndarray, b: np.ndarray, groups: list[str]) -> float | None:
    """Median over groups of the within-group rank correlation: prompts differ in baseline, and the
    value map compares one prompt's similarity across views, not prompts with each other."""
    labels = np.array(groups)
    values = [_spearman(a[labels == g], b[labels == g]) for g in sorted(set(groups))]
    finite = [v for v in values if v is not None and math.isfinite(v)]
    return float(np.median(finite)) if finite else None


def plot(samples: Samples, out: Path) -> list[Path]:
    """Three figures: detector confidences by class, target detection rate by distance, scorer vs distance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    kinds = np.array(samples.instance_class)
    detected = np.array(samples.instance_detected, dtype=bool)
    confidence = np.array(samples.instance_confidence)
    distance = np.array(samples.instance_distance_m)
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4))
    bins = [k / 40 for k in range(41)]
    for kind, colour in zip(CLASSES, ("tab:green", "tab:orange", "tab:grey"), strict=True):
        mine = kinds == kind
        if not mine.any():
            continue
        rate = detected[mine].mean()
        ax.hist(
            confidence[mine & detected],
            bins=bins,
            density=bool((mine & detected).any()),
            alpha=0.55,
            color=colour,
            label=f"{kind}: detected in {rate:.0%} of {mine.sum()} views",
        )
    for threshold in (SOFT_THRESHOLD, HARD_THRESHOLD):
        ax.axvline(threshold, color="k", linestyle="--", linewidth=0.8)
    ax.set_xlabel("detector confidence (detected instances)")
    ax.set_ylabel("density")
    ax.set_title("sim detector: confidence by instance class (dashed: 0.6 candidate, 0.8 confirm)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "detector_confidence.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    targets = kinds == "target"
    for kind, colour in zip(CLASSES, ("tab:green", "tab:orange", "tab:grey"), strict=True):
        mine = kinds == kind
        rows = _binned(distance[mine], detected[mine].astype(float))
        centres = [(r["from_m"] + r["to_m"]) / 2 for r in rows if r["value"] is not None]
        ax.plot(centres, [r["value"] for r in rows if r["value"] is not None], "o-", color=colour, label=kind)
    ax.set_xlabel("median depth of the instance in view (m)")
    ax.set_ylabel("detection rate")
    ax.set_ylim(0, 1)
    ax.set_title(f"sim detector: detection rate against distance ({int(targets.sum())} target views)")
    ax.legend(fontsize=8)
    paths.append(_save(fig, out / "detector_rate_vs_distance.png"))

    fig, ax = plt.subplots(figsize=(7, 4))
    value = np.array(samples.scorer_value)
    near = np.array(samples.scorer_distance_m)
    visible = np.array(samples.scorer_target_visible, dtype=bool)
    ax.scatter(near[~visible], value[~visible], s=3, alpha=0.25, color="tab:grey", label="no target in view")
    ax.scatter(near[visible], value[visible], s=3, alpha=0.4, color="tab:green", label="a target in view")
    rows = _binned(near, value, statistic=np.median)
    ax.plot(
        [(r["from_m"] + r["to_m"]) / 2 for r in rows if r["value"] is not None],
        [r["value"] for r in rows if r["value"] is not None],
        "k-o",
        label="median",
    )
    ax.set_xlabel("distance from the camera to the nearest target instance (m)")
    ax.set_ylabel("scorer similarity")
    ax.set_title("sim scorer: similarity against distance to the nearest target")
    ax.legend(fontsize=8, markerscale=3)
    paths.append(_save(fig, out / "scorer_vs_distance.png"))
    return paths


def _save(fig: Any, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    log.info("wrote %s", path)
    return path
