"""Association of segments with rendered regions: IoU and similarity gates, assignment, containment."""

from __future__ import annotations

import numpy as np

from sage.services.memory.association import associate, overlap
from sage.services.memory.config import SemanticsConfig


def _embeddings(*vectors: list[float]) -> np.ndarray:
    a = np.array(vectors, np.float32)
    return a / np.linalg.norm(a, axis=1, keepdims=True)


def _regions(*vectors: list[float]) -> np.ndarray:
    """Region embeddings indexed by id: row 0 unused."""
    return np.concatenate([np.zeros((1, len(vectors[0])), np.float32), _embeddings(*vectors)])


def test_overlap_counts_pixels() -> None:
    segments = np.array([1, 1, 1, 2, 2, 0, 0])
    rendered = np.array([7, 7, 0, 7, 9, 9, 0])
    ids, inter, seg_area, reg_area = overlap(segments, rendered, 2)
    np.testing.assert_array_equal(ids, [7, 9])
    np.testing.assert_array_equal(inter, [[2, 0], [1, 1]])
    np.testing.assert_array_equal(seg_area, [3, 2])
    np.testing.assert_array_equal(reg_area, [3, 2])


def test_assignment_is_one_to_one_and_prefers_overlap_and_similarity() -> None:
    # segment 1 covers region 5, segment 2 covers region 6; both are similar to both regions
    segments = np.array([1] * 10 + [2] * 10)
    rendered = np.array([5] * 9 + [6] + [6] * 10)
    result = associate(
        segments,
        rendered,
        _embeddings([1, 0.1], [1, -0.1]),
        _regions([0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0], [1, 0.1], [1, -0.1]),
        SemanticsConfig(),
    )
    np.testing.assert_array_equal(result.region_of_segment, [5, 6])
    assert result.matched == 2


def test_dissimilar_overlap_does_not_match() -> None:
    segments = np.array([1] * 10)
    rendered = np.array([1] * 10)
    result = associate(
        segments, rendered, _embeddings([1, 0]), _regions([0, 1]), SemanticsConfig(min_similarity=0.6)
    )
    np.testing.assert_array_equal(result.region_of_segment, [0])


def test_small_overlap_does_not_match() -> None:
    segments = np.array([1] * 10 + [0] * 90)
    rendered = np.array([1] + [0] * 9 + [1] * 90)
    result = associate(
        segments, rendered, _embeddings([1, 0]), _regions([1, 0]), SemanticsConfig(min_iou=0.1)
    )
    np.testing.assert_array_equal(result.region_of_segment, [0])


def test_over_segmented_halves_both_join_their_region() -> None:
    segments = np.array([1] * 10 + [2] * 10)
    rendered = np.array([3] * 20)
    result = associate(
        segments,
        rendered,
        _embeddings([1, 0], [1, 0.05]),
        _regions([0, 1], [0, 1], [1, 0]),
        SemanticsConfig(),
    )
    np.testing.assert_array_equal(result.region_of_segment, [3, 3])
    assert (result.matched, result.contained) == (1, 1)


def test_without_rendered_regions_every_segment_is_new() -> None:
    result = associate(
        np.array([1, 2, 0]),
        np.zeros(3, np.int64),
        _embeddings([1, 0], [0, 1]),
        _regions([1, 0]),
        SemanticsConfig(),
    )
    np.testing.assert_array_equal(result.region_of_segment, [0, 0])
