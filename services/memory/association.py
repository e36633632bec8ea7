"""Association of a keyframe's segments with the regions the map already holds (OpenFusion's matcher).

The map's regions are rendered into the keyframe (a region id per pixel, see ``MemoryCore``), then
each segment is compared with each rendered region by pixel overlap (IoU) and embedding cosine
similarity. One-to-one matches come from a linear assignment (scipy's ``linear_sum_assignment``, a
Jonker-Volgenant solver) maximising ``iou_weight * IoU + similarity_weight * cosine`` over pairs that
pass both gates (``min_iou``, ``min_similarity``). A segment left over that lies mostly inside a
similar region (``min_containment`` of its pixels) joins that region too, which absorbs
over-segmentation; any other segment becomes a new region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from sage.services.memory.config import SemanticsConfig


@dataclass(frozen=True)
class Association:
    """``region_of_segment[k]`` is the region id segment ``k + 1`` joins, 0 if it starts a new region."""

    region_of_segment: np.ndarray
    matched: int
    contained: int


def overlap(
    segments: np.ndarray, rendered: np.ndarray, n_segments: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rendered region ids R (m,), intersections (n, m), segment areas (n,) and region areas (m,) in pixels.

    ``segments`` and ``rendered`` hold, per sampled pixel, a segment id (0..n) and a region id (0: none).
    """
    region_ids, column = np.unique(rendered, return_inverse=True)
    column = column.reshape(-1)
    if region_ids.size and region_ids[0] == 0:
        region_ids, column = region_ids[1:], column - 1
    m = len(region_ids)
    segment_area = np.bincount(segments, minlength=n_segments + 1)[1:]
    region_area = np.bincount(column[column >= 0], minlength=m)
    both = (segments > 0) & (column >= 0)
    pair = (segments[both].astype(np.int64) - 1) * m + column[both]
    intersection = np.bincount(pair, minlength=n_segments * m).reshape(n_segments, m)
    return region_ids, intersection, segment_area, region_area


def associate(
    segments: np.ndarray,
    rendered: np.ndarray,
    segment_embeddings: np.ndarray,
    region_embeddings: np.ndarray,
    config: SemanticsConfig,
) -> Association:
    """Match segments to rendered regions; ``region_embeddings`` is indexed by region id."""
    n = segment_embeddings.shape[0]
    result = np.zeros(n, np.int32)
    region_ids, inter, seg_area, reg_area = overlap(segments, rendered, n)
    if n == 0 or region_ids.size == 0:
        return Association(result, 0, 0)
    union = seg_area[:, None] + reg_area[None, :] - inter
    iou = np.divide(inter, union, out=np.zeros(inter.shape), where=union > 0)
    cosine = segment_embeddings @ region_embeddings[region_ids].T
    valid = (inter > 0) & (iou >= config.min_iou) & (cosine >= config.min_similarity)
    gain = np.where(
        valid, config.iou_weight * iou + config.similarity_weight * np.maximum(cosine, 0.0) + 1e-6, 0.0
    )
    rows, cols = linear_sum_assignment(gain, maximize=True)
    good = valid[rows, cols]
    result[rows[good]] = region_ids[cols[good]]
    matched = int(good.sum())

    containment = np.divide(inter, seg_area[:, None], out=np.zeros(inter.shape), where=seg_area[:, None] > 0)
    joinable = (containment >= config.min_containment) & (cosine >= config.min_similarity) & (inter > 0)
    joinable[result > 0] = False
    candidates = np.flatnonzero(joinable.any(axis=1))
    if candidates.size:
        best = np.argmax(np.where(joinable[candidates], containment[candidates], -1.0), axis=1)
        result[candidates] = region_ids[best]
    return Association(result, matched, int(candidates.size))
