"""Negative evidence: each region's belief that it is still there, revised by what a keyframe sees.

OpenFusion (and the thesis) only ever add evidence, so a moved chair stays in the memory where it was.
Here every region holds a bounded log-odds ``l`` (confidence ``1 / (1 + exp(-l))``). For a keyframe:

1. **In view.** The labelled voxels of the blocks inside the camera's frustum (and ``max_range_m``) are
   projected into the keyframe's depth image. A voxel is *in view* when its pixel has a depth return
   and the voxel is not behind that observed surface by more than ``occlusion_margin_voxels``. After
   the keyframe is fused, that observed surface is the TSDF's zero crossing seen from this pose (the
   argument of the core's step 4), so a table behind a wall is occluded by the wall's own surface,
   not "unseen". A region with at least ``min_visible_voxels`` voxels in view is *visible*.
2. **Matched.** A region is matched when a segment of the keyframe was associated with it, or when at
   least half of its voxels in view lie on the observed surface (within the margin) under segments
   whose embedding is similar to it (cosine >= ``semantics.min_similarity``): fragments of one object
   that the association folded into a sibling region still count as seen.
3. **Update.** Matched regions gain ``hit_log_odds``; visible regions that are not matched lose
   ``miss_log_odds``; ``l`` stays within [``remove_floor_log_odds``, ``max_log_odds``]. A region at or
   below ``return_floor_log_odds`` is no longer returned by queries; one that reaches
   ``remove_floor_log_odds`` has its voxel labels erased (its id is never reused). A region seen and
   matched again before that recovers.

Visibility is computed from the labels the map held before the keyframe, so regions the keyframe
creates are not judged by it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sage.common.geometry.frames import camera_to_map, rigid_inverse
from sage.services.memory.config import RevisionConfig
from sage.services.memory.embedding import SegmentSet
from sage.services.memory.semantics import SemanticSlots
from sage.services.memory.volume import TsdfVolume


@dataclass(frozen=True)
class Evidence:
    """Per region id 0..n (row 0 unused): labelled voxels in view, and those matched in place."""

    in_view: np.ndarray
    matched_in_place: np.ndarray


@dataclass(frozen=True)
class Revision:
    """What one keyframe's evidence changed: regions matched, missed, and newly removed (their ids)."""

    hits: int
    misses: int
    removed: np.ndarray


class RegionBelief:
    """Bounded log-odds per region id (row ``i`` is region ``i``; row 0 is unused)."""

    def __init__(self, config: RevisionConfig) -> None:
        self._config = config
        self.clear()

    @property
    def log_odds(self) -> np.ndarray:
        return self._log_odds

    @property
    def bytes_held(self) -> int:
        return self._log_odds.nbytes

    def clear(self) -> None:
        self._log_odds = np.zeros(1, np.float32)

    def add(self, count: int) -> None:
        """Beliefs of ``count`` new regions, at ``initial_log_odds``."""
        self._log_odds = np.concatenate(
            [self._log_odds, np.full(count, self._config.initial_log_odds, np.float32)]
        )

    def confidence(self) -> np.ndarray:
        """Confidence per region id in (0, 1)."""
        return (1.0 / (1.0 + np.exp(-self._log_odds.astype(np.float64)))).astype(np.float32)

    def returned(self) -> np.ndarray:
        """Which region ids queries may return (above ``return_floor_log_odds``)."""
        return self._log_odds > self._config.return_floor_log_odds

    def revise(self, evidence: Evidence, matched_ids: np.ndarray) -> Revision:
        """Apply one keyframe's evidence: ``matched_ids`` are regions a segment was associated with."""
        cfg = self._config
        n = len(self._log_odds)  # regions created by this keyframe have no evidence: they are not judged
        in_view, in_place = (
            np.pad(a[:n], (0, max(0, n - len(a)))) for a in (evidence.in_view, evidence.matched_in_place)
        )
        judged = np.arange(n) < len(evidence.in_view)
        visible = judged & (in_view >= cfg.min_visible_voxels)
        matched = np.zeros(n, bool)
        matched[matched_ids[matched_ids < n]] = True
        matched &= judged
        matched |= (in_place > 0) & (2 * in_place >= in_view)
        missed = visible & ~matched
        matched[0] = missed[0] = False
        alive = self._log_odds > cfg.remove_floor_log_odds
        delta = np.where(matched, cfg.hit_log_odds, 0.0) - np.where(missed, cfg.miss_log_odds, 0.0)
        updated = np.clip(self._log_odds + delta, cfg.remove_floor_log_odds, cfg.max_log_odds)
        self._log_odds = np.where(alive, updated, self._log_odds).astype(np.float32)
        removed = np.flatnonzero(alive & (self._log_odds <= cfg.remove_floor_log_odds)).astype(np.int32)
        return Revision(int((matched & alive).sum()), int((missed & alive).sum()), removed)

    def export(self) -> np.ndarray:
        """Log-odds of regions 1..count (float32)."""
        return self._log_odds[1:].copy()

    def restore(self, log_odds: np.ndarray) -> None:
        """Beliefs read from a snapshot; NaN (not recorded, a version 1 snapshot) starts at the initial."""
        values = np.where(np.isnan(log_odds), self._config.initial_log_odds, log_odds).astype(np.float32)
        cfg = self._config
        self._log_odds = np.concatenate(
            [[0.0], np.clip(values, cfg.remove_floor_log_odds, cfg.max_log_odds)]
        ).astype(np.float32)


