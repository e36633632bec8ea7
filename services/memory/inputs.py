"""What the memory core checks at its boundary: a frame, a backend's segments, a query embedding.

Kept apart from :mod:`.core` so the core reads as the method (integrate, query, snapshot) and the rules
for refusing bad input are in one short place; each check raises ValueError (TypeError for a backend
that returns the wrong type) with a message that says what was wrong.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.geometry.rgbd import check_rgbd
from sage.common.sim_truth import SimTruth
from sage.services.memory.config import TsdfConfig
from sage.services.memory.embedding import SegmentSet


def validate_frame(
    config: TsdfConfig,
    rgb: np.ndarray,
    depth: np.ndarray,
    K: np.ndarray,
    T_map_cam: np.ndarray,
    stamp_s: float,
    truth: SimTruth | None,
) -> np.ndarray:
    """Check a frame (:func:`check_rgbd`, the stamp, the truth's type); returns depth in metres with
    non-finite and out-of-range returns set to 0."""
    if truth is not None and not isinstance(truth, SimTruth):
        raise ValueError(f"truth must be a SimTruth or None, got {type(truth).__name__}")
    depth_m = check_rgbd(
        rgb,
        depth,
        K,
        T_map_cam,
        None if truth is None else truth.instance_ids,
        depth_units_per_m=config.depth_units_per_m,
    )
    if (
        isinstance(stamp_s, bool)
        or not isinstance(stamp_s, int | float)
        or not math.isfinite(stamp_s)
        or stamp_s < 0
    ):
        raise ValueError(f"stamp_s must be a finite number >= 0, got {stamp_s!r}")
    depth_m = np.where(np.isfinite(depth_m), depth_m, 0.0).astype(np.float32)
    depth_m[(depth_m < config.depth_min_m) | (depth_m > config.depth_max_m)] = 0.0
    return depth_m


def check_segments(segments: SegmentSet, shape: tuple[int, ...], dim: int) -> None:
    """A backend's answer must be a SegmentSet of the frame's size with ``dim``-d embeddings."""
    if not isinstance(segments, SegmentSet):
        raise TypeError(f"the embedding backend returned {type(segments).__name__}, not a SegmentSet")
    if segments.segment_ids.shape != shape:
        raise ValueError(
            f"the embedding backend's segment image is {segments.segment_ids.shape}, the frame {shape}"
        )
    if segments.count and segments.embeddings.shape[1] != dim:
        raise ValueError(
            f"the embedding backend returned {segments.embeddings.shape[1]}-d embeddings, the memory holds "
            f"{dim}-d ones"
        )


def normalised_query(embedding: np.ndarray, dim: int) -> np.ndarray:
    """A query embedding as a unit float32 vector of ``dim`` entries."""
    if not isinstance(embedding, np.ndarray) or embedding.dtype not in (np.float32, np.float64):
        raise ValueError(
            f"the query embedding must be a float32 array, got {getattr(embedding, 'dtype', type(embedding))}"
        )
    if embedding.shape != (dim,):
        raise ValueError(f"the query embedding must have shape ({dim},), got {embedding.shape}")
    norm = float(np.linalg.norm(embedding))
    if not math.isfinite(norm) or norm < 1e-6:
        raise ValueError("the query embedding must be finite and non-zero")
    return (embedding / norm).astype(np.float32)
