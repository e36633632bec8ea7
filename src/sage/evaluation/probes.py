"""Measurements taken around the cores while the synchronous runner drives them, without changing them.

Two probes are installed on the core *instances* of one episode (an instance attribute shadows the
class's method; the runner calls through the instance, so it calls the probe, which calls the core):

- :class:`StageClock` times every call of each stage (render, score, detect, integrate, query, tick,
  ...) on the wall clock: where the time goes, and the rate each component could sustain (E5). This is
  measurement of the harness, not part of any core, so reading the clock here is fine.
- :class:`DetectionProbe` records, per detection track of the coordinator, the fused score s_fused
  (thesis eq. 38) each time an observation arrives, and which simulator instance the track's
  observations came from (the sim detector backend reports the truth id behind each detection). That
  is what the precision-recall analysis of E4 sweeps its threshold over, replaying the robot's own
  commitment rule (sustain time, two-stage confirmation) on each track's observations.
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sage.services.coordinator.config import DetectionConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.detector.core import DetectionResult
from sage.stack import Cores

STAGES: dict[str, tuple[str, ...]] = {
    "sim": ("step", "render_rgbd", "occupancy"),
    "scorer": ("score",),
    "detector": ("detect",),
    "memory": ("integrate", "query"),
    "coordinator": ("on_pose", "on_occupancy", "on_similarity", "on_detections", "tick"),
}
"""The methods timed on each core, as ``component.method`` stages."""

_STAMP_TOLERANCE_S = 1e-9
"""A track touched by a frame has ``last_seen_s`` equal to the stamp the frame was fused with."""


class StageClock:
    """Wall-clock durations of each stage's calls since the last :meth:`reset`."""

    def __init__(self) -> None:
        self._samples: dict[str, list[float]] = defaultdict(list)

    def wrap(self, stage: str, method: Callable[..., Any]) -> Callable[..., Any]:
        samples = self._samples

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                samples[stage].append(time.perf_counter() - t0)

        return timed

    def reset(self) -> None:
        self._samples.clear()

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage: calls, total seconds, median and 90th percentile milliseconds."""
        out = {}
        for stage, values in sorted(self._samples.items()):
            a = np.asarray(values)
            out[stage] = {
                "calls": int(a.size),
                "total_s": float(a.sum()),
                "median_ms": float(np.median(a) * 1e3),
                "p90_ms": float(np.percentile(a, 90) * 1e3),
            }
        return out


@dataclass
class TrackRecord:
    """One coordinator detection track: its s_fused at every observation, and its truth."""

    track_id: int
    observations: list[tuple[float, float]] = field(default_factory=list)
    """(seconds since the query started, s_fused) for every observation of the track: what the
    sustain rule is replayed on post hoc."""
    truth_weight: dict[int, float] = field(default_factory=dict)
    """Summed detector confidence per simulator instance id (0: hallucination) of its observations."""

    @property
    def truth_id(self) -> int:
        """The instance that contributed most confidence to the track."""
        return max(self.truth_weight.items(), key=lambda kv: (kv[1], -kv[0]))[0] if self.truth_weight else 0

    @property
    def max_score(self) -> float:
        return max((s for _, s in self.observations), default=0.0)


class DetectionProbe:
    """Records per-track s_fused and truth for one query at a time (see module docstring).

    The detector's result of a frame is kept until the coordinator has fused that frame's nodes
    (``on_detections``); then the tracks touched at that stamp are matched to the nodes they took.
    """

    def __init__(self, coordinator: CoordinatorCore) -> None:
        self._coordinator = coordinator
        self._last: DetectionResult | None = None
        self._tracks: dict[int, TrackRecord] = {}
        self._start_s = 0.0

    def start(self, now_s: float) -> None:
        """A new query: forget the last one's tracks (the coordinator resets its own at task start)."""
        self._last = None
        self._tracks = {}
        self._start_s = now_s

    def on_detect(self, result: DetectionResult) -> None:
        """The detector's answer for the newest frame."""
        self._last = result

    def on_fused(self, stamp_s: float) -> None:
        """The coordinator fused the newest frame's nodes at ``stamp_s`` (eqs. 33 to 38)."""
        result, self._last = self._last, None
        if result is None or result.detections.truth_ids is None or not result.nodes:
            return
        truth = result.detections.truth_ids
        for track in self._coordinator.world.detections.active.values():  # the tracks just fused are active
            if abs(track.last_seen_s - stamp_s) > _STAMP_TOLERANCE_S:
                continue
            # the track's latest observation set its s_det to that node's confidence (detections.py)
            node = min(
                result.nodes,
                key=lambda n: (
                    abs(float(n.confidence) - track.s_det),
                    float(np.hypot(*(np.asarray(n.centroid)[:2] - track.xy))),
                ),
            )
            record = self._tracks.setdefault(track.track_id, TrackRecord(track.track_id))
            tid = int(truth[node.instance_id - 1])
            record.truth_weight[tid] = record.truth_weight.get(tid, 0.0) + float(node.confidence)
            record.observations.append((round(stamp_s - self._start_s, 3), float(track.s_fused)))

    def tracks(self) -> list[TrackRecord]:
        return [self._tracks[k] for k in sorted(self._tracks)]


def install_probes(cores: Cores, clock: StageClock, detections: DetectionProbe) -> None:
    """Wrap the stage methods of ``cores`` with ``clock``, and feed ``detections`` from the detector's
    results and the coordinator's fusion of them."""
    for component, methods in STAGES.items():
        core = getattr(cores, component)
        for name in methods:
            setattr(core, name, clock.wrap(f"{component}.{name}", getattr(core, name)))
    detect, fuse = cores.detector.detect, cores.coordinator.on_detections

    def detect_and_keep(*args: Any, **kwargs: Any) -> DetectionResult:
        result: DetectionResult = detect(*args, **kwargs)
        detections.on_detect(result)
        return result

    def fuse_and_record(*args: Any, **kwargs: Any) -> bool:
        accepted: bool = fuse(*args, **kwargs)
        if accepted:
            detections.on_fused(float(kwargs["stamp_s"] if "stamp_s" in kwargs else args[1]))
        return accepted

    for core, name, probe in (
        (cores.detector, "detect", detect_and_keep),
        (cores.coordinator, "on_detections", fuse_and_record),
    ):
        setattr(core, name, probe)


def track_json(
    record: TrackRecord, categories: Mapping[int, str], targets: Collection[str]
) -> dict[str, Any]:
    """A track as stored in the results: truth instance, whether it is a target (an instance of one
    of the query's ``targets`` categories), and (time, s_fused) of every observation."""
    return {
        "track": record.track_id,
        "truth": record.truth_id,
        "target": categories.get(record.truth_id) in targets,
        "observations": [[t, round(s, 4)] for t, s in record.observations],
    }


def commit_rule(config: DetectionConfig) -> dict[str, float]:
    """The robot's commitment rule as stored with each query, so post-hoc labels replay the run's own."""
    return {
        "soft_threshold": config.soft_threshold,
        "hard_threshold": config.hard_threshold,
        "sustained_s": config.sustained_s,
        "max_gap_s": config.max_gap_s,
    }
