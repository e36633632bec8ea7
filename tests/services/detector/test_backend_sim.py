"""The sim detector behaves like a sensor: it finds what the prompt means, rarely fires on unrelated
objects, prefers large, close, untruncated instances, hallucinates now and then, and is reproducible."""

from __future__ import annotations

import numpy as np
import pytest

from sage.bench.perception import SyntheticFrame, SyntheticObject, synthetic_frame
from sage.services.detector.backend_sim import SimDetectorBackend, visibility
from sage.services.detector.config import DetectorConfig, SimDetectorConfig
from sage.services.detector.core import DETECTOR_BACKENDS, DetectorCore

FRAMES = 150


@pytest.fixture(scope="module")
def core() -> DetectorCore:
    config = DetectorConfig()
    return DetectorCore(config, DETECTOR_BACKENDS.build(config))


def centred(category: str, side: int, depth_m: float = 2.0, instance_id: int = 1) -> SyntheticObject:
    rows, cols = (120 - side // 2, 120 + side // 2), (160 - side // 2, 160 + side // 2)
    return SyntheticObject(instance_id, category, rows, cols, depth_m)


def rates(
    core: DetectorCore, frame: SyntheticFrame, prompt: str, instance_id: int = 1
) -> tuple[float, float]:
    """Fraction of frames in which the instance is detected, and its mean confidence when it is."""
    hits, confidences = 0, []
    for seq in range(FRAMES):
        result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, prompt, frame.truth, seq)
        truth_ids = result.detections.truth_ids
        assert truth_ids is not None
        mine = truth_ids == instance_id
        hits += bool(mine.any())
        confidences.extend(result.detections.scores[mine].tolist())
    return hits / FRAMES, float(np.mean(confidences)) if confidences else 0.0


def test_couch_finds_sofas(core: DetectorCore) -> None:
    rate, confidence = rates(core, synthetic_frame([centred("sofa", 100)], "living room"), "couch")
    assert rate > 0.85
    assert confidence > 0.8


def test_an_unrelated_prompt_rarely_fires(core: DetectorCore) -> None:
    frame = synthetic_frame([centred("sofa", 100)], "living room")
    for prompt in ("toilet", "refrigerator", "bathtub"):
        rate, confidence = rates(core, frame, prompt)
        assert rate < 0.08, prompt
        assert confidence < 0.5, prompt


def test_a_similar_category_is_confused_sometimes_with_lower_confidence(core: DetectorCore) -> None:
    frame = synthetic_frame([centred("chair", 100)], "living room")
    chair_rate, chair_conf = rates(core, frame, "chair")
    sofa_rate, sofa_conf = rates(core, frame, "sofa")
    toilet_rate, _ = rates(core, frame, "toilet")
    assert chair_rate > sofa_rate > toilet_rate
    assert 0.1 < sofa_rate < 0.6
    assert sofa_conf < chair_conf


def test_a_larger_target_is_found_more_often_and_more_confidently(core: DetectorCore) -> None:
    found = [rates(core, synthetic_frame([centred("bed", side)]), "bed") for side in (12, 24, 48)]
    assert found[0][0] < found[1][0] < found[2][0]
    assert found[0][1] < found[1][1] < found[2][1]


def test_a_closer_target_is_found_more_often_and_more_confidently(core: DetectorCore) -> None:
    found = [rates(core, synthetic_frame([centred("bed", 60, depth)]), "bed") for depth in (8.0, 6.5, 3.0)]
    assert found[0][0] < found[1][0] < found[2][0]
    assert found[0][1] < found[1][1] < found[2][1]


def test_truncation_at_the_border_lowers_visibility() -> None:
    params = SimDetectorConfig()
    whole = visibility(0.05, 0, 2.0, params)
    cut = visibility(0.05, 2, 2.0, params)
    assert cut == pytest.approx(whole * (1 - params.truncation_penalty / 2))
    assert visibility(0.05, 0, float("nan"), params) == 0.0


def test_hallucinations_are_rare_seeded_and_lie_on_one_surface() -> None:
    frame = synthetic_frame([], "kitchen")
    config = DetectorConfig(sim=SimDetectorConfig(hallucination_rate_per_frame=0.2))
    core = DetectorCore(config, DETECTOR_BACKENDS.build(config))
    spurious = 0
    for seq in range(100):
        result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "oven", frame.truth, seq)
        if len(result.detections):
            spurious += 1
            assert result.detections.truth_ids is not None
            assert result.detections.truth_ids.tolist() == [0]
            mask = result.detections.masks[0]
            assert mask.sum() >= 50
            assert np.ptp(frame.depth[mask]) <= config.sim.hallucination_depth_band_m * 2
    assert 8 <= spurious <= 35


def test_same_seed_and_seq_give_the_same_detections(core: DetectorCore) -> None:
    frame = synthetic_frame([centred("chair", 80), SyntheticObject(2, "sofa", (10, 60), (10, 100), 3.0)])
    config = DetectorConfig()
    other = DetectorCore(config, DETECTOR_BACKENDS.build(config))
    for seq in (0, 7, 123):
        a = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "sofa", frame.truth, seq)
        b = other.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "sofa", frame.truth, seq)
        np.testing.assert_array_equal(a.detections.scores, b.detections.scores)
        np.testing.assert_array_equal(a.detections.masks, b.detections.masks)
        assert [n.instance_id for n in a.nodes] == [n.instance_id for n in b.nodes]
    scores = {
        tuple(
            core.detect(
                frame.rgb, frame.depth, frame.K, frame.T_map_cam, "sofa", frame.truth, s
            ).detections.scores
        )
        for s in range(10)
    }
    assert len(scores) > 1


def test_detections_are_sorted_masks_are_instances_and_nodes_follow(core: DetectorCore) -> None:
    frame = synthetic_frame([centred("sofa", 80), SyntheticObject(2, "sofa", (10, 60), (10, 100), 3.0)])
    result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "sofa", frame.truth, 1)
    detections = result.detections
    assert len(detections) == 2
    assert np.all(np.diff(detections.scores) <= 0)
    assert detections.labels == ("sofa", "sofa")
    assert detections.truth_ids is not None
    for mask, truth_id, box in zip(detections.masks, detections.truth_ids, detections.boxes, strict=True):
        np.testing.assert_array_equal(mask, frame.truth.instance_ids == truth_id)
        rows, cols = np.nonzero(mask)
        assert box.tolist() == [cols.min(), rows.min(), cols.max() + 1, rows.max() + 1]
    assert sorted(node.instance_id for node in result.nodes) == [1, 2]


def test_the_sim_backend_needs_ground_truth(core: DetectorCore) -> None:
    frame = synthetic_frame([])
    with pytest.raises(ValueError, match="needs the simulator's ground truth"):
        core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "bed", None, 0)


def test_the_backend_uses_the_configured_threshold_and_cap() -> None:
    objects = [SyntheticObject(i, "chair", (10 * i, 10 * i + 8), (20, 60), 2.0) for i in range(1, 12)]
    frame = synthetic_frame(objects)
    backend = SimDetectorBackend(SimDetectorConfig(), conf_threshold=0.0, max_detections=3, depth_max_m=10.0)
    detections = backend.detect(frame.rgb, frame.depth, "chair", frame.truth, 0)
    assert len(detections) == 3
