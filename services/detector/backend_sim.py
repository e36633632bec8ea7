"""The sim detector: a sensor model of a promptable detector built on the simulator's instance ids.

A real detector's errors are mostly *persistent*: the same chair, seen from the same kind of
viewpoint, gets much the same confidence every time, and a sink that looks like a toilet to it looks
like one in every frame. Independent per-frame noise would instead let a track's running maximum climb
with the number of views, so that any target seen often enough ends up confidently detected. So:

- each visible instance has a quality ``r * v``: the relevance ``r`` of its category to the prompt (a
  logistic of their text cosine: "couch" finds sofas) and how well it is seen, ``v`` (pixel area,
  truncation at the image border, distance);
- each (instance, prompt) pair draws once, from a stream seeded by the instance id, its category and
  the prompt, a confidence offset (``quality_offset_std``), whether it is a *lookalike* (instances of
  a similar category, cosine near ``lookalike_cosine_midpoint`` and above, are with a share up to
  ``lookalike_rate`` taken for the prompt with a relevance drawn from ``lookalike_relevance``) and
  whether it is a persistent *miss* (``miss_rate``: an odd-looking object the detector never gets
  right, relevance at most ``miss_relevance``);
- a lookalike's confusion depends on the view: the larger the instance appears in the image, the
  more of the detail that tells it from the prompt's category the detector sees, so the lookalike's
  raised relevance fades toward its category's own by up to ``lookalike_detail_drop`` as the detail
  ``1 - exp(-share / lookalike_detail_scale_fraction_of_image)`` grows (a bathtub seen small across a
  room may pass for a toilet, filling the image from a metre it does not), while a true target's
  confidence rises with its size (the visibility ``v``); this is what lets the two-stage
  verification of the behavior tree (approach, then confirm close up) reject distractors;
- per frame an instance is detected with probability ``detect_prob_max * r * v`` and confidence
  ``conf_floor + (conf_ceiling - conf_floor) * r * v + offset`` plus small noise (``conf_noise_std``);
- rarely (``hallucination_rate_per_window``) a window of ``hallucination_window_frames`` frame seqs
  holds a hallucination: one visible object of another category is labelled as the prompt while it
  stays in view in that window, with a confidence drawn for the window. Hallucinations sit on real
  objects, never on bare walls, and last a few detector frames.

Masks are the instances' exact pixels. The ids are the scene's object ids, so the persistent draws are
the same across frames and episodes of one scene. ``Detections2D.truth_ids`` is the instance behind
each detection, 0 for a hallucination. This is a model for testing the method, not a claim about
YOLO-E (DESIGN.md section 5.3); docs/perception.md shows its calibration.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import TextEncoder, shared_text_encoder

from .config import SimDetectorConfig
from .core import Detections2D
from .lifting import valid_depth

_FRAME_STREAM, _PAIR_STREAM, _WINDOW_STREAM, _PICK_STREAM = 1, 2, 3, 4
_MAX_CACHED_PAIRS = 100_000


def _logistic(x: np.ndarray | float) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.asarray(x, dtype=np.float64)))


def text_key(text: str) -> int:
    """A stable 63-bit key of a string (Python's ``hash`` changes between processes)."""
    return int.from_bytes(hashlib.blake2b(text.encode(), digest_size=8).digest(), "little") >> 1


def relevance(cosine: np.ndarray | float, params: SimDetectorConfig) -> np.ndarray:
    """How strongly a category answers the prompt: a logistic of their text cosine."""
    return _logistic((np.asarray(cosine) - params.relevance_midpoint) / params.relevance_width)


def lookalike_share(cosine: np.ndarray | float, params: SimDetectorConfig) -> np.ndarray:
    """Share of a category's instances that persistently look like the prompt."""
    return params.lookalike_rate * _logistic(
        (np.asarray(cosine) - params.lookalike_cosine_midpoint) / params.lookalike_cosine_width
    )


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


def detail(area_share: float, params: SimDetectorConfig) -> float:
    """How much of an instance's distinguishing detail a view shows, in [0, 1): its apparent size.

    ``1 - exp(-share / lookalike_detail_scale_fraction_of_image)``. It grows more slowly than the area
    factor of :func:`visibility` (which saturates once an instance is clearly visible), so that an
    instance can be found easily yet still be told apart only when seen large.
    """
    return float(1.0 - np.exp(-area_share / params.lookalike_detail_scale_fraction_of_image))


def view_relevance(
    category_relevance: float, pair_relevance: float, area_share: float, params: SimDetectorConfig
) -> float:
    """A pair's relevance in one view: a lookalike's raised relevance fades as the view shows detail.

    ``pair_relevance`` is the persistent one (:meth:`SimDetectorBackend.effective_relevance`); only
    the part above the category's own relevance (the confusion) depends on the view, by the factor
    ``1 - lookalike_detail_drop * detail(share)``. Targets, unrelated objects and persistent misses
    have no such part and keep their relevance in every view.
    """
    confusion = pair_relevance - category_relevance
    if confusion <= 0.0:
        return pair_relevance
    return category_relevance + confusion * (1.0 - params.lookalike_detail_drop * detail(area_share, params))


@dataclass(frozen=True)
class PairDraws:
    """What is drawn once per (instance, prompt): the confidence offset and the lookalike draws."""

    offset: float
    miss_draw: float
    lookalike_draw: float
    lookalike_relevance: float


@dataclass(frozen=True)
class InstanceView:
    """One labelled instance in a frame: its pixels, box and how well it is seen (prompt-free)."""

    instance_id: int
    category: str
    mask: np.ndarray
    box: np.ndarray
    pixels: int
    visibility: float


@dataclass(frozen=True)
class SimView:
    """The prompt-independent part of a frame's detection: every labelled instance in view, id order."""

    height: int
    width: int
    instances: tuple[InstanceView, ...]


def _box(rows: slice, cols: slice) -> np.ndarray:
    return np.array([cols.start, rows.start, cols.stop, rows.stop], dtype=np.float32)


class SimDetectorBackend:
    """Turns the simulator's instance ids into detections with persistent errors (module docstring)."""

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
        self._cosine: dict[tuple[str, str], float] = {}
        self._pairs: dict[tuple[int, str, str], PairDraws] = {}
        self._relevance: dict[tuple[int, str, str], float] = {}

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
        return self.detect_in(self.view(depth, truth), prompt, seq)

    def view(self, depth: np.ndarray, truth: SimTruth) -> SimView:
        """Masks, boxes and visibility of every labelled instance in view (shared by all prompts)."""
        ids = truth.instance_ids
        height, width = ids.shape
        valid = valid_depth(depth, 0.0, self._depth_max_m)
        instances = []
        for index, found in enumerate(ndimage.find_objects(ids)):
            instance_id = index + 1
            if found is None or instance_id not in truth.categories:
                continue
            rows, cols = found
            mask = np.zeros((height, width), dtype=bool)
            mask[rows, cols] = ids[rows, cols] == instance_id
            in_range = mask & valid
            distance = float(np.median(depth[in_range])) if in_range.any() else float("nan")
            touched = int(rows.start == 0) + int(cols.start == 0) + int(rows.stop == height)
            touched += int(cols.stop == width)
            pixels = int(mask.sum())
            v = visibility(pixels / mask.size, touched, distance, self.params)
            instances.append(
                InstanceView(instance_id, truth.categories[instance_id], mask, _box(rows, cols), pixels, v)
            )
        return SimView(height, width, tuple(instances))

    def detect_in(self, view: SimView, prompt: str, seq: int) -> Detections2D:
        """Detections of ``prompt`` in an analysed frame; ``seq`` picks the frame's noise stream."""
        params = self.params
        frame = np.random.default_rng([params.seed, _FRAME_STREAM, seq])
        spurious = self._hallucinated(view, prompt, seq)
        found: list[tuple[float, InstanceView, int]] = []
        image_px = view.height * view.width
        for instance in view.instances:
            draw, noise = frame.random(), frame.standard_normal()
            r = view_relevance(
                float(relevance(self.cosine(instance.category, prompt), params)),
                self.effective_relevance(instance.instance_id, instance.category, prompt),
                instance.pixels / image_px,
                params,
            )
            if spurious is not None and instance.instance_id == spurious[0]:
                conf = spurious[1] + params.conf_noise_std * noise
                truth_id = 0
            else:
                quality = r * instance.visibility
                if draw >= params.detect_prob_max * quality:
                    continue
                offset = self.pair_draws(instance.instance_id, instance.category, prompt).offset
                conf = params.conf_floor + (params.conf_ceiling - params.conf_floor) * quality + offset
                conf += params.conf_noise_std * noise
                truth_id = instance.instance_id
            conf = float(np.clip(conf, 0.0, 1.0))
            if conf >= self.conf_threshold:
                found.append((conf, instance, truth_id))
        if not found:
            return Detections2D.empty(view.height, view.width, with_truth=True)
        found.sort(key=lambda item: -item[0])  # stable: ties keep id order
        kept = found[: self.max_detections]
        return Detections2D(
            boxes=np.stack([instance.box for _, instance, _ in kept]),
            scores=np.asarray([conf for conf, _, _ in kept], dtype=np.float32),
            masks=np.stack([instance.mask for _, instance, _ in kept]),
            labels=(prompt,) * len(kept),
            truth_ids=np.asarray([truth_id for _, _, truth_id in kept], dtype=np.int32),
        )

    def cosine(self, category: str, prompt: str) -> float:
        """Text cosine of a category and the prompt (cached: categories and prompts repeat)."""
        key = (category, prompt)
        if key not in self._cosine:
            embeddings = self._encoder.encode([category, prompt])
            self._cosine[key] = float(embeddings[0] @ embeddings[1])
        return self._cosine[key]

    def pair_draws(self, instance_id: int, category: str, prompt: str) -> PairDraws:
        """The draws that stay with one (instance, prompt) pair over frames and episodes of a scene."""
        key = (instance_id, category, prompt)
        draws = self._pairs.get(key)
        if draws is None:
            if len(self._pairs) >= _MAX_CACHED_PAIRS:
                self._pairs.clear()
            params = self.params
            rng = np.random.default_rng(
                [params.seed, _PAIR_STREAM, instance_id, text_key(category), text_key(prompt)]
            )
            offset = float(params.quality_offset_std * rng.standard_normal())
            miss, lookalike = float(rng.random()), float(rng.random())
            draws = PairDraws(offset, miss, lookalike, float(rng.uniform(*params.lookalike_relevance)))
            self._pairs[key] = draws
        return draws

    def effective_relevance(self, instance_id: int, category: str, prompt: str) -> float:
        """The category's relevance, raised for a lookalike and capped for a persistent miss."""
        key = (instance_id, category, prompt)
        if key not in self._relevance:
            if len(self._relevance) >= _MAX_CACHED_PAIRS:
                self._relevance.clear()
            self._relevance[key] = self._pair_relevance(instance_id, category, prompt)
        return self._relevance[key]

    def _pair_relevance(self, instance_id: int, category: str, prompt: str) -> float:
        params = self.params
        cosine = self.cosine(category, prompt)
        r = float(relevance(cosine, params))
        draws = self.pair_draws(instance_id, category, prompt)
        if draws.lookalike_draw < float(lookalike_share(cosine, params)):
            r = max(r, draws.lookalike_relevance)
        if draws.miss_draw < params.miss_rate:
            r = min(r, params.miss_relevance)
        return r

    def _hallucinated(self, view: SimView, prompt: str, seq: int) -> tuple[int, float] | None:
        """The instance carrying this window's hallucination, if any, and the window's confidence.

        The object is the visible eligible one (another category, not a lookalike, large enough) with the
        lowest pick draw of the window, so it stays the same while it stays in view.
        """
        params = self.params
        window = seq // params.hallucination_window_frames
        rng = np.random.default_rng([params.seed, _WINDOW_STREAM, window, text_key(prompt)])
        active, z = rng.random() < params.hallucination_rate_per_window, rng.standard_normal()
        if not active:
            return None
        best: tuple[float, int] | None = None
        for instance in view.instances:
            if instance.pixels < params.hallucination_min_px:
                continue
            if self.effective_relevance(instance.instance_id, instance.category, prompt) >= 0.5:
                continue
            pick = float(
                np.random.default_rng([params.seed, _PICK_STREAM, window, instance.instance_id]).random()
            )
            if best is None or pick < best[0]:
                best = (pick, instance.instance_id)
        if best is None:
            return None
        return best[1], params.hallucination_conf_mean + params.hallucination_conf_std * float(z)
