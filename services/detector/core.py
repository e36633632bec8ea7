"""The detector's pure core: one RGB-D frame and the target prompt in, 2D detections and 3D nodes out.

The core validates the frame, asks a backend (chosen by name in config) for boxes, scores and instance
masks, and lifts each mask to the map frame with depth, intrinsics and pose (thesis eq. 21 to 25,
``lifting``). One call is one frame: the runtime times it as the unit of work.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sage.common.arrays import check_array
from sage.common.sim_truth import SimTruth

from .config import DetectorConfig
from .lifting import DetectionNode, detection_nodes, instance_maps, lift_semantic_pixels

_RIGID_TOLERANCE = 1e-5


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
        skipped, but a frame without a single finite depth is rejected); ``K`` float64 3x3 pinhole;
        ``T_map_cam`` float64 4x4 rigid camera-to-map transform; ``seq`` the frame's sequence number
        (seeds the sim backend). Raises ValueError naming what is malformed.
        """
        self._check_frame(rgb, depth, K, T_map_cam, truth)
        prompt = self._check_prompt(prompt)
        if isinstance(seq, bool) or not isinstance(seq, int | np.integer) or seq < 0:
            raise ValueError(f"seq must be a non-negative integer, got {seq!r}")
        detections = self._check_detections(
            self.backend.detect(rgb, depth, prompt, truth, int(seq)), rgb.shape[:2]
        )
        ids, score_map = instance_maps(detections.masks, detections.scores)
        cfg = self.config
        lifted = lift_semantic_pixels(depth, K, T_map_cam, ids, score_map, cfg.depth_min_m, cfg.depth_max_m)
        nodes = detection_nodes(lifted, cfg.voxel_size_m, cfg.cluster_tolerance_m, cfg.min_cluster_points)
        return DetectionResult(detections=detections, nodes=tuple(nodes))

    def _check_frame(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        T_map_cam: np.ndarray,
        truth: SimTruth | None,
    ) -> None:
        check_array(rgb, "uint8", (None, None, 3), finite=False, what="rgb")
        height, width = rgb.shape[:2]
        if min(height, width) < self.config.min_image_px:
            raise ValueError(
                f"rgb is {width}x{height}; both sides must be at least {self.config.min_image_px} px"
            )
        check_array(depth, "float32", (height, width), finite=False, what="depth")
        finite = np.isfinite(depth)
        if not finite.any():
            raise ValueError("depth has no finite value: every pixel is NaN or infinite")
        if (depth[finite] < 0).any():
            raise ValueError(
                f"depth has {int((depth[finite] < 0).sum())} negative values; depth is metres >= 0"
            )
        check_array(K, "float64", (3, 3), finite=True, what="K")
        if K[0, 0] <= 0 or K[1, 1] <= 0 or K[0, 1] != 0 or not np.array_equal(K[2], [0.0, 0.0, 1.0]):
            raise ValueError(
                f"K must be a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got {K.tolist()}"
            )
        check_array(T_map_cam, "float64", (4, 4), finite=True, what="T_map_cam")
        rotation = T_map_cam[:3, :3]
        if not np.array_equal(T_map_cam[3], [0.0, 0.0, 0.0, 1.0]):
            raise ValueError(f"T_map_cam's last row must be [0, 0, 0, 1], got {T_map_cam[3].tolist()}")
        if (
            not np.allclose(rotation @ rotation.T, np.eye(3), atol=_RIGID_TOLERANCE)
            or np.linalg.det(rotation) < 0
        ):
            raise ValueError("T_map_cam's rotation block is not a rotation (orthonormal with determinant +1)")
        if truth is not None and truth.instance_ids.shape != (height, width):
            raise ValueError(
                f"truth.instance_ids has shape {truth.instance_ids.shape}, expected {(height, width)}"
            )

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


def _make_sim(config: DetectorConfig) -> DetectorBackend:
    from .backend_sim import SimDetectorBackend

    return SimDetectorBackend(config.sim, config.conf_threshold, config.max_detections, config.depth_max_m)


def _make_yoloe(config: DetectorConfig) -> DetectorBackend:
    from .backend_yoloe import YoloeDetectorBackend

    return YoloeDetectorBackend.from_config(
        config.yoloe, config.device, config.conf_threshold, config.max_detections
    )


DETECTOR_BACKENDS: dict[str, Callable[[DetectorConfig], DetectorBackend]] = {
    "sim": _make_sim,
    "yoloe": _make_yoloe,
}
"""Backend factories by config name; the real model imports torch and ultralytics only when chosen."""


def make_detector_backend(config: DetectorConfig) -> DetectorBackend:
    """Build the backend that ``config.backend`` names."""
    try:
        factory = DETECTOR_BACKENDS[config.backend]
    except KeyError:
        raise ValueError(
            f"unknown detector backend {config.backend!r}; known: {sorted(DETECTOR_BACKENDS)}"
        ) from None
    return factory(config)
