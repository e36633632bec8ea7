"""The sim scorer behaves like a sensor: bigger, more central targets score higher; noise is seeded."""

from __future__ import annotations

import numpy as np
import pytest

from sage.bench.perception import SyntheticFrame, SyntheticObject, synthetic_frame
from sage.services.scorer.backend_sim import SimScorerBackend, centre_weights, instance_weights
from sage.services.scorer.config import ScorerConfig, SimScorerConfig
from sage.services.scorer.core import ScorerCore


@pytest.fixture(scope="module")
def core() -> ScorerCore:
    return ScorerCore(ScorerConfig(), SimScorerBackend(SimScorerConfig()))


def centred_box(instance_id: int, category: str, side: int, depth_m: float = 2.0) -> SyntheticObject:
    return SyntheticObject(
        instance_id, category, (120 - side // 2, 120 + side // 2), (160 - side // 2, 160 + side // 2), depth_m
    )


def mean_score(core: ScorerCore, frame: SyntheticFrame, prompts: list[str], views: int = 20) -> np.ndarray:
    """Average over views that differ in one pixel: same content, independent noise draws."""
    values = []
    for k in range(views):
        rgb = frame.rgb.copy()
        rgb[0, 0, 0] = k
        values.append(core.score(rgb, prompts, frame.truth))
    return np.mean(values, axis=0)


def test_outputs_sit_in_blip2s_narrow_range(core: ScorerCore) -> None:
    frames = [
        synthetic_frame([], "bedroom"),
        synthetic_frame([centred_box(1, "bed", 200)], "bedroom"),
        synthetic_frame([centred_box(1, "toilet", 60)], "bathroom"),
    ]
    values = np.concatenate(
        [core.score(f.rgb, ["bed", "a door leading to a bed", "sink"], f.truth) for f in frames]
    )
    assert values.min() > 0.0
    assert values.max() < 0.6


def test_a_larger_target_scores_higher_on_average(core: ScorerCore) -> None:
    sides = [20, 60, 120, 200]
    scores = [
        mean_score(core, synthetic_frame([centred_box(1, "bed", s)], "bedroom"), ["bed"])[0] for s in sides
    ]
    assert np.all(np.diff(scores) > 0), scores


def test_a_central_target_scores_higher_than_the_same_target_in_a_corner(core: ScorerCore) -> None:
    centre = synthetic_frame([centred_box(1, "bed", 80)], "bedroom")
    corner = synthetic_frame([SyntheticObject(1, "bed", (0, 80), (0, 80), 2.0)], "bedroom")
    assert mean_score(core, centre, ["bed"])[0] > mean_score(core, corner, ["bed"])[0] + 0.01


def test_couch_matches_a_sofa_better_than_a_toilet(core: ScorerCore) -> None:
    sofa = synthetic_frame([centred_box(1, "sofa", 160)], "living room")
    toilet = synthetic_frame([centred_box(1, "toilet", 160)], "living room")
    assert mean_score(core, sofa, ["couch"])[0] > mean_score(core, toilet, ["couch"])[0] + 0.05


def test_the_prompted_category_wins_over_unrelated_prompts(core: ScorerCore) -> None:
    frame = synthetic_frame([centred_box(1, "bed", 160)], "bedroom")
    bed, toilet, oven = mean_score(core, frame, ["bed", "toilet", "oven"])
    assert bed > toilet + 0.1
    assert bed > oven + 0.1


def test_room_context_raises_the_score_before_the_target_is_seen(core: ScorerCore) -> None:
    bedroom = mean_score(core, synthetic_frame([], "bedroom"), ["bed"])[0]
    kitchen = mean_score(core, synthetic_frame([], "kitchen"), ["bed"])[0]
    assert bedroom > kitchen


def test_same_frame_same_output_and_noise_depends_on_the_frame(core: ScorerCore) -> None:
    frame = synthetic_frame([centred_box(1, "bed", 80)], "bedroom")
    first = core.score(frame.rgb, ["bed", "chair"], frame.truth)
    again = ScorerCore(ScorerConfig(), SimScorerBackend(SimScorerConfig())).score(
        frame.rgb, ["bed", "chair"], frame.truth
    )
    np.testing.assert_array_equal(first, again)
    other = frame.rgb.copy()
    other[5, 5, 1] += 1
    assert not np.array_equal(first, core.score(other, ["bed", "chair"], frame.truth))


def test_another_seed_gives_other_noise() -> None:
    frame = synthetic_frame([centred_box(1, "bed", 80)], "bedroom")
    a = SimScorerBackend(SimScorerConfig(seed=1)).score(frame.rgb, ["bed"], frame.truth)
    b = SimScorerBackend(SimScorerConfig(seed=2)).score(frame.rgb, ["bed"], frame.truth)
    assert not np.array_equal(a, b)


def test_the_sim_backend_needs_ground_truth(core: ScorerCore) -> None:
    with pytest.raises(ValueError, match="needs the simulator's ground truth"):
        core.score(np.zeros((240, 320, 3), dtype=np.uint8), ["bed"], None)


def test_instance_weights_are_centre_weighted_pixel_shares() -> None:
    ids = np.zeros((10, 10), dtype=np.int32)
    ids[4:6, 4:6] = 1
    ids[0:2, 0:2] = 2
    shares = instance_weights(ids, centre_weights(10, 10, 0.5))
    assert set(shares) == {1, 2}
    assert shares[1] > shares[2] > 0
    uniform = instance_weights(ids, np.ones((10, 10)))
    assert uniform == pytest.approx({1: 0.04, 2: 0.04})
