"""Per-query detector figures: how often a search's tracks peak at or above a threshold.

Thesis table 14's detector-only row is per query: of the queries in which the target was observed,
the share whose target track reached τ (recall: 0.909 / 0.892 / 0.636 at τ 0.5 / 0.6 / 0.8), and of
the queries in which it never was, the share in which some other track did (false-positive rate:
0.364 / 0.343 / 0.161). This module measures the same two shares for the sim detector:

- a query is one prompt (a category of the scene) over one search-like tour (:mod:`.tours`) of a
  generated home whose seed lies outside both evaluation splits;
- every view of the tour goes through the real sim detector (its per-frame view once, then each
  prompt) and the detector core's lifting to 3D nodes, and the nodes go into the coordinator's own
  :class:`~sage.services.coordinator.detections.DetectionTracker`, one per prompt, with detector-only
  fusion (``s_fused = lambda_det * s_det``, the thesis's single-source variant);
- a track's truth is the instance that gave it most confidence (0: hallucination), as the evaluation's
  detection probe decides it; its peak is its running maximum of s_fused;
- the target counts as observed when one of its instances covered at least ``MIN_VISIBLE_PX`` pixels
  of a view, the judge's rule.

Fusion with the value map and the memory needs those services' state along a real search, which the
tours do not build: the fusion rows are reported as the thesis gives them, for E4 to compare against.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from sage.services.detector.backend_sim import SimDetectorBackend
    from sage.services.detector.core import DetectorCore
    from sage.services.sim.core import RGBDObservation, SimCore

THRESHOLDS = (0.5, 0.6, 0.8)
TOLERANCE = 0.08
THESIS_DETECTOR_ONLY: dict[str, dict[str, float]] = {
    "target_observed": {"0.5": 0.909, "0.6": 0.892, "0.8": 0.636},
    "target_never_seen": {"0.5": 0.364, "0.6": 0.343, "0.8": 0.161},
}
"""Thesis table 14, single-source detection: recall TP / (TP + FN) and FPR FP / (FP + TN)."""
THESIS_FUSION: dict[str, dict[str, float]] = {
    "recall": {"0.5": 0.917, "0.6": 0.910, "0.8": 0.890},
    "fpr": {"0.5": 0.385, "0.6": 0.364, "0.8": 0.343},
}
"""Thesis table 14, multi-source fusion (not fitted; E4 compares against it)."""
CONDITIONS = ("target_observed", "target_never_seen")


@dataclass(frozen=True)
class QueryOutcome:
    """One prompt over one tour: was the target observed, and how high its and the other tracks got."""

    scene_seed: int
    tour: int
    prompt: str
    views: int
    target_observed: bool
    target_peak: float
    other_peak: float


@dataclass(frozen=True)
class TourRates:
    """The stack's rates and speed limits that space a tour's views and number its frames."""

    detector_hz: float
    camera_hz: float
    speed_mps: float
    turn_radps: float


@dataclass
class _TrackTruth:
    weight: dict[int, float]
    peak: float = 0.0

    def truth(self) -> int:
        return max(self.weight.items(), key=lambda kv: (kv[1], -kv[0]))[0] if self.weight else 0


def simulate(
    scene_seeds: Sequence[int], tours_per_scene: int, seed: int, on_tour: Callable[[], None]
) -> list[QueryOutcome]:
    """Run ``tours_per_scene`` tours in each scene and score every scene category as a prompt on each."""
    from sage.common.text_encoder import shared_text_encoder
    from sage.scenes.generator import generate_scene
    from sage.services.detector.backend_sim import SimDetectorBackend
    from sage.services.detector.config import DetectorConfig
    from sage.services.detector.core import DetectorCore
    from sage.services.sim.config import SimConfig
    from sage.services.sim.core import SimCore

    detector_config, sim_config = DetectorConfig(), SimConfig()
    backend = SimDetectorBackend(
        detector_config.sim,
        detector_config.conf_threshold,
        detector_config.max_detections,
        detector_config.depth_max_m,
        shared_text_encoder(),
    )
    core = DetectorCore(detector_config, backend)
    rates = TourRates(
        detector_config.rate_hz,
        sim_config.camera.rate_hz,
        sim_config.base.max_linear_speed_mps,
        sim_config.base.max_angular_speed_radps,
    )
    rng = np.random.default_rng(seed)
    outcomes: list[QueryOutcome] = []
    for scene_seed in scene_seeds:
        scene = generate_scene(scene_seed)
        for index in range(tours_per_scene):
            sim = SimCore(scene, sim_config, seed=index)
            rooms = int(rng.integers(1, len(scene.rooms) + 1))
            outcomes.extend(run_tour(sim, core, backend, rooms, rates, scene_seed, index))
            on_tour()
    return outcomes


def run_tour(
    sim: SimCore,
    core: DetectorCore,
    backend: SimDetectorBackend,
    rooms: int,
    rates: TourRates,
    scene_seed: int,
    index: int,
) -> list[QueryOutcome]:
    """Every scene category as a prompt over one tour through ``rooms`` rooms (module docstring)."""
    from sage.evaluation.judge import MIN_VISIBLE_PX
    from sage.services.coordinator.config import DetectionConfig, FusionConfig
    from sage.services.coordinator.detections import DetectionTracker
    from sage.services.coordinator.fusion import noisy_or
    from sage.services.coordinator.observations import DetectionObservation

    from .tours import tour

    detection, lambda_det = DetectionConfig(), np.array([FusionConfig().lambda_det])

    def detector_only(xy: np.ndarray, s_det: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        zeros = np.zeros(len(s_det))
        return zeros, zeros, noisy_or(s_det[:, None], lambda_det)

    prompts = sim.scene.categories()
    targets = {p: {o.id for o in sim.scene.objects if o.category == p} for p in prompts}
    trackers = {p: DetectionTracker(detection) for p in prompts}
    truths: dict[str, dict[int, _TrackTruth]] = {p: {} for p in prompts}
    seen: set[int] = set()
    poses = tour(sim, rooms, rates.detector_hz, rates.speed_mps, rates.turn_radps)
    for k, pose in enumerate(poses):
        stamp_s = k / rates.detector_hz
        seq = round(stamp_s * rates.camera_hz)  # the runner numbers frames at the camera's rate
        obs = sim.render_rgbd(pose)
        counts = np.bincount(obs.instance_ids.ravel())
        seen.update(int(i) for i in np.flatnonzero(counts >= MIN_VISIBLE_PX) if i)
        view = backend.view(obs.depth, obs.truth())
        lifted: dict[int, tuple[float, float, float] | None] = {}  # per instance in view: node centroid
        for prompt in prompts:
            detections = backend.detect_in(view, prompt, seq)
            assert detections.truth_ids is not None  # the sim backend always reports them
            nodes: list[DetectionObservation] = []
            truth_of: list[int] = []
            for mask, score, tid in zip(
                detections.masks, detections.scores, detections.truth_ids, strict=True
            ):
                centroid = _lift_one(core, lifted, mask, obs)
                if centroid is not None:
                    nodes.append(DetectionObservation(len(nodes) + 1, centroid, float(score)))
                    truth_of.append(int(tid))
            if not nodes:
                continue
            touched = trackers[prompt].update(nodes, stamp_s, detector_only, detection.soft_threshold)
            for track in touched:
                j = min(
                    range(len(nodes)),
                    key=lambda j: (
                        abs(nodes[j].confidence - track.s_det),
                        float(np.hypot(*(np.asarray(nodes[j].position[:2]) - track.xy))),
                    ),
                )
                record = truths[prompt].setdefault(track.track_id, _TrackTruth({}))
                record.weight[truth_of[j]] = record.weight.get(truth_of[j], 0.0) + nodes[j].confidence
                record.peak = max(record.peak, track.s_fused)
    outcomes = []
    for prompt in prompts:
        records = truths[prompt].values()
        target_peaks = [r.peak for r in records if r.truth() in targets[prompt]]
        other_peaks = [r.peak for r in records if r.truth() not in targets[prompt]]
        outcomes.append(
            QueryOutcome(
                scene_seed=scene_seed,
                tour=index,
                prompt=prompt,
                views=len(poses),
                target_observed=bool(targets[prompt] & seen),
                target_peak=max(target_peaks, default=0.0),
                other_peak=max(other_peaks, default=0.0),
            )
        )
    return outcomes


def _lift_one(
    core: DetectorCore,
    lifted: dict[int, tuple[float, float, float] | None],
    mask: np.ndarray,
    obs: RGBDObservation,
) -> tuple[float, float, float] | None:
    """The map-frame centroid of one detection's node, or None when it lifts to too few points.

    The sim detector's masks are whole instances and never overlap, so a detection lifted alone
    gives the node it gets among the frame's other detections (its confidence is the detection's):
    each instance is lifted once per frame, whichever prompts detect it.
    """
    from sage.services.detector.core import Detections2D

    instance_id = int(obs.instance_ids.flat[int(np.argmax(mask))])
    if instance_id not in lifted:
        rows, cols = np.nonzero(mask)
        box = np.array([[cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]], dtype=np.float32)
        one = Detections2D(box, np.ones(1, np.float32), mask[None], ("",), np.zeros(1, np.int32))
        result = core.lift(one, obs.depth, obs.K, obs.T_map_cam)
        lifted[instance_id] = (
            (
                float(result.nodes[0].centroid[0]),
                float(result.nodes[0].centroid[1]),
                float(result.nodes[0].centroid[2]),
            )
            if result.nodes
            else None
        )
    return lifted[instance_id]


def summarise(outcomes: Sequence[QueryOutcome]) -> dict[str, Any]:
    """``per_query`` and ``fusion_validation`` of the JSON summary."""
    observed = [o for o in outcomes if o.target_observed]
    never = [o for o in outcomes if not o.target_observed]
    per_query: dict[str, Any] = {"tolerance": TOLERANCE}
    for condition, group, peak in (
        ("target_observed", observed, "target_peak"),
        ("target_never_seen", never, "other_peak"),
    ):
        values = np.array([getattr(o, peak) for o in group])
        rate = {f"{t:.1f}": float((values >= t).mean()) if values.size else math.nan for t in THRESHOLDS}
        thesis = THESIS_DETECTOR_ONLY[condition]
        per_query[condition] = {
            "queries": len(group),
            "peak_rate": rate,
            "thesis": thesis,
            "within_tolerance": all(abs(rate[t] - thesis[t]) <= TOLERANCE for t in thesis),
        }
    per_query["views_per_query_median"] = float(np.median([o.views for o in outcomes])) if outcomes else 0.0
    return {
        "per_query": per_query,
        "fusion_validation": {
            "computed": False,
            "why": "the tours run the detector and its tracks only; fusion needs the value map and the "
            "memory along a real search, which E4 runs (sage eval --config e4)",
            "thesis": THESIS_FUSION,
        },
    }


def plot_peaks(outcomes: Sequence[QueryOutcome], path: Any) -> Any:
    """Survival curves of the per-query peaks (P(peak >= τ)) with the thesis's points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    taus = np.linspace(0.0, 1.0, 101)
    fig, ax = plt.subplots(figsize=(7, 4))
    for condition, peak, colour, label in (
        ("target_observed", "target_peak", "tab:green", "target observed: target track peak"),
        ("target_never_seen", "other_peak", "tab:red", "target never seen: best other track peak"),
    ):
        values = np.array(
            [getattr(o, peak) for o in outcomes if o.target_observed == (peak == "target_peak")]
        )
        if values.size:
            ax.plot(
                taus, [(values >= t).mean() for t in taus], color=colour, label=f"{label} ({values.size})"
            )
        thesis = THESIS_DETECTOR_ONLY[condition]
        ax.plot([float(t) for t in thesis], list(thesis.values()), "o", color=colour, mfc="none", ms=8)
    ax.plot([], [], "o", color="k", mfc="none", label="thesis table 14, detector only")
    ax.set_xlabel("threshold τ")
    ax.set_ylabel("share of queries with a peak ≥ τ")
    ax.set_ylim(0, 1)
    ax.set_title("sim detector per query (calibration scenes)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
