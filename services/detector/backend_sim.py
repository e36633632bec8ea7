"""The sim detector: a sensor model of a promptable detector built on the simulator's instance ids.

Each visible instance is detected with a probability and a confidence that grow with how well its
category matches the prompt (text-encoder cosine, so "couch" finds sofas and "armchair" sometimes fires
on chairs: confusions between similar categories) and with how well it is seen (pixel area, truncation
at the image border, distance). Now and then a spurious mask lands on a random surface patch (a
hallucination). Masks are the instances' exact pixels. All randomness comes from a generator seeded by
``(seed, frame seq)``, so a frame's detections are reproducible. This is a model for testing the
method, not a claim about YOLO-E (DESIGN.md section 5.3); docs/perception.md shows its calibration.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import TextEncoder, shared_text_encoder

from .config import SimDetectorConfig
from .core import Detections2D
from .lifting import valid_depth

_MIN_HALLUCINATION_PX = 50


def _logistic(x: np.ndarray | float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64)))


def relevance(cosine: np.ndarray, params: SimDetectorConfig) -> np.ndarray:
    """How strongly a category answers the prompt: a logistic of their text cosine."""
    return _logistic((cosine - params.relevance_midpoint) / params.relevance_width)


def visibility(
    area_share: float, borders_touched: int, distance_m: float, params: SimDetectorConfig
) -> float:
    """How well an instance is seen, in [0, 1]: area factor x truncation factor x distance factor.

    Area saturates as ``1 - exp(-share / area_scale_fraction_of_image)``; each image border the box touches costs a
    quarter of ``truncation_penalty``; distance falls off logistically around ``distance_half_m``. An
    instance without valid depth (``distance_m`` NaN) is beyond the sensor's range and counts as far.
    """
    area = 1.0 - np.exp(-area_share / params.area_scale_fraction_of_image)
    truncation = 1.0 - params.truncation_penalty * borders_touched / 4.0
    if not np.isfinite(distance_m):
        return 0.0
    distance = float(_logistic((params.distance_half_m - distance_m) / params.distance_width_m))
    return float(area * truncation * distance)


def _box(rows: slice, cols: slice) -> np.ndarray:
    return np.array([cols.start, rows.start, cols.stop, rows.stop], dtype=np.float32)


class SimDetectorBackend:
    """Turns the simulator's instance ids into noisy detections of the prompt (see module docstring)."""

    def __init__(
        self,
        params: SimDetectorConfig,
        conf_threshold: float,
        max_detections: int,
        depth_max_m: float,
        encoder: TextEncoder | None = None,
    ) -> None:
        self.params = params
        self.conf_threshold = conf_threshold
        self.max_detections = max_detections
        self._encoder = encoder if encoder is not None else shared_text_encoder()
        self._depth_max_m = depth_max_m

    @property
    def device(self) -> str:
        return "cpu"

    def detect(
        self, rgb: np.ndarray, depth: np.ndarray, prompt: str, truth: SimTruth | None, seq: int
    ) -> Detections2D:
        """Detections of ``prompt``, confidence-sorted; ``truth_ids`` says which instance each one was."""
        if truth is None:
            raise ValueError(
                "the sim detector backend needs the simulator's ground truth (SimTruth) with every frame; "
                "frames from a real camera need backend yoloe"
            )
        params = self.params
        rng = np.random.default_rng([params.seed, seq])
        ids = truth.instance_ids
        height, width = ids.shape
        valid = valid_depth(depth, 0.0, self._depth_max_m)
        candidates = self._visible_instances(ids, truth)
        masks: list[np.ndarray] = []
        boxes: list[np.ndarray] = []
        scores: list[float] = []
        sources: list[int] = []
        if candidates:
            names = [truth.categories[i] for i, _ in candidates]
            cosine = self._encoder.encode(names) @ self._encoder.encode([prompt])[0]
            for (instance_id, (rows, cols)), r in zip(candidates, relevance(cosine, params), strict=True):
                draw, noise = rng.random(), rng.standard_normal()
                mask = np.zeros((height, width), dtype=bool)
                mask[rows, cols] = ids[rows, cols] == instance_id
                in_range = mask & valid
                distance = float(np.median(depth[in_range])) if in_range.any() else float("nan")
                touched = int(rows.start == 0) + int(cols.start == 0) + int(rows.stop == height)
                touched += int(cols.stop == width)
                v = visibility(mask.sum() / mask.size, touched, distance, params)
                quality = float(r) * v
                conf = params.conf_floor + (params.conf_ceiling - params.conf_floor) * quality
                conf = float(np.clip(conf + params.conf_noise_std * noise, 0.0, 1.0))
                if draw < params.detect_prob_max * quality and conf >= self.conf_threshold:
                    masks.append(mask)
                    boxes.append(_box(rows, cols))
                    scores.append(conf)
                    sources.append(instance_id)
        spurious = self._hallucination(rng, depth, valid)
        if spurious is not None:
            masks.append(spurious[0])
            boxes.append(spurious[1])
            scores.append(spurious[2])
            sources.append(0)
        if not scores:
            return Detections2D.empty(height, width, with_truth=True)
        order = np.argsort(-np.asarray(scores), kind="stable")[: self.max_detections]
        return Detections2D(
            boxes=np.stack([boxes[k] for k in order]),
            scores=np.asarray([scores[k] for k in order], dtype=np.float32),
            masks=np.stack([masks[k] for k in order]),
            labels=(prompt,) * len(order),
            truth_ids=np.asarray([sources[k] for k in order], dtype=np.int32),
        )

    @staticmethod
    def _visible_instances(ids: np.ndarray, truth: SimTruth) -> list[tuple[int, tuple[slice, slice]]]:
        """Labelled instances in view with their bounding slices, in id order (a stable noise order)."""
        slices = ndimage.find_objects(ids)
        return [
            (index + 1, found)
            for index, found in enumerate(slices)
            if found is not None and (index + 1) in truth.categories
        ]

    def _hallucination(
        self, rng: np.random.Generator, depth: np.ndarray, valid: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, float] | None:
        """A spurious mask: a disc around a random valid-depth pixel, cut to its depth band (one surface)."""
        params = self.params
        draw, noise = rng.random(), rng.standard_normal()
        radius_frac, pick = rng.uniform(*params.hallucination_radius_fraction_of_width), rng.random()
        if draw >= params.hallucination_rate_per_frame or not valid.any():
            return None
        conf = float(
            np.clip(params.hallucination_conf_mean + params.hallucination_conf_std * noise, 0.0, 1.0)
        )
        if conf < self.conf_threshold:
            return None
        rows, cols = np.nonzero(valid)
        seed_index = min(int(pick * len(rows)), len(rows) - 1)
        r0, c0 = rows[seed_index], cols[seed_index]
        height, width = depth.shape
        radius = radius_frac * width
        v, u = np.ogrid[:height, :width]
        disc = (v - r0) ** 2 + (u - c0) ** 2 <= radius**2
        with np.errstate(invalid="ignore"):
            mask = disc & valid & (np.abs(depth - depth[r0, c0]) <= params.hallucination_depth_band_m)
        if mask.sum() < _MIN_HALLUCINATION_PX:
            return None
        (found,) = ndimage.find_objects(mask.astype(np.int32))
        return mask, _box(*found), conf
