"""The ``sim`` memory embedding backend: the simulator's instance segments with noisy category embeddings.

Stands in for SEEM (DESIGN.md section 5.3). Each visible object instance is one segment; its
embedding is the text embedding of its category plus seeded Gaussian noise. Two segmentation errors
of real models are reproduced: over-segmentation (a segment split in two along its longest image
axis, each half with its own noise) and under-segmentation (two touching segments reported as one,
embedded as their pixel-weighted mean). Structure (instance id 0) is not segmented. This is a sensor
model for testing the memory, not a claim about SEEM.
"""

from __future__ import annotations

import hashlib

import numpy as np

from sage.common.sim_truth import SimTruth
from sage.services.memory.config import SimEmbeddingConfig
from sage.services.memory.embedding import SegmentSet, TextEmbedder


class SimMemoryEmbedding:
    """Segments from ``SimTruth.instance_ids``; see the module docstring for the noise model."""

    reads_truth = True

    def __init__(self, config: SimEmbeddingConfig, text_encoder: TextEmbedder) -> None:
        self._config = config
        self.text_encoder = text_encoder
        self.embedding_dim = int(text_encoder.encode(["object"]).shape[1])

    def segment(
        self, rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, truth: SimTruth | None
    ) -> SegmentSet:
        if truth is None:
            raise ValueError(
                "the sim memory embedding backend needs the simulator's SimTruth for every frame"
            )
        ids = truth.instance_ids
        if ids.shape != depth_m.shape:
            raise ValueError(f"instance_ids has shape {ids.shape}, the depth image {depth_m.shape}")
        rng = self._frame_rng(ids)
        groups = self._instance_groups(ids, truth)
        if not groups:
            return SegmentSet.empty(ids.shape[0], ids.shape[1], self.embedding_dim)
        groups = self._under_segment(ids, groups, rng)
        segment_ids = np.zeros(ids.shape, np.int32)
        clean: list[np.ndarray] = []
        lookup = np.zeros(int(ids.max()) + 1, np.int32)
        for group_index, (members, _) in enumerate(groups, start=1):
            lookup[members] = group_index
        grouped = lookup[ids]
        for group_index, (members, category_embeddings) in enumerate(groups, start=1):
            rows, cols = np.nonzero(grouped == group_index)
            weights = np.array([np.count_nonzero(ids[rows, cols] == m) for m in members], np.float32)
            mean = (weights[:, None] * category_embeddings).sum(axis=0)
            for part_rows, part_cols in self._over_segment(rows, cols, rng):
                clean.append(mean / np.linalg.norm(mean))
                segment_ids[part_rows, part_cols] = len(clean)
        embeddings = self._noisy(np.stack(clean), rng)
        cfg = self._config
        confidences = np.clip(rng.normal(cfg.confidence_mean, cfg.confidence_std, len(clean)), 0.05, 1.0)
        return SegmentSet(segment_ids, embeddings, confidences.astype(np.float32))

    def _frame_rng(self, ids: np.ndarray) -> np.random.Generator:
        """A noise stream picked by the frame's content, so that replaying a frame replays its noise."""
        digest = hashlib.blake2b(np.ascontiguousarray(ids).tobytes(), digest_size=8).digest()
        return np.random.default_rng([self._config.seed, int.from_bytes(digest, "little")])

    def _instance_groups(self, ids: np.ndarray, truth: SimTruth) -> list[tuple[np.ndarray, np.ndarray]]:
        """One group per visible, labelled instance large enough to report: (member ids, their embeddings)."""
        present, counts = np.unique(ids[ids > 0], return_counts=True)
        keep = [
            int(i)
            for i, n in zip(present, counts, strict=True)
            if n >= self._config.min_segment_px and int(i) in truth.categories
        ]
        if not keep:
            return []
        vectors = self.text_encoder.encode([truth.categories[i] for i in keep])
        return [(np.array([i]), vectors[k : k + 1]) for k, i in enumerate(keep)]

    def _under_segment(
        self, ids: np.ndarray, groups: list[tuple[np.ndarray, np.ndarray]], rng: np.random.Generator
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Merge touching instance pairs, each with ``merge_probability``; an instance merges at most once."""
        p = self._config.merge_probability
        if p <= 0.0 or len(groups) < 2:
            return groups
        by_id = {int(members[0]): k for k, (members, _) in enumerate(groups)}
        pairs = _touching_pairs(ids)
        pairs = pairs[np.isin(pairs, list(by_id)).all(axis=1)]
        merged: set[int] = set()
        out: list[tuple[np.ndarray, np.ndarray]] = []
        for a, b in pairs[rng.permutation(len(pairs))]:
            if a in merged or b in merged or rng.random() >= p:
                continue
            merged.update((int(a), int(b)))
            ga, gb = groups[by_id[int(a)]], groups[by_id[int(b)]]
            out.append((np.concatenate([ga[0], gb[0]]), np.concatenate([ga[1], gb[1]])))
        out.extend(g for g in groups if int(g[0][0]) not in merged)
        return out

    def _over_segment(
        self, rows: np.ndarray, cols: np.ndarray, rng: np.random.Generator
    ) -> list[tuple[np.ndarray, np.ndarray]]:
        """Split a segment in two along its principal image axis with ``split_probability``."""
        if rows.size < 2 * self._config.min_segment_px or rng.random() >= self._config.split_probability:
            return [(rows, cols)]
        coords = np.stack([rows, cols], axis=1).astype(np.float64)
        centred = coords - coords.mean(axis=0)
        axis = np.linalg.eigh(np.einsum("ni,nj->ij", centred, centred))[1][:, -1]
        side = np.einsum("ni,i->n", centred, axis) > 0.0
        if side.all() or not side.any():
            return [(rows, cols)]
        return [(rows[side], cols[side]), (rows[~side], cols[~side])]

    def _noisy(self, clean: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, 1.0 / np.sqrt(clean.shape[1]), clean.shape)
        noisy = clean + self._config.noise_std * noise
        return (noisy / np.linalg.norm(noisy, axis=1, keepdims=True)).astype(np.float32)


def _touching_pairs(ids: np.ndarray) -> np.ndarray:
    """Unique (a, b) with a < b of distinct non-zero ids that are 4-neighbours somewhere in the image."""
    pairs = [
        np.stack([ids[:, :-1].ravel(), ids[:, 1:].ravel()], axis=1),
        np.stack([ids[:-1, :].ravel(), ids[1:, :].ravel()], axis=1),
    ]
    both = np.concatenate(pairs)
    both = both[(both[:, 0] != both[:, 1]) & (both > 0).all(axis=1)]
    return np.unique(np.sort(both, axis=1), axis=0)
