"""Memory embedding backends: what turns one keyframe into image segments with region embeddings.

OpenFusion runs SEEM on each keyframe: a set of segments (masks) and one embedding per segment, in the
same space as the text encoder that embeds prompts. This module fixes that contract
(:class:`SegmentSet`, :class:`MemoryEmbeddingBackend`) and keeps a registry of backends by name, chosen
by ``MemoryConfig.backend``.

A backend also names the text embedder of its space (``text_encoder``): the memory embeds query prompts
with it, so the relevance of a region to a prompt is a cosine in the backend's own space. Two backends
are shipped: ``sim`` (:mod:`sage.services.memory.sim_embedding`), a sensor model over the simulator's
instance ids embedded by the shared sentence encoder, and ``fastsam_clip``
(:mod:`sage.services.memory.backend_fastsam_clip`), FastSAM masks with CLIP crop embeddings and CLIP's
text tower, from the RGB image alone. A backend whose ``reads_truth`` is False never receives the
simulator's truth.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sage.common.registry import BackendRegistry
from sage.common.sim_truth import SimTruth
from sage.services.memory.config import MemoryConfig


class TextEmbedder(Protocol):
    """Anything that embeds strings as unit-norm float32 rows (``sage.common.text_encoder.TextEncoder``)."""

    def encode(self, texts: Sequence[str]) -> np.ndarray: ...


@dataclass(frozen=True)
class SegmentSet:
    """The segments of one image: an id image and one embedding and confidence per segment.

    ``segment_ids`` is int32 HxW with 0 for "no segment" and ``k`` (1..n) for segment ``k``, whose
    embedding is row ``k - 1`` of ``embeddings`` (float32, unit norm) and confidence ``confidences[k - 1]``
    in (0, 1].
    """

    segment_ids: np.ndarray
    embeddings: np.ndarray
    confidences: np.ndarray

    def __post_init__(self) -> None:
        ids, emb, conf = self.segment_ids, self.embeddings, self.confidences
        if not isinstance(ids, np.ndarray) or ids.dtype != np.int32 or ids.ndim != 2:
            raise ValueError(
                f"segment_ids must be an int32 HxW array, got {getattr(ids, 'dtype', type(ids))}"
            )
        if not isinstance(emb, np.ndarray) or emb.dtype != np.float32 or emb.ndim != 2:
            raise ValueError("embeddings must be a float32 (n, dim) array")
        n = emb.shape[0]
        if not isinstance(conf, np.ndarray) or conf.dtype != np.float32 or conf.shape != (n,):
            raise ValueError(f"confidences must be a float32 array of shape ({n},)")
        if not (np.isfinite(emb).all() and np.isfinite(conf).all()):
            raise ValueError("segment embeddings and confidences must be finite")
        if n and not ((conf > 0.0) & (conf <= 1.0)).all():
            raise ValueError("segment confidences must lie in (0, 1]")
        if n and np.abs(np.linalg.norm(emb, axis=1) - 1.0).max() > 1e-3:
            raise ValueError("segment embeddings must have unit norm")
        if ids.size and (ids.min() < 0 or ids.max() > n):
            raise ValueError(f"segment_ids must lie in 0..{n}, got {ids.min()}..{ids.max()}")

    @property
    def count(self) -> int:
        return int(self.embeddings.shape[0])

    @classmethod
    def empty(cls, height: int, width: int, dim: int) -> SegmentSet:
        return cls(
            np.zeros((height, width), np.int32), np.zeros((0, dim), np.float32), np.zeros((0,), np.float32)
        )


class MemoryEmbeddingBackend(Protocol):
    """Segments a keyframe and embeds each segment (OpenFusion's SEEM stage).

    ``rgb`` is uint8 HxWx3, ``depth_m`` float32 HxW metres (0: no return), ``K`` the 3x3 intrinsics;
    ``truth`` is the simulator's ground truth and None on a robot. The result's ``segment_ids`` has the
    image's shape and its embeddings live in the space of ``text_encoder``, which embeds prompts.
    ``reads_truth`` says whether ``segment`` may be given the truth; the core passes None otherwise.
    """

    embedding_dim: int
    reads_truth: bool

    @property
    def text_encoder(self) -> TextEmbedder:
        """Embeds prompts into the space of this backend's segment embeddings."""
        ...

    def segment(
        self, rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, truth: SimTruth | None
    ) -> SegmentSet: ...


MEMORY_BACKENDS: BackendRegistry[MemoryConfig, [TextEmbedder], MemoryEmbeddingBackend] = BackendRegistry(
    "memory embedding"
)
"""Embedding backend factories by config name: ``MEMORY_BACKENDS.build(config, sentence_encoder)`` (the
shared sentence encoder, for backends that embed in its space)."""


@MEMORY_BACKENDS.register("sim")
def _make_sim(config: MemoryConfig, text_encoder: TextEmbedder) -> MemoryEmbeddingBackend:
    from .sim_embedding import SimMemoryEmbedding

    return SimMemoryEmbedding(config.sim, text_encoder)


@MEMORY_BACKENDS.register("fastsam_clip")
def _make_fastsam_clip(config: MemoryConfig, text_encoder: TextEmbedder) -> MemoryEmbeddingBackend:
    from .backend_fastsam_clip import FastsamClipBackend

    return FastsamClipBackend.from_config(config.fastsam_clip)
