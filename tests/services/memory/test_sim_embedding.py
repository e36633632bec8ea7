"""The sim memory embedding backend (instance segments, noisy category embeddings, segmentation errors)
and the backend registry."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.sim_truth import SimTruth
from sage.common.text_encoder import TextEncoder
from sage.services.memory.config import MemoryConfig, SimEmbeddingConfig
from sage.services.memory.embedding import MEMORY_BACKENDS, SegmentSet
from sage.services.memory.sim_embedding import SimMemoryEmbedding


def _truth() -> SimTruth:
    """Three touching instances (bed | chair | tv) and a small sofa patch, on structure (0)."""
    ids = np.zeros((60, 90), np.int32)
    ids[10:50, 0:30] = 1
    ids[10:50, 30:60] = 2
    ids[10:50, 60:90] = 3
    ids[0:3, 0:3] = 4  # 9 pixels: below min_segment_px
    return SimTruth(ids, {1: "bed", 2: "chair", 3: "tv", 4: "sofa"}, "bedroom")


def _segment(encoder: TextEncoder, **overrides: float) -> SegmentSet:
    backend = SimMemoryEmbedding(SimEmbeddingConfig.model_validate(overrides), encoder)
    depth = np.ones((60, 90), np.float32)
    return backend.segment(np.zeros((60, 90, 3), np.uint8), depth, np.eye(3), _truth())


def test_one_segment_per_visible_labelled_instance(text_encoder: TextEncoder) -> None:
    segments = _segment(text_encoder, split_probability=0.0, merge_probability=0.0, noise_std=0.3)
    assert segments.count == 3
    ids = _truth().instance_ids
    categories = text_encoder.encode(["bed", "chair", "tv"])
    for k in range(1, 4):
        instance = np.unique(ids[segments.segment_ids == k])
        assert len(instance) == 1
        cosine = float(segments.embeddings[k - 1] @ categories[instance[0] - 1])
        assert cosine == pytest.approx(1 / np.sqrt(1 + 0.3**2), abs=0.04)
    assert (segments.segment_ids[ids == 0] == 0).all()
    assert (segments.segment_ids[ids == 4] == 0).all()
    assert ((segments.confidences > 0) & (segments.confidences <= 1)).all()


def test_noise_is_seeded_by_frame_content(text_encoder: TextEncoder) -> None:
    a = _segment(text_encoder, seed=3)
    b = _segment(text_encoder, seed=3)
    c = _segment(text_encoder, seed=4)
    np.testing.assert_array_equal(a.embeddings, b.embeddings)
    np.testing.assert_array_equal(a.segment_ids, b.segment_ids)
    assert not np.array_equal(a.embeddings, c.embeddings)


def test_over_segmentation_splits_every_segment_in_two(text_encoder: TextEncoder) -> None:
    segments = _segment(text_encoder, split_probability=1.0, merge_probability=0.0)
    assert segments.count == 6
    ids = _truth().instance_ids
    for k in range(1, 7):
        assert len(np.unique(ids[segments.segment_ids == k])) == 1


def test_under_segmentation_merges_touching_pairs(text_encoder: TextEncoder) -> None:
    segments = _segment(text_encoder, split_probability=0.0, merge_probability=1.0, noise_std=0.0)
    assert segments.count == 2  # one touching pair merged, the third instance alone
    ids = _truth().instance_ids
    sizes = sorted(len(np.unique(ids[segments.segment_ids == k])) for k in (1, 2))
    assert sizes == [1, 2]
    merged = next(k for k in (1, 2) if len(np.unique(ids[segments.segment_ids == k])) == 2)
    members = np.unique(ids[segments.segment_ids == merged])
    names = [_truth().categories[int(m)] for m in members]
    expected = text_encoder.encode(names).sum(axis=0)  # equal pixel counts
    np.testing.assert_allclose(
        segments.embeddings[merged - 1], expected / np.linalg.norm(expected), atol=1e-5
    )


def test_the_sim_backend_needs_ground_truth(text_encoder: TextEncoder) -> None:
    backend = SimMemoryEmbedding(SimEmbeddingConfig(), text_encoder)
    with pytest.raises(ValueError, match="SimTruth"):
        backend.segment(np.zeros((4, 4, 3), np.uint8), np.ones((4, 4), np.float32), np.eye(3), None)


def test_registry_builds_by_name_and_rejects_unknown_names(text_encoder: TextEncoder) -> None:
    assert isinstance(MEMORY_BACKENDS.build(MemoryConfig(), text_encoder), SimMemoryEmbedding)
    assert MEMORY_BACKENDS.names() == ["fastsam_clip", "sim"]
    with pytest.raises(ValueError, match="unknown memory embedding backend 'seem'; known: fastsam_clip, sim"):
        MEMORY_BACKENDS.build(MemoryConfig(backend="seem"), text_encoder)
    with pytest.raises(ValueError, match="already registered"):
        MEMORY_BACKENDS.register("sim")(lambda config, encoder: SimMemoryEmbedding(config.sim, encoder))


@pytest.mark.parametrize(
    ("ids", "embeddings", "confidences", "message"),
    [
        (np.zeros((2, 2), np.int64), np.zeros((0, 4), np.float32), np.zeros(0, np.float32), "segment_ids"),
        (np.ones((2, 2), np.int32), np.ones((1, 4), np.float32), np.ones(1, np.float32), "unit norm"),
        (np.ones((2, 2), np.int32), np.eye(4, dtype=np.float32)[:1], np.zeros(1, np.float32), r"\(0, 1\]"),
        (np.full((2, 2), 2, np.int32), np.eye(4, dtype=np.float32)[:1], np.ones(1, np.float32), "0..1"),
    ],
)
def test_segment_sets_are_validated(
    ids: np.ndarray, embeddings: np.ndarray, confidences: np.ndarray, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        SegmentSet(ids, embeddings, confidences)
