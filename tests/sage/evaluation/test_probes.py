"""The probes: stage timing, and per-track fused scores matched to the detector's truth ids."""

from __future__ import annotations

import numpy as np
import pytest

from sage.evaluation.probes import DetectionProbe, StageClock, TrackRecord, track_json
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.observations import DetectionObservation
from sage.services.detector.core import DetectionResult, Detections2D
from sage.services.detector.lifting import DetectionNode


def _result(nodes: list[tuple[tuple[float, float, float], float]], truth: list[int]) -> DetectionResult:
    n = len(nodes)
    detections = Detections2D(
        boxes=np.zeros((n, 4), np.float32),
        scores=np.array([c for _, c in nodes], np.float32),
        masks=np.zeros((n, 4, 4), bool),
        labels=("x",) * n,
        truth_ids=np.array(truth, np.int32),
    )
    lifted = tuple(DetectionNode(k + 1, np.array(p), c, 100) for k, (p, c) in enumerate(nodes))
    return DetectionResult(detections=detections, nodes=lifted)


def test_stage_clock_summarises_calls() -> None:
    clock = StageClock()
    double = clock.wrap("x.double", lambda v: 2 * v)
    assert [double(i) for i in range(5)] == [0, 2, 4, 6, 8]
    summary = clock.summary()["x.double"]
    assert summary["calls"] == 5 and summary["total_s"] >= 0.0 and summary["p90_ms"] >= summary["median_ms"]
    clock.reset()
    assert clock.summary() == {}


def test_tracks_take_the_truth_of_their_observations() -> None:
    coordinator = CoordinatorCore(CoordinatorConfig())
    coordinator.on_occupancy(np.zeros((100, 100), np.int8), 0.05, (0.0, 0.0))
    coordinator.on_pose(1.0, 1.0, 0.0, 0.0)
    coordinator.start_task("q1", "bed", now_s=0.0)
    probe = DetectionProbe(coordinator)
    probe.start(0.0)
    frames = [
        (1.0, [((3.0, 1.0, 0.5), 0.4), ((1.0, 4.0, 0.5), 0.3)], [7, 0]),  # the bed, and a hallucination
        (2.0, [((3.05, 1.0, 0.5), 0.7)], [7]),  # the bed again, more confident
        (3.0, [((3.0, 1.05, 0.5), 0.5)], [7]),  # less confident: the track's maximum stays
    ]
    for stamp, nodes, truth in frames:
        probe.on_detect(_result(nodes, truth))
        assert coordinator.on_detections(
            [DetectionObservation(k + 1, p, c) for k, (p, c) in enumerate(nodes)], stamp
        )
        probe.on_fused(stamp)
    tracks = {t.truth_id: t for t in probe.tracks()}
    assert set(tracks) == {7, 0}
    bed = tracks[7]
    assert [t for t, _ in bed.observations] == [1.0, 2.0, 3.0]
    assert bed.observations[2][1] == pytest.approx(coordinator.world.detections.tracks[bed.track_id].s_fused)
    assert bed.max_score == bed.observations[1][1] > bed.observations[2][1]  # the 0.7 frame
    assert bed.truth_weight[7] == pytest.approx(0.4 + 0.7 + 0.5, abs=1e-6)
    as_json = track_json(bed, {7: "bed"}, ("bed",))
    assert as_json["target"] and as_json["truth"] == 7
    assert not track_json(tracks[0], {7: "bed"}, ("bed",))["target"]
    probe.start(5.0)
    assert probe.tracks() == []


def test_truth_is_the_instance_with_the_most_confidence() -> None:
    record = TrackRecord(1, truth_weight={3: 0.5, 4: 1.2, 0: 0.1})
    assert record.truth_id == 4
    assert TrackRecord(2).truth_id == 0 and TrackRecord(2).max_score == 0.0
