"""Per-voxel semantic labels: region id and confidence, stored as a bounded set of slots per block.

Conceptually every voxel carries a region id (0: none) and a winner-take-all confidence. Only
surface voxels ever get a label, and a block of r^3 voxels is crossed by about r^2 of them, so each
block stores ``slots_per_block`` (voxel local index, region id, confidence) triples, keeping its most
confident labelled voxels (OpenFusion likewise keeps a fixed number of semantic points per block).
At 8^3 blocks and 64 slots this costs 8 bytes per slot, 512 bytes per block, against 3 KB for dense
int32 labels and float16 confidences.

Work on labels goes through :meth:`SemanticSlots.dense`, which expands the slots of the blocks a
keyframe touches into dense (blocks, r^3) arrays, and :meth:`SemanticSlots.store`, which writes them
back. A (block, region) index with voxel counts lets a query find the blocks of a few regions without
reading every slot of the map.
"""

from __future__ import annotations

import numpy as np

EMPTY_SLOT = np.uint16(0xFFFF)


def winner_take_all(
    label: np.ndarray,
    confidence: np.ndarray,
    observed: np.ndarray,
    observed_confidence: np.ndarray,
    cap: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted majority vote of a voxel's label (OpenFusion-style winner-take-all with confidence).

    Agreeing observations add their confidence (up to ``cap``); a disagreeing one subtracts it, and if
    the confidence drops below zero the newcomer wins with the remainder. An unlabelled voxel
    (label 0) takes the observation. The label that wins is the one with the larger accumulated
    confidence, and ``cap`` bounds how long an old label resists a persistent new one.
    """
    same = label == observed
    margin = np.where(same, confidence + observed_confidence, confidence - observed_confidence)
    margin = np.where(label == 0, observed_confidence, margin)
    flips = margin < 0.0
    new_label = np.where(flips | (label == 0), observed, label)
    return new_label, np.minimum(np.abs(margin), cap)


def majority_per_voxel(
    voxel: np.ndarray, region: np.ndarray, confidence: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One observation per voxel: the region most of its pixels saw (ties: the lower id), with the
    highest segment confidence among those pixels."""
    if voxel.size == 0:
        return voxel, region, confidence
    pairs, inverse, counts = np.unique(
        (voxel.astype(np.int64) << 32) | region.astype(np.int64), return_inverse=True, return_counts=True
    )
    pair_voxel, pair_region = pairs >> 32, pairs & 0xFFFFFFFF
    best_conf = np.zeros(len(pairs), np.float32)
    np.maximum.at(best_conf, inverse.reshape(-1), confidence)
    order = np.lexsort((pair_region, -counts, pair_voxel))
    first = np.ones(len(order), bool)
    first[1:] = pair_voxel[order[1:]] != pair_voxel[order[:-1]]
    chosen = order[first]
    return pair_voxel[chosen], pair_region[chosen].astype(np.int32), best_conf[chosen]


class SemanticSlots:
    """Slot arrays indexed by the volume's block buffer index, plus the (block, region) index."""

    def __init__(self, capacity: int, voxels_per_block: int, slots_per_block: int) -> None:
        self.capacity = capacity
        self.voxels_per_block = voxels_per_block
        self.slots = slots_per_block
        self.local = np.full((capacity, slots_per_block), EMPTY_SLOT, np.uint16)
        self.label = np.zeros((capacity, slots_per_block), np.int32)
        self.confidence = np.zeros((capacity, slots_per_block), np.float16)
        self._reset_index()

    @property
    def bytes_per_block(self) -> int:
        return self.slots * (self.local.itemsize + self.label.itemsize + self.confidence.itemsize)

    def bytes_held(self, blocks_used: int) -> int:
        """Bytes of the slots of ``blocks_used`` blocks and of the (block, region) index (the slot arrays
        are reserved for ``capacity`` blocks at start)."""
        return blocks_used * self.bytes_per_block + 20 * len(self._pair_buf)

    def clear(self) -> None:
        self.local.fill(EMPTY_SLOT)
        self.label.fill(0)
        self.confidence.fill(0)
        self._reset_index()

    def dense(self, buf: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Labels (B, r^3) int32 and confidences (B, r^3) float32 of blocks ``buf``."""
        labels = np.zeros((len(buf), self.voxels_per_block), np.int32)
        conf = np.zeros((len(buf), self.voxels_per_block), np.float32)
        local = self.local[buf]
        row, slot = np.nonzero(local != EMPTY_SLOT)
        col = local[row, slot].astype(np.int64)
        labels[row, col] = self.label[buf][row, slot]
        conf[row, col] = self.confidence[buf][row, slot]
        return labels, conf

    def store(self, buf: np.ndarray, labels: np.ndarray, conf: np.ndarray) -> None:
        """Write dense labels back to blocks ``buf``, keeping each block's most confident voxels."""
        labelled = np.where(labels > 0, conf, -1.0)
        if self.slots < self.voxels_per_block:
            top = np.argpartition(-labelled, self.slots - 1, axis=1)[:, : self.slots]
        else:
            top = np.broadcast_to(np.arange(self.voxels_per_block), (len(buf), self.voxels_per_block))
        top = np.sort(top, axis=1)
        keep = np.take_along_axis(labelled, top, axis=1) >= 0.0
        self.local[buf] = np.where(keep, top, EMPTY_SLOT).astype(np.uint16)
        self.label[buf] = np.where(keep, np.take_along_axis(labels, top, axis=1), 0)
        self.confidence[buf] = np.where(keep, np.take_along_axis(conf, top, axis=1), 0.0).astype(np.float16)
        self._reindex(buf)

    def assign(self, buf: np.ndarray, local: np.ndarray, label: np.ndarray, conf: np.ndarray) -> None:
        """Replace the slots of blocks ``buf`` (rows of (B, S) arrays), e.g. when a snapshot is loaded."""
        self.local[buf] = local
        self.label[buf] = label
        self.confidence[buf] = conf
        self._reindex(buf)

    def _reset_index(self) -> None:
        self._pair_buf = np.zeros(0, np.int64)
        self._pair_region = np.zeros(0, np.int32)
        self._pair_count = np.zeros(0, np.int64)

    def _reindex(self, buf: np.ndarray) -> None:
        """Recount the (block, region) index entries of blocks ``buf`` from their slots."""
        if buf.size == 0:
            return
        touched = np.zeros(self.capacity, bool)
        touched[buf] = True
        keep = ~touched[self._pair_buf]
        rows = np.repeat(buf, self.slots)
        labels = self.label[buf].reshape(-1)
        rows, labels = rows[labels > 0], labels[labels > 0]
        pairs, counts = np.unique((rows << 32) | labels.astype(np.int64), return_counts=True)
        self._pair_buf = np.concatenate([self._pair_buf[keep], pairs >> 32])
        self._pair_region = np.concatenate([self._pair_region[keep], (pairs & 0xFFFFFFFF).astype(np.int32)])
        self._pair_count = np.concatenate([self._pair_count[keep], counts])

    def region_voxel_counts(self, n_regions: int) -> np.ndarray:
        """Labelled voxels per region id 0..n_regions."""
        return np.bincount(self._pair_region, weights=self._pair_count, minlength=n_regions + 1).astype(
            np.int64
        )

    def blocks_of(self, region_ids: np.ndarray) -> np.ndarray:
        """Buffer indices (sorted) of blocks holding any of ``region_ids``."""
        if self._pair_region.size == 0 or region_ids.size == 0:
            return np.zeros(0, np.int64)
        wanted = np.zeros(int(max(self._pair_region.max(), region_ids.max())) + 1, bool)
        wanted[region_ids] = True
        return np.unique(self._pair_buf[wanted[self._pair_region]])

    def labelled_blocks(self) -> np.ndarray:
        """Buffer indices (sorted) of the blocks holding any label."""
        return np.unique(self._pair_buf)

    def erase_regions(self, region_ids: np.ndarray) -> None:
        """Remove the labels of ``region_ids`` from every block (revision: regions no longer believed in)."""
        buf = self.blocks_of(region_ids)
        if buf.size == 0:
            return
        labels = self.label[buf]
        wanted = np.zeros(int(max(labels.max(), region_ids.max())) + 1, bool)
        wanted[region_ids] = True
        erase = wanted[labels]
        self.local[buf] = np.where(erase, EMPTY_SLOT, self.local[buf])
        self.label[buf] = np.where(erase, 0, labels)
        self.confidence[buf] = np.where(erase, 0.0, self.confidence[buf]).astype(np.float16)
        self._reindex(buf)

    def labelled_voxels(
        self, buf: np.ndarray, region_ids: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(buffer index, local index, region id) of the voxels of blocks ``buf`` labelled with ``region_ids``."""
        labels = self.label[buf]
        wanted = np.zeros(int(max(labels.max(initial=0), region_ids.max(initial=0))) + 1, bool)
        wanted[region_ids] = True
        row, slot = np.nonzero(wanted[labels])
        return buf[row], self.local[buf[row], slot].astype(np.int64), labels[row, slot]
