"""The region dictionary: one embedding per semantic region, indexed by the ids voxels carry.

OpenFusion keeps embeddings in a dictionary keyed by region id rather than per voxel; a voxel only
stores the id. Each region has a unit embedding, a weight (the sum of the confidences of the segments
fused into it), a support (how many keyframe segments were fused) and so a mean confidence
``weight / support``. Ids start at 1; 0 means "no region". ``origin`` is the bitmask of the robots
whose segments created or joined the region (:mod:`.origins`; 0: not recorded).
"""

from __future__ import annotations

import numpy as np


class RegionDictionary:
    """Growable arrays of region embeddings, weights and supports (row ``i`` is region id ``i``)."""

    def __init__(self, embedding_dim: int) -> None:
        self.dim = embedding_dim
        self.clear()

    @property
    def count(self) -> int:
        """Number of regions (ids 1..count)."""
        return len(self._weight) - 1

    @property
    def embeddings(self) -> np.ndarray:
        """(count + 1, dim) float32; row 0 is the unused "no region" row of zeros."""
        return self._embeddings

    @property
    def weight(self) -> np.ndarray:
        return self._weight

    @property
    def support(self) -> np.ndarray:
        return self._support

    @property
    def origin(self) -> np.ndarray:
        """(count + 1,) uint64 bitmask of contributing robots per region (0 for row 0)."""
        return self._origin

    @property
    def confidence(self) -> np.ndarray:
        """Mean segment confidence per region (0 for row 0)."""
        return np.divide(
            self._weight, self._support, out=np.zeros_like(self._weight), where=self._support > 0
        )

    @property
    def bytes_held(self) -> int:
        return self._embeddings.nbytes + self._weight.nbytes + self._support.nbytes + self._origin.nbytes

    def clear(self) -> None:
        self._embeddings = np.zeros((1, self.dim), np.float32)
        self._weight = np.zeros(1, np.float64)
        self._support = np.zeros(1, np.int64)
        self._origin = np.zeros(1, np.uint64)

    def add(self, embeddings: np.ndarray, confidences: np.ndarray, origin: int = 0) -> np.ndarray:
        """New regions from segments of the robot(s) ``origin``; returns their ids."""
        first = self.count + 1
        self._embeddings = np.concatenate([self._embeddings, _unit(embeddings)])
        self._weight = np.concatenate([self._weight, confidences.astype(np.float64)])
        self._support = np.concatenate([self._support, np.ones(len(confidences), np.int64)])
        self._origin = np.concatenate([self._origin, np.full(len(confidences), origin, np.uint64)])
        return np.arange(first, first + len(confidences), dtype=np.int32)

    def fuse(
        self,
        region_ids: np.ndarray,
        embeddings: np.ndarray,
        confidences: np.ndarray,
        origin: int = 0,
    ) -> None:
        """Confidence-weighted running mean of embeddings, renormalised; weights and supports add up, and
        the regions record the robot(s) ``origin`` among their contributors.

        A region may appear several times in ``region_ids`` (segments of one keyframe that all join it);
        the observations are summed first so that the order does not matter.
        """
        if len(region_ids) == 0:
            return
        ids, inverse = np.unique(region_ids, return_inverse=True)
        inverse = inverse.reshape(-1)
        added = np.zeros((len(ids), self.dim), np.float64)
        np.add.at(added, inverse, confidences[:, None].astype(np.float64) * embeddings)
        weight_added = np.bincount(inverse, weights=confidences.astype(np.float64), minlength=len(ids))
        mean = self._weight[ids, None] * self._embeddings[ids] + added
        self._embeddings[ids] = _unit(mean)
        self._weight[ids] += weight_added
        self._support[ids] += np.bincount(inverse, minlength=len(ids))
        self._origin[ids] |= np.uint64(origin)

    def similarity(self, embedding: np.ndarray) -> np.ndarray:
        """Cosine similarity of every region with a unit ``embedding``; index 0 is -inf."""
        sims = np.einsum("rd,d->r", self._embeddings, embedding.astype(np.float32)).astype(np.float64)
        sims[0] = -np.inf
        return sims

    def export(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(embeddings, weight, support) of regions 1..count."""
        return self._embeddings[1:].copy(), self._weight[1:].copy(), self._support[1:].copy()

    def restore(
        self,
        embeddings: np.ndarray,
        weight: np.ndarray,
        support: np.ndarray,
        origin: np.ndarray | None = None,
    ) -> None:
        """Regions 1..n from exported arrays; ``origin`` None: not recorded (0)."""
        n = len(weight)
        origin = np.zeros(n, np.uint64) if origin is None else origin
        if embeddings.shape != (n, self.dim) or support.shape != (n,) or origin.shape != (n,):
            raise ValueError(
                f"region arrays disagree: embeddings {embeddings.shape}, weight {n}, support {support.shape}, "
                f"origin {origin.shape}"
            )
        self._embeddings = np.concatenate(
            [np.zeros((1, self.dim), np.float32), embeddings.astype(np.float32)]
        )
        self._weight = np.concatenate([[0.0], weight.astype(np.float64)])
        self._support = np.concatenate([[0], support.astype(np.int64)])
        self._origin = np.concatenate([np.zeros(1, np.uint64), origin.astype(np.uint64)])


def _unit(vectors: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(vectors, axis=1, keepdims=True)
    return (vectors / np.maximum(norms, 1e-12)).astype(np.float32)
