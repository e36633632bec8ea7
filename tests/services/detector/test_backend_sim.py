"""The sim detector behaves like a sensor with persistent errors: it finds what the prompt means,
gives one instance much the same confidence in every frame (instances differ), confuses specific
instances of similar categories every time and others never, lets such a confusion fade when the
instance is seen large (close up) while a target's confidence rises, prefers large, close, untruncated
instances, hallucinates rarely, briefly and only on objects, and is reproducible."""

from __future__ import annotations

import numpy as np
import pytest

from sage.bench.perception import SyntheticFrame, SyntheticObject, synthetic_frame
from sage.services.detector.backend_sim import (
    SimDetectorBackend,
    detail,
    relevance,
    view_relevance,
    visibility,
)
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


def over_instances(
    core: DetectorCore,
    category: str,
    prompt: str,
    instances: int = 60,
    frames: int = 20,
    side: int = 100,
    depth_m: float = 2.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Per instance id (one object each, same view): detection rate and mean confidence when detected."""
    rate, conf = np.zeros(instances), np.zeros(instances)
    for k in range(instances):
        frame = synthetic_frame([centred(category, side, depth_m, instance_id=k + 1)])
        hits = []
        for seq in range(frames):
            result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, prompt, frame.truth, seq)
            assert result.detections.truth_ids is not None
            hits.extend(result.detections.scores[result.detections.truth_ids == k + 1].tolist())
        rate[k], conf[k] = len(hits) / frames, np.mean(hits) if hits else 0.0
    return rate, conf


def test_couch_finds_sofas(core: DetectorCore) -> None:
    rate, confidence = over_instances(core, "sofa", "couch")
    assert rate.mean() > 0.85
    assert confidence[rate > 0].mean() > 0.8


def test_an_unrelated_prompt_rarely_fires(core: DetectorCore) -> None:
    for prompt in ("refrigerator", "bathtub", "oven"):  # text cosine with sofa 0.27 to 0.33
        rate, confidence = over_instances(core, "sofa", prompt, frames=10)
        assert rate.mean() < 0.05, prompt
        assert confidence.max() < 0.5, prompt


def test_an_instance_keeps_its_confidence_and_instances_differ(core: DetectorCore) -> None:
    frame = synthetic_frame([centred("bed", 100)])
    scores = []
    for seq in range(FRAMES):
        result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, "bed", frame.truth, seq)
        scores.extend(result.detections.scores.tolist())
    params = SimDetectorConfig()
    assert len(scores) > FRAMES * 0.8
    assert np.std(scores) == pytest.approx(params.conf_noise_std, rel=0.3)
    _, means = over_instances(core, "bed", "bed", instances=80, frames=8)
    unclipped = means[(means > 0.3) & (means < 0.97)]
    assert np.std(unclipped) > 2 * params.conf_noise_std


def test_similar_categories_are_confused_on_specific_instances_every_time(core: DetectorCore) -> None:
    # seen across a room (40 px square at 3 m, 2 % of the image), where confusions are strongest
    rate, confidence = over_instances(core, "bathtub", "toilet", instances=120, side=40, depth_m=3.0)
    lookalikes = rate >= 0.3  # text cosine 0.49
    assert 0.15 < lookalikes.mean() < 0.65
    assert np.all(rate[~lookalikes] <= 0.1)  # the others are (nearly) never taken for a toilet
    assert confidence[lookalikes].mean() > 0.55
    toilet_rate, _ = over_instances(core, "toilet", "toilet", instances=20, side=40, depth_m=3.0)
    assert toilet_rate.mean() > rate.mean()


def test_view_relevance_fades_only_a_lookalikes_confusion() -> None:
    params = SimDetectorConfig(lookalike_detail_scale_fraction_of_image=0.08, lookalike_detail_drop=0.7)
    assert detail(0.0, params) == 0.0
    assert detail(0.08, params) == pytest.approx(1.0 - np.exp(-1.0))
    # a lookalike of an unrelated category (relevance 0) raised to 0.85: at a share of 0.08 the
    # confusion keeps 1 - 0.7 * 0.632 = 0.557 of itself, 0.474; at share 0 all of it
    assert view_relevance(0.0, 0.85, 0.08, params) == pytest.approx(0.85 * (1.0 - 0.7 * (1.0 - np.exp(-1.0))))
    assert view_relevance(0.0, 0.85, 0.0, params) == pytest.approx(0.85)
    assert view_relevance(0.2, 0.85, 1.0, params) == pytest.approx(
        0.2 + 0.65 * (1.0 - 0.7 * (1.0 - np.exp(-12.5)))
    )
    # targets and unrelated objects have no confusion, persistent misses lie below their category
    for category, pair in ((1.0, 1.0), (0.001, 0.001), (1.0, 0.15)):
        assert view_relevance(category, pair, 0.5, params) == pair


def lookalike_ids(backend: SimDetectorBackend, category: str, prompt: str, count: int) -> list[int]:
    """The first ``count`` instance ids whose pair with ``prompt`` is a lookalike."""
    ids = [
        i
        for i in range(1, 400)
        if backend.effective_relevance(i, category, prompt)
        > relevance(backend.cosine(category, prompt), backend.params) + 0.3
    ]
    assert len(ids) >= count
    return ids[:count]


def seen_as(
    core: DetectorCore, category: str, prompt: str, instance_id: int, side: int, depth_m: float
) -> tuple[float, float]:
    """One centred instance over 40 frames: detection rate, and mean confidence when detected."""
    frame = synthetic_frame([centred(category, side, depth_m, instance_id=instance_id)])
    scores: list[float] = []
    for seq in range(40):
        result = core.detect(frame.rgb, frame.depth, frame.K, frame.T_map_cam, prompt, frame.truth, seq)
        assert result.detections.truth_ids is not None
        scores.extend(result.detections.scores[result.detections.truth_ids == instance_id].tolist())
    return len(scores) / 40, float(np.mean(scores)) if scores else 0.0


def test_a_lookalike_fades_close_up_while_a_target_rises(core: DetectorCore) -> None:
    """The two-stage verification rests on this: a candidate seen across the room (40 px at 3 m, 2 %
    of the image) is approached and seen close up (200 px at 0.8 m, 52 %); a bathtub that passed
    for a toilet from afar is then found less often and less confidently, a toilet more."""
    backend = core.backend
    assert isinstance(backend, SimDetectorBackend)
    far, near = (40, 3.0), (200, 0.8)
    for instance_id in lookalike_ids(backend, "bathtub", "toilet", 5):
        across = seen_as(core, "bathtub", "toilet", instance_id, *far)
        close = seen_as(core, "bathtub", "toilet", instance_id, *near)
        assert across[0] > 0.3 and across[1] > 0.5, instance_id  # a real confusion from afar
        assert close[0] < across[0] and close[1] < across[1] - 0.15, instance_id
    for instance_id in range(1, 6):
        across = seen_as(core, "toilet", "toilet", instance_id, *far)
        close = seen_as(core, "toilet", "toilet", instance_id, *near)
        assert close[0] > across[0] and close[1] > across[1], instance_id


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


def test_hallucinations_sit_on_objects_last_one_window_and_never_on_bare_walls() -> None:
    params = SimDetectorConfig(hallucination_rate_per_window=0.3)
    config = DetectorConfig(sim=params)
    core = DetectorCore(config, DETECTOR_BACKENDS.build(config))
    empty = synthetic_frame([], "kitchen")
    cabinet = synthetic_frame([centred("cabinet", 60), SyntheticObject(2, "rug", (200, 240), (0, 320), 1.5)])
    windows: dict[int, set[int]] = {}
    for seq in range(400):
        nothing = core.detect(empty.rgb, empty.depth, empty.K, empty.T_map_cam, "oven", empty.truth, seq)
        assert len(nothing.detections) == 0
        result = core.detect(
            cabinet.rgb, cabinet.depth, cabinet.K, cabinet.T_map_cam, "oven", cabinet.truth, seq
        )
        detections = result.detections
        assert detections.truth_ids is not None
        spurious = detections.truth_ids == 0
        carriers = {int(cabinet.truth.instance_ids[mask].max()) for mask in detections.masks[spurious]}
        for mask in detections.masks[spurious]:
            assert np.unique(cabinet.truth.instance_ids[mask]).size == 1  # one object's exact pixels
        windows.setdefault(seq // params.hallucination_window_frames, set()).update(carriers)
    active = [w for w, c in windows.items() if c]
    assert 0.15 < len(active) / len(windows) < 0.45
    assert all(len(windows[w]) == 1 for w in active)  # one object per window, in every frame of it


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
    dimmer = DetectorConfig(sim=SimDetectorConfig(conf_ceiling=0.6))  # no confidence clipped at 1
    varied = DetectorCore(dimmer, DETECTOR_BACKENDS.build(dimmer))
    scores = {
        tuple(
            varied.detect(
                frame.rgb, frame.depth, frame.K, frame.T_map_cam, "sofa", frame.truth, s
            ).detections.scores
        )
        for s in range(10)
    }
    assert len(scores) > 1  # the frame's seq picks the per-frame noise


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


def test_the_persistent_draws_follow_the_instance_and_prompt_across_episodes() -> None:
    params = SimDetectorConfig()
    one = SimDetectorBackend(params, conf_threshold=0.25, max_detections=50, depth_max_m=10.0)
    other = SimDetectorBackend(params, conf_threshold=0.25, max_detections=50, depth_max_m=10.0)
    assert one.pair_draws(7, "sink", "toilet") == other.pair_draws(7, "sink", "toilet")
    draws = {one.pair_draws(i, "sink", "toilet").offset for i in range(1, 50)}
    assert len(draws) == 49  # instances differ
    assert one.pair_draws(7, "sink", "toilet") != one.pair_draws(7, "sink", "bathtub")
    reseeded = SimDetectorBackend(params.model_copy(update={"seed": 1}), 0.25, 50, 10.0)
    assert reseeded.pair_draws(7, "sink", "toilet") != one.pair_draws(7, "sink", "toilet")