def observe(
    volume: TsdfVolume,
    slots: SemanticSlots,
    region_embeddings: np.ndarray,
    depth_m: np.ndarray,
    K: np.ndarray,
    T_map_cam: np.ndarray,
    segments: SegmentSet,
    config: RevisionConfig,
    depth_min_m: float,
    min_similarity: float,
) -> Evidence:
    """Steps 1 and 2 of the module docstring for one keyframe (depth in metres, 0: no return)."""
    n = len(region_embeddings)
    empty = Evidence(np.zeros(n, np.int64), np.zeros(n, np.int64))
    T_cam_map = rigid_inverse(T_map_cam)
    buf = _blocks_in_frustum(volume, slots.labelled_blocks(), K, T_cam_map, depth_m.shape, config.max_range_m)
    if buf.size == 0:
        return empty
    labels = slots.label[buf]
    rows, slot = np.nonzero(labels > 0)
    region = labels[rows, slot]
    cam = camera_to_map(
        volume.voxel_centres(buf[rows], slots.local[buf[rows], slot].astype(np.int64)), T_cam_map
    )
    z = cam[:, 2]
    height, width = depth_m.shape
    front = (z > depth_min_m) & (z <= config.max_range_m)
    safe_z = np.where(front, z, 1.0)
    col = np.floor(K[0, 0] * cam[:, 0] / safe_z + K[0, 2]).astype(np.int64)
    row = np.floor(K[1, 1] * cam[:, 1] / safe_z + K[1, 2]).astype(np.int64)
    inside = front & (col >= 0) & (col < width) & (row >= 0) & (row < height)
    region, z, col, row = region[inside], z[inside], col[inside], row[inside]
    observed = depth_m[row, col]
    margin = config.occlusion_margin_voxels * volume.voxel_size
    in_view = (observed > 0.0) & (z <= observed + margin)
    on_surface = in_view & (np.abs(z - observed) <= margin)
    segment = segments.segment_ids[row[on_surface], col[on_surface]]
    surface_region = region[on_surface]
    labelled = segment > 0
    similar = np.zeros(len(segment), bool)
    if segments.count:
        cosine = np.einsum(
            "nd,nd->n",
            segments.embeddings[segment[labelled] - 1].astype(np.float32),
            region_embeddings[surface_region[labelled]],
        )
        similar[labelled] = cosine >= min_similarity
    return Evidence(
        np.bincount(region[in_view], minlength=n)[:n],
        np.bincount(surface_region[similar], minlength=n)[:n],
    )


def _blocks_in_frustum(
    volume: TsdfVolume,
    buf: np.ndarray,
    K: np.ndarray,
    T_cam_map: np.ndarray,
    shape: tuple[int, ...],
    max_range_m: float,
) -> np.ndarray:
    """The blocks of ``buf`` whose bounding sphere meets the camera's frustum up to ``max_range_m``."""
    if buf.size == 0:
        return buf
    r = volume.res
    centres = (volume.keys_of(buf).astype(np.float64) * r + (r - 1) / 2.0) * volume.voxel_size
    radius = np.sqrt(3.0) / 2.0 * r * volume.voxel_size
    x, y, z = camera_to_map(centres, T_cam_map).T
    keep = (z > -radius) & (np.sqrt(x * x + y * y + z * z) <= max_range_m + radius)
    height, width = shape
    for coord, focal, centre, size in ((x, K[0, 0], K[0, 2], width), (y, K[1, 1], K[1, 2], height)):
        low, high = (0.0 - centre) / focal, (size - centre) / focal
        keep &= coord >= low * z - radius * np.sqrt(1.0 + low * low)
        keep &= coord <= high * z + radius * np.sqrt(1.0 + high * high)
    return buf[keep]
