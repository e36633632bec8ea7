"""Per-voxel labels: the winner-take-all vote, slot storage and the (block, region) index."""

from __future__ import annotations

import numpy as np

from sage.services.memory.semantics import EMPTY_SLOT, SemanticSlots, winner_take_all


def test_winner_take_all_votes_with_confidence() -> None:
    label = np.array([0, 3, 3, 3, 3])
    conf = np.array([0.0, 1.0, 1.0, 0.5, 4.8])
    observed = np.array([5, 3, 4, 4, 3])
    observed_conf = np.array([0.7, 0.5, 0.4, 0.8, 0.5])
    new_label, new_conf = winner_take_all(label, conf, observed, observed_conf, cap=5.0)
    np.testing.assert_array_equal(new_label, [5, 3, 3, 4, 3])  # empty takes it; agree; resist; flip; agree
    np.testing.assert_allclose(new_conf, [0.7, 1.5, 0.6, 0.3, 5.0])  # the last one is capped


def test_a_persistent_new_label_wins_after_enough_votes() -> None:
    label, conf = np.array([1]), np.array([5.0])
    for _ in range(7):
        label, conf = winner_take_all(label, conf, np.array([2]), np.array([0.8]), cap=5.0)
    assert label[0] == 2


def test_dense_and_store_round_trip() -> None:
    slots = SemanticSlots(capacity=10, voxels_per_block=512, slots_per_block=64)
    buf = np.array([2, 7])
    labels = np.zeros((2, 512), np.int32)
    conf = np.zeros((2, 512), np.float32)
    labels[0, [3, 100, 511]] = [4, 4, 9]
    conf[0, [3, 100, 511]] = [0.5, 1.0, 2.0]
    labels[1, 0] = 1
    conf[1, 0] = 0.25
    slots.store(buf, labels, conf)
    got_labels, got_conf = slots.dense(buf)
    np.testing.assert_array_equal(got_labels, labels)
    np.testing.assert_allclose(got_conf, conf, rtol=1e-3)
    assert (slots.local[[0, 1, 3]] == EMPTY_SLOT).all()


def test_a_full_block_keeps_its_most_confident_voxels() -> None:
    slots = SemanticSlots(capacity=1, voxels_per_block=512, slots_per_block=4)
    labels = np.zeros((1, 512), np.int32)
    conf = np.zeros((1, 512), np.float32)
    labels[0, :10] = 1
    conf[0, :10] = np.arange(10) / 10.0
    slots.store(np.array([0]), labels, conf)
    kept, _ = slots.dense(np.array([0]))
    np.testing.assert_array_equal(np.flatnonzero(kept[0]), [6, 7, 8, 9])


def test_region_index_follows_updates() -> None:
    slots = SemanticSlots(capacity=8, voxels_per_block=512, slots_per_block=64)
    labels = np.zeros((3, 512), np.int32)
    conf = np.ones((3, 512), np.float32)
    labels[0, :5] = 1
    labels[1, :3] = 2
    labels[2, :2] = 1
    labels[2, 2:4] = 3
    slots.store(np.array([0, 1, 5]), labels, conf)
    np.testing.assert_array_equal(slots.region_voxel_counts(3), [0, 7, 3, 2])
    np.testing.assert_array_equal(slots.blocks_of(np.array([1])), [0, 5])
    np.testing.assert_array_equal(slots.blocks_of(np.array([2, 3])), [1, 5])
    # block 5 is relabelled: region 3 disappears from the index
    relabel = np.zeros((1, 512), np.int32)
    relabel[0, :6] = 2
    slots.store(np.array([5]), relabel, np.ones((1, 512), np.float32))
    np.testing.assert_array_equal(slots.region_voxel_counts(3), [0, 5, 9, 0])
    np.testing.assert_array_equal(slots.blocks_of(np.array([3])), [])
    buf, local, region = slots.labelled_voxels(np.array([0, 1, 5]), np.array([2]))
    assert sorted(zip(buf.tolist(), local.tolist(), strict=True)) == [(1, 0), (1, 1), (1, 2)] + [
        (5, i) for i in range(6)
    ]
    assert (region == 2).all()
    slots.clear()
    np.testing.assert_array_equal(slots.region_voxel_counts(3), [0, 0, 0, 0])
