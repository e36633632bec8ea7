"""The detector's pure core: one RGB-D frame and the target prompt in, 2D detections and 3D nodes out.

The core validates the frame, asks a backend (chosen by name in config) for boxes, scores and instance
masks, and lifts each mask to the map frame with depth, intrinsics and pose (thesis eq. 21 to 25,
``lifting``). One call is one frame: the runtime times it as the unit of work.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sage.common.geometry.rgbd import check_rgbd
from sage.common.registry import BackendRegistry
from sage.common.sim_truth import SimTruth

from .config import DetectorConfig
from .lifting import DetectionNode, detection_nodes, instance_maps, lift_semantic_pixels


@dataclass(frozen=True)
class Detections2D:
    """A backend's detections of one frame.

    ``boxes`` float32 (n, 4) xyxy in pixels; ``scores`` float32 (n,) in [0, 1]; ``masks`` bool (n, H, W);
    ``labels`` one string per detection; ``truth_ids`` int32 (n,) the simulator instance behind each
    detection (0 for a hallucination), or None for real backends, used only for evaluation.
    """

    boxes: np.ndarray
    scores: np.ndarray
    masks: np.ndarray
    labels: tuple[str, ...]
    truth_ids: np.ndarray | None = None

    @classmethod
    def empty(cls, height: int, width: int, with_truth: bool) -> Detections2D:
        return cls(
            boxes=np.zeros((0, 4), dtype=np.float32),
            scores=np.zeros(0, dtype=np.float32),
            masks=np.zeros((0, height, width), dtype=bool),
            labels=(),
            truth_ids=np.zeros(0, dtype=np.int32) if with_truth else None,
        )

    def __len__(self) -> int:
        return len(self.scores)


@dataclass(frozen=True)
class DetectionResult:
    """Everything a frame produced: the 2D detections and one 3D node per lifted instance.

    A node's ``instance_id`` k refers to detection k - 1 of ``detections`` (the frame's instance ID mask).
    """

    detections: Detections2D
    nodes: tuple[DetectionNode, ...]


class DetectorBackend(Protocol):
    """What a promptable detector provides: a device and 2D detections with instance masks."""

    @property
    def device(self) -> str:
        """Where the model runs (``cpu``, ``cuda:0``)."""
        ...

    def detect(
        self, rgb: np.ndarray, depth: np.ndarray, prompt: str, truth: SimTruth | None, seq: int
    ) -> Detections2D:
        """Detections of ``prompt`` in one validated frame, confidence-sorted, above the threshold."""
        ...


class DetectorCore:
    """Validates a frame, runs the backend, lifts the masks and groups them into detection nodes."""

    def __init__(self, config: DetectorConfig, backend: DetectorBackend) -> None:
        self.config = config
        self.backend = backend

    def detect(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        T_map_cam: np.ndarray,
        prompt: str,
        truth: SimTruth | None = None,
        seq: int = 0,
    ) -> DetectionResult:
        """2D detections of ``prompt`` and their 3D nodes in the map frame.

        ``rgb`` uint8 HxWx3; ``depth`` float32 HxW metres (0, NaN, infinity and out-of-range values are
        skipped) or uint16 millimetres; ``K`` float64 3x3 pinhole; ``T_map_cam`` float64 4x4 rigid
        camera-to-map transform (the frame rule of :func:`~sage.common.geometry.rgbd.check_rgbd`);
        ``seq`` the frame's sequence number (seeds the sim backend). Raises ValueError naming what is
        malformed.
        """
        depth = check_rgbd(
            rgb, depth, K, T_map_cam, None if truth is None else truth.instance_ids, self.config.min_image_px
        )
        prompt = self._check_prompt(prompt)
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or seq < 0:
            raise ValueError(f"seq must be a non-negative integer, got {seq!r}")
        detections = self._check_detections(
            self.backend.detect(rgb, depth, prompt, truth, int(seq)), rgb.shape[:2]
        )
        return self.lift(detections, depth, K, T_map_cam)

    def lift(
        self, detections: Detections2D, depth: np.ndarray, K: np.ndarray, T_map_cam: np.ndarray
    ) -> DetectionResult:
        """Thesis eqs. 21 to 25 on a frame's detections: one node per instance that lifts to enough points.

        ``depth`` float32 metres, already checked; :meth:`detect` calls this, and so does the calibration,
        which detects many prompts in one frame.
        """
        ids, score_map = instance_maps(detections.masks, detections.scores)
        cfg = self.config
        lifted = lift_semantic_pixels(depth, K, T_map_cam, ids, score_map, cfg.depth_min_m, cfg.depth_max_m)
        nodes = detection_nodes(lifted, cfg.voxel_size_m, cfg.cluster_tolerance_m, cfg.min_cluster_points)
        return DetectionResult(detections=detections, nodes=tuple(nodes))

    def _check_prompt(self, prompt: str) -> str:
        if not isinstance(prompt, str):
            raise ValueError(f"prompt must be a string, got {type(prompt).__name__}")
        text = prompt.strip()
        if not text:
            raise ValueError("prompt is empty")
        if len(text) > self.config.max_prompt_chars:
            raise ValueError(
                f"prompt is {len(text)} characters long; the limit is {self.config.max_prompt_chars}"
            )
        return text

    def _check_detections(self, detections: Detections2D, image_shape: tuple[int, ...]) -> Detections2D:
        """A backend that breaks the contract is a bug: fail loudly rather than publish garbage."""
        n = len(detections.scores)
        problems = []
        if detections.boxes.shape != (n, 4) or detections.boxes.dtype != np.float32:
            problems.append(
                f"boxes {detections.boxes.dtype} {detections.boxes.shape}, expected float32 ({n}, 4)"
            )
        if (
            detections.scores.dtype != np.float32
            or not ((detections.scores >= 0) & (detections.scores <= 1)).all()
        ):
            problems.append("scores must be float32 in [0, 1]")
        if detections.masks.shape != (n, *image_shape) or detections.masks.dtype != np.bool_:
            problems.append(
                f"masks {detections.masks.dtype} {detections.masks.shape}, expected bool ({n}, H, W)"
            )
        if len(detections.labels) != n:
            problems.append(f"{len(detections.labels)} labels for {n} detections")
        if detections.truth_ids is not None and detections.truth_ids.shape != (n,):
            problems.append(f"truth_ids shape {detections.truth_ids.shape}, expected ({n},)")
        if problems:
            raise RuntimeError("detector backend broke its contract: " + "; ".join(problems))
        return detections


DETECTOR_BACKENDS: BackendRegistry[DetectorConfig, [], DetectorBackend] = BackendRegistry("detector")
"""Backend factories by config name; the real model imports torch and ultralytics only when chosen."""


@DETECTOR_BACKENDS.register("sim")
def _make_sim(config: DetectorConfig) -> DetectorBackend:
    from .backend_sim import SimDetectorBackend

    return SimDetectorBackend(config.sim, config.conf_threshold, config.max_detections, config.depth_max_m)


@DETECTOR_BACKENDS.register("yoloe")
def _make_yoloe(config: DetectorConfig) -> DetectorBackend:
    from .backend_yoloe import YoloeDetectorBackend

    return YoloeDetectorBackend.from_config(
        config.yoloe, config.device, config.conf_threshold, config.max_detections
    )
