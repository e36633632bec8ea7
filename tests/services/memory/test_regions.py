"""The region dictionary: new regions, confidence-weighted fusion, similarity, export."""

from __future__ import annotations

import numpy as np

from sage.services.memory.regions import RegionDictionary


def _unit(v: list[float]) -> np.ndarray:
    a = np.array(v, np.float32)
    return a / np.linalg.norm(a)


def test_add_assigns_consecutive_ids_from_one() -> None:
    regions = RegionDictionary(3)
    ids = regions.add(np.stack([_unit([1, 0, 0]), _unit([0, 1, 0])]), np.array([0.5, 0.8], np.float32))
    np.testing.assert_array_equal(ids, [1, 2])
    assert regions.count == 2
    np.testing.assert_allclose(regions.confidence, [0.0, 0.5, 0.8])


def test_fuse_is_a_confidence_weighted_running_mean() -> None:
    regions = RegionDictionary(3)
    regions.add(_unit([1, 0, 0])[None], np.array([1.0], np.float32))
    regions.fuse(np.array([1]), _unit([0, 1, 0])[None], np.array([3.0], np.float32))
    np.testing.assert_allclose(regions.embeddings[1], _unit([1, 3, 0]), atol=1e-6)
    assert regions.support[1] == 2
    assert regions.weight[1] == 4.0
    assert np.linalg.norm(regions.embeddings[1]) == np.float32(1.0)


def test_fusing_a_region_twice_in_one_call_does_not_depend_on_order() -> None:
    a, b = RegionDictionary(3), RegionDictionary(3)
    for regions in (a, b):
        regions.add(_unit([1, 0, 0])[None], np.array([1.0], np.float32))
    observations = np.stack([_unit([0, 1, 0]), _unit([0, 0, 1])])
    a.fuse(np.array([1, 1]), observations, np.array([0.5, 0.2], np.float32))
    b.fuse(np.array([1, 1]), observations[::-1], np.array([0.2, 0.5], np.float32))
    np.testing.assert_allclose(a.embeddings, b.embeddings, atol=1e-7)
    assert a.support[1] == 3


def test_similarity_and_export_restore() -> None:
    regions = RegionDictionary(3)
    regions.add(np.stack([_unit([1, 0, 0]), _unit([1, 1, 0])]), np.array([0.5, 0.8], np.float32))
    sims = regions.similarity(_unit([1, 0, 0]))
    assert sims[0] == -np.inf
    np.testing.assert_allclose(sims[1:], [1.0, np.sqrt(0.5)], atol=1e-6)
    copy = RegionDictionary(3)
    copy.restore(*regions.export())
    np.testing.assert_array_equal(copy.embeddings, regions.embeddings)
    np.testing.assert_array_equal(copy.weight, regions.weight)
    np.testing.assert_array_equal(copy.support, regions.support)
