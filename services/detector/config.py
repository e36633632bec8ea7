"""Configuration of the detector service: backend, rates, depth validity, 3D grouping and backend parameters.

The detector finds the prompted object in the newest RGB-D frame, lifts each instance mask to 3D
(thesis eq. 21 to 25) and publishes detection graph nodes. ``backend`` picks ``yoloe`` (the real
promptable detector) or ``sim`` (a sensor model over the simulator's instance ids, DESIGN.md 5.3).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from sage.common.config import ServiceSettings, StrictModel
from sage.common.schemas import MAX_PROMPT_CHARS

DetectorBackendName = Literal["sim", "yoloe"]
DeviceName = Literal["cpu", "cuda"]


class YoloeConfig(StrictModel):
    """Where the YOLO-E weights and the prompt embeddings come from (docs/perception.md)."""

    weights_path: Path | None = Field(default=None, description="a YOLO-E segmentation checkpoint (.pt)")
    random_weights_yaml: str | None = Field(
        default=None,
        description="an ultralytics model yaml such as yoloe-11s-seg.yaml built with random weights: "
        "for tests and benchmarks only, its detections mean nothing",
    )
    text_embeddings_path: Path | None = Field(
        default=None,
        description="prompt embeddings precomputed with YOLOE.save_prompt_embeddings (.npz: embeddings "
        "(1, n, 512), names, model)",
    )
    text_model_path: Path | None = Field(
        default=None,
        description="a local MobileCLIP TorchScript text encoder (mobileclip_blt.ts) for prompts missing "
        "from text_embeddings_path; needs ultralytics' CLIP package",
    )
    imgsz_px: int = Field(
        default=640, ge=32, le=4096, description="network input size (longest side; ultralytics' imgsz)"
    )
    iou_threshold: float = Field(default=0.7, gt=0.0, le=1.0, description="NMS IoU threshold")

    @model_validator(mode="after")
    def _one_source_of_weights(self) -> YoloeConfig:
        if self.weights_path is not None and self.random_weights_yaml is not None:
            raise ValueError("set either yoloe.weights_path or yoloe.random_weights_yaml, not both")
        if self.imgsz_px % 32:
            raise ValueError(
                f"yoloe.imgsz_px must be a multiple of 32 (the network stride), got {self.imgsz_px}"
            )
        return self


class SimDetectorConfig(StrictModel):
    """The sim detector's sensor model (docs/perception.md explains each term and shows its calibration).

    A visible instance has a quality ``r * v``: the relevance ``r`` is a logistic of the prompt-category
    text cosine, raised for the few instances that persistently look like the prompt (lookalikes), and
    the visibility ``v`` multiplies pixel area, truncation at the image border and distance factors. It
    is detected with probability ``detect_prob_max * r * v`` and confidence ``conf_floor + (conf_ceiling
    - conf_floor) * r * v + offset + noise``, where the offset is drawn once per (instance, prompt) and
    the noise per frame; a few pairs are persistent misses (relevance capped at ``miss_relevance``).
    A lookalike's raised relevance fades as the instance fills more of the image (``lookalike_detail_*``:
    seen close up, it no longer passes for the prompt), so approaching a candidate tells them apart.
    Hallucinations put a prompt label on a visible object for a few frames.
    Calibrated by ``sage perception calibrate`` against the thesis's per-query detector figures.
    """

    seed: int = Field(
        default=0, ge=0, description="noise seed; frames, instances and hallucination windows pick streams"
    )
    relevance_midpoint: float = Field(
        default=0.75, ge=-1.0, le=1.0, description="prompt-category cosine at which relevance is one half"
    )
    relevance_width: float = Field(default=0.04, gt=0.0, le=1.0, description="logistic width of relevance")
    detect_prob_max: float = Field(default=0.95, ge=0.0, le=1.0, description="detection probability ceiling")
    area_scale_fraction_of_image: float = Field(
        default=0.01, gt=0.0, le=1.0, description="image share at which the area factor reaches 1 - 1/e"
    )
    truncation_penalty: float = Field(
        default=0.4, ge=0.0, le=1.0, description="visibility lost when the box touches all four image borders"
    )
    distance_half_m: float = Field(default=6.0, gt=0.0, le=100.0, description="distance of half visibility")
    distance_width_m: float = Field(default=0.75, gt=0.0, le=100.0, description="logistic width of distance")
    conf_floor: float = Field(default=0.2, ge=0.0, le=1.0, description="confidence at zero relevance")
    conf_ceiling: float = Field(default=0.9, ge=0.0, le=1.0, description="confidence at full relevance")
    quality_offset_std: float = Field(
        default=0.1,
        ge=0.0,
        le=1.0,
        description="spread of the persistent per-(instance, prompt) confidence offset",
    )
    conf_noise_std: float = Field(
        default=0.03, ge=0.0, le=1.0, description="per-frame Gaussian confidence noise"
    )
    miss_rate: float = Field(
        default=0.06,
        ge=0.0,
        le=1.0,
        description="share of (instance, prompt) pairs the detector persistently fails on",
    )
    miss_relevance: float = Field(
        default=0.15, ge=0.0, le=1.0, description="relevance of such a pair at most (an odd-looking object)"
    )
    lookalike_rate: float = Field(
        default=0.9,
        ge=0.0,
        le=1.0,
        description="share of instances of a very similar category that look like the prompt",
    )
    lookalike_cosine_midpoint: float = Field(
        default=0.48,
        ge=-1.0,
        le=1.0,
        description="prompt-category cosine at which the lookalike share is half",
    )
    lookalike_cosine_width: float = Field(
        default=0.04, gt=0.0, le=1.0, description="logistic width of the lookalike share"
    )
    lookalike_relevance: tuple[float, float] = Field(
        default=(0.95, 1.0),
        description="range of a lookalike's relevance (drawn once per instance and prompt)",
    )
    lookalike_detail_scale_fraction_of_image: float = Field(
        default=0.15,
        gt=0.0,
        le=1.0,
        description="image share at which a lookalike's view detail reaches 1 - 1/e",
    )
    lookalike_detail_drop: float = Field(
        default=0.8,
        ge=0.0,
        le=1.0,
        description="share of a lookalike's confusion lost when seen in full detail (close up, large)",
    )
    hallucination_window_frames: int = Field(
        default=10,
        ge=1,
        le=1000,
        description="frame seqs a hallucination lasts at most (the runner's camera frames)",
    )
    hallucination_rate_per_window: float = Field(
        default=0.015, ge=0.0, le=1.0, description="probability that a window holds a hallucination"
    )
    hallucination_conf_mean: float = Field(default=0.45, ge=0.0, le=1.0, description="their mean confidence")
    hallucination_conf_std: float = Field(default=0.1, ge=0.0, le=1.0, description="their confidence spread")
    hallucination_min_px: int = Field(
        default=50, ge=1, description="an object needs this many pixels in view to carry a hallucination"
    )

    @model_validator(mode="after")
    def _ordered(self) -> SimDetectorConfig:
        if self.conf_ceiling < self.conf_floor:
            raise ValueError(
                f"sim.conf_ceiling {self.conf_ceiling} is below sim.conf_floor {self.conf_floor}"
            )
        low, high = self.lookalike_relevance
        if not 0.0 <= low <= high <= 1.0:
            raise ValueError(f"sim.lookalike_relevance must satisfy 0 <= low <= high <= 1, got {low}, {high}")
        return self


class DetectorConfig(ServiceSettings):
    """The detector service: backend choice, loop rates, depth validity, 3D grouping and backends."""

    backend: DetectorBackendName = Field(
        default="sim", description="sim (sensor model) or yoloe (real model)"
    )
    rate_hz: float = Field(default=3.5, gt=0.0, le=1000.0, description="detection loop rate")
    overlay_rate_hz: float = Field(default=1.0, gt=0.0, le=100.0, description="overlay image publish rate")
    overlay_jpeg_quality: int = Field(default=80, ge=1, le=95, description="overlay JPEG quality")
    device: DeviceName = Field(
        default="cpu", description="cuda runs the model on the GPU when one is present"
    )
    conf_threshold: float = Field(default=0.25, ge=0.0, le=1.0, description="detections below are dropped")
    max_detections: int = Field(default=50, ge=1, le=1000, description="detections kept per frame at most")
    max_prompt_chars: int = Field(
        default=MAX_PROMPT_CHARS, ge=1, le=MAX_PROMPT_CHARS, description="longest accepted prompt"
    )
    min_image_px: int = Field(default=16, ge=1, description="smallest accepted image side")
    depth_min_m: float = Field(default=0.05, ge=0.0, description="depth below is treated as invalid")
    depth_max_m: float = Field(
        default=10.0, gt=0.0, le=1000.0, description="depth beyond is treated as invalid"
    )
    voxel_size_m: float = Field(
        default=0.05, gt=0.0, le=1.0, description="leaf size of the grouping step (centroids use every point)"
    )
    cluster_tolerance_m: float = Field(
        default=0.15, gt=0.0, le=5.0, description="points closer than this join one cluster"
    )
    min_cluster_points: int = Field(default=20, ge=1, description="lifted points a node needs at least")
    yoloe: YoloeConfig = Field(default_factory=YoloeConfig)
    sim: SimDetectorConfig = Field(default_factory=SimDetectorConfig)

    @model_validator(mode="after")
    def _depth_range(self) -> DetectorConfig:
        if self.depth_min_m >= self.depth_max_m:
            raise ValueError(f"depth_min_m {self.depth_min_m} must be below depth_max_m {self.depth_max_m}")
        return self
