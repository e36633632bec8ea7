"""The memory core: persistent semantic 3D mapping and retrieval (thesis section 3.3, OpenFusion).

Integration of a keyframe (:meth:`MemoryCore.integrate`):

1. the pose gate drops frames from viewpoints the map already has (:mod:`.keyframes`);
2. the embedding backend segments the image and embeds each segment (:mod:`.embedding`);
3. the depth image is fused into the TSDF volume, within the block budget (:mod:`.volume`);
4. the map's regions are rendered at the keyframe's pose: every valid pixel is lifted to its surface
   voxel and reads that voxel's region id, giving a region id image (:mod:`.semantics`);
5. segments are associated with the rendered regions by IoU and embedding similarity through a linear
   assignment; matched regions fuse the segment's embedding, the others become new regions
   (:mod:`.association`, :mod:`.regions`);
6. every pixel's voxel takes the region of its segment by a confidence-weighted winner-take-all vote;
7. with ``revision.enabled``, regions in view that no segment matched lose belief, matched ones gain it
   (negative evidence, :mod:`.revision`); regions that lost it all have their labels erased.

Step 4 reads labels at the surface the keyframe observes instead of ray casting the TSDF: after step 3
that surface is the TSDF's zero crossing seen from this pose, so both render the same voxels where the
map and the frame agree. Open3D 0.20's ``VoxelBlockGrid.ray_cast`` cannot render custom attributes,
costs 38 ms at 320x240 on the CPU against about 5 ms for the lookup, and on the CPU it drops tiles of
its range map (10 to 25 % of the pixels, differently from run to run), which would make association
non-deterministic.

A query (:meth:`MemoryCore.query`) ranks regions by cosine similarity with the prompt, gathers the
labelled voxels of the top-k regions through a (block, region) index (it reads only the blocks of
those regions), scores each point by its region's similarity mapped to [0, 1], groups the regions by
embedding similarity (the thesis's instance-aware grouping) and turns each group's points into graph
nodes (:mod:`.clustering`, thesis eq. 16 to 20). A labelled voxel is the voxel nearest to
an observed surface point, so its centre lies within half a voxel diagonal of the surface. Without
revision the world is taken to be static, as in OpenFusion; with it, regions whose belief fell to the
return floor are not retrieved, and each node carries the mean confidence of its points' regions.

The core does no I/O except in :meth:`save`, :meth:`load`, :meth:`maybe_snapshot`, :meth:`save_next`
and :meth:`restore_latest`, which read and write snapshot files (:mod:`.snapshot`); the adapter does
its snapshot I/O itself, outside its lock, through :meth:`export_state`, :meth:`adopt`,
:meth:`snapshot_due` and :meth:`snapshot_written`. The core reads no clock:
times are arguments. It is not thread-safe; the adapter serialises calls.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from sage.common.geometry.camera import backproject
from sage.common.geometry.frames import camera_to_map, rigid_inverse
from sage.common.schemas import MAX_PROMPT_CHARS
from sage.common.sim_truth import SimTruth
from sage.services.memory.association import associate
from sage.services.memory.clustering import extract_clusters, semantic_groups
from sage.services.memory.config import MemoryConfig
from sage.services.memory.embedding import MemoryEmbeddingBackend, SegmentSet
from sage.services.memory.inputs import check_segments, normalised_query, validate_frame
from sage.services.memory.keyframes import KeyframeGate
from sage.services.memory.origins import OriginTable
from sage.services.memory.regions import RegionDictionary
from sage.services.memory.results import IntegrateResult, MemoryStats, QueryResult, memory_nodes
from sage.services.memory.revision import RegionBelief, observe
from sage.services.memory.semantics import SemanticSlots, majority_per_voxel, winner_take_all
from sage.services.memory.snapshot import (
    MemoryState,
    SnapshotInfo,
    newest_snapshots,
    read_snapshot,
    write_next_snapshot,
    write_snapshot,
)
from sage.services.memory.volume import TsdfVolume

log = logging.getLogger(__name__)

_COUNTERS = ("frames_received", "keyframes_integrated", "frames_skipped", "blocks_dropped")


class MemoryCore:
    """TSDF volume, per-voxel region labels and the region dictionary, with queries and snapshots."""

    def __init__(self, config: MemoryConfig, embedder: MemoryEmbeddingBackend) -> None:
        """A memory on ``embedder``; prompts are embedded by ``embedder.text_encoder`` (its space)."""
        self._config = config
        self._embedder = embedder
        self._volume = TsdfVolume(config.tsdf, config.device)
        self._slots = SemanticSlots(
            self._volume.capacity, self._volume.voxels_per_block, config.semantics.slots_per_block
        )
        self._regions = RegionDictionary(int(embedder.embedding_dim))
        self._belief = RegionBelief(config.revision)
        self._origins = OriginTable()
        self._keyframes = KeyframeGate(config.keyframe.translation_m, config.keyframe.rotation_deg)
        self._counters = dict.fromkeys(_COUNTERS, 0)
        self._stamp_s = 0.0
        self._last_snapshot = ""
        self._snapshot_clock_s: float | None = None
        self._keyframes_at_snapshot = 0
        self._changed_since_snapshot = False
        self._snapshot_now = False
        self._generation = 0

    @property
    def config(self) -> MemoryConfig:
        return self._config

    # ------------------------------------------------------------------ integration

    def integrate(
        self,
        rgb: np.ndarray,
        depth: np.ndarray,
        K: np.ndarray,
        T_map_cam: np.ndarray,
        stamp_s: float,
        truth: SimTruth | None = None,
        origin: str | None = None,
    ) -> IntegrateResult:
        """Integrate one RGB-D frame if it is a keyframe; raises ValueError for a malformed frame.

        ``rgb`` uint8 HxWx3; ``depth`` float32 metres (0, NaN or inf: no return) or uint16 in units of
        ``1 / tsdf.depth_units_per_m`` m; ``K`` float64 3x3; ``T_map_cam`` float64 4x4 camera-to-map.
        ``origin`` is the robot that took the frame (default: ``robot_id``), recorded on its regions.
        """
        depth_m = validate_frame(self._config.tsdf, rgb, depth, K, T_map_cam, stamp_s, truth)
        self._counters["frames_received"] += 1
        self._stamp_s = max(self._stamp_s, float(stamp_s))
        rejection = self._keyframes.rejection(T_map_cam)
        if rejection is not None:
            self._counters["frames_skipped"] += 1
            return IntegrateResult(False, rejection, blocks_used=self._volume.blocks_used)
        if not (depth_m > 0.0).any():
            self._counters["frames_skipped"] += 1
            cfg = self._config.tsdf
            reason = f"no depth return between {cfg.depth_min_m} and {cfg.depth_max_m} m"
            return IntegrateResult(False, reason, blocks_used=self._volume.blocks_used)
        truth = truth if self._embedder.reads_truth else None  # a real backend never sees the truth
        segments = self._embedder.segment(rgb, depth_m, K, truth)  # before any change: it may refuse
        check_segments(segments, depth_m.shape, self._regions.dim)
        bit = self._origins.bit(self._config.robot_id if origin is None else origin)
        volume = self._volume.integrate(depth_m, K, rigid_inverse(T_map_cam))
        self._counters["blocks_dropped"] += volume.blocks_dropped
        revision = self._config.revision
        evidence = None
        if revision.enabled:  # judged on the labels the map held before this keyframe
            evidence = observe(
                self._volume,
                self._slots,
                self._regions.embeddings,
                depth_m,
                K,
                T_map_cam,
                segments,
                revision,
                self._config.tsdf.depth_min_m,
                self._config.semantics.min_similarity,
            )
        new_regions, fused = self._update_semantics(depth_m, K, T_map_cam, segments, bit)
        missed = removed = 0
        if evidence is not None:
            outcome = self._belief.revise(evidence, fused)
            self._slots.erase_regions(outcome.removed)
            missed, removed = outcome.misses, len(outcome.removed)
        self._keyframes.add(T_map_cam)
        self._counters["keyframes_integrated"] += 1
        self._changed_since_snapshot = True
        self._generation += 1
        reason = "integrated"
        if volume.blocks_dropped:
            reason += f"; block budget exhausted: {volume.blocks_dropped} new blocks not allocated"
        return IntegrateResult(
            True,
            reason,
            new_regions=new_regions,
            fused_regions=len(fused),
            blocks_used=self._volume.blocks_used,
            blocks_new=volume.blocks_new,
            blocks_dropped=volume.blocks_dropped,
            regions_missed=missed,
            regions_removed=removed,
        )

    def _update_semantics(
        self,
        depth_m: np.ndarray,
        K: np.ndarray,
        T_map_cam: np.ndarray,
        segments: SegmentSet,
        origin: int,
    ) -> tuple[int, np.ndarray]:
        """Steps 4 to 6 of the module docstring; returns (new regions, ids of the fused regions)."""
        rows, cols = np.nonzero(depth_m > 0.0)
        points = camera_to_map(backproject(cols, rows, depth_m[rows, cols], K), T_map_cam)
        buf, local, located = self._volume.locate(points)
        rows, cols, buf, local = rows[located], cols[located], buf[located], local[located]
        blocks, block_row = np.unique(buf, return_inverse=True)
        block_row = block_row.reshape(-1)
        labels, confidence = self._slots.dense(blocks)
        rendered = labels[block_row, local]
        segment = segments.segment_ids[rows, cols]
        n = segments.count
        if n == 0:
            return 0, np.zeros(0, np.int32)

        stride = self._config.semantics.association_stride_px
        sampled = (rows % stride == 0) & (cols % stride == 0)
        association = associate(
            segment[sampled],
            rendered[sampled],
            segments.embeddings,
            self._regions.embeddings,
            self._config.semantics,
        )
        region_of_segment = association.region_of_segment.copy()
        visible = np.zeros(n, dtype=bool)
        visible[segment[segment > 0] - 1] = True
        new = visible & (region_of_segment == 0)
        region_of_segment[new] = self._regions.add(
            segments.embeddings[new], segments.confidences[new], origin
        )
        self._belief.add(int(new.sum()))
        fused = visible & ~new
        self._regions.fuse(
            region_of_segment[fused], segments.embeddings[fused], segments.confidences[fused], origin
        )

        observed = segment > 0
        voxel = block_row[observed] * self._volume.voxels_per_block + local[observed]
        region = region_of_segment[segment[observed] - 1]
        region_conf = segments.confidences[segment[observed] - 1]
        voxel, region, region_conf = majority_per_voxel(voxel, region, region_conf)
        flat_labels, flat_conf = labels.reshape(-1), confidence.reshape(-1)
        flat_labels[voxel], flat_conf[voxel] = winner_take_all(
            flat_labels[voxel], flat_conf[voxel], region, region_conf, self._config.semantics.confidence_max
        )
        self._slots.store(blocks, labels, confidence)
        return int(new.sum()), np.unique(region_of_segment[fused]).astype(np.int32)

    # ------------------------------------------------------------------ queries

    def query(self, prompt: str, top_k: int | None = None, with_points: bool = False) -> QueryResult:
        """Memory graph nodes for a text prompt (embedded by the backend's text encoder), best first."""
        if not isinstance(prompt, str) or not prompt.strip():
            raise ValueError("the prompt must be a non-empty string")
        text = prompt.strip()
        if len(text) > MAX_PROMPT_CHARS:
            raise ValueError(f"the prompt is {len(text)} characters long; the limit is {MAX_PROMPT_CHARS}")
        embedding = np.asarray(self._embedder.text_encoder.encode([text]), dtype=np.float32)[0]
        return self.query_embedding(embedding, top_k, with_points, prompt=text)

    def query_embedding(
        self,
        text_embedding: np.ndarray,
        top_k: int | None = None,
        with_points: bool = False,
        prompt: str = "",
    ) -> QueryResult:
        """Memory graph nodes for a query embedding (D,), best first (thesis eq. 16 to 20)."""
        cfg = self._config.retrieval
        k = cfg.top_k if top_k is None else top_k
        if isinstance(k, bool) or not isinstance(k, int | np.integer) or not 1 <= k <= cfg.max_top_k:
            raise ValueError(f"top_k must be an integer in 1..{cfg.max_top_k}, got {top_k!r}")
        query = normalised_query(text_embedding, self._regions.dim)

        n_regions = self._regions.count
        similarity = self._regions.similarity(query)
        similarity[self._slots.region_voxel_counts(n_regions)[: n_regions + 1] == 0] = -np.inf
        revising = self._config.revision.enabled
        if revising:
            similarity[~self._belief.returned()] = -np.inf
        candidates = np.flatnonzero(np.isfinite(similarity))
        top = candidates[np.lexsort((candidates, -similarity[candidates]))][: int(k)].astype(np.int32)
        empty = QueryResult(prompt, [], top, similarity[top].astype(np.float32))
        if top.size == 0:
            return empty

        buf, local, region = self._slots.labelled_voxels(self._slots.blocks_of(top), top)
        points = self._volume.voxel_centres(buf, local)
        span = cfg.similarity_high - cfg.similarity_low
        point_score = np.clip((similarity[region] - cfg.similarity_low) / span, 0.0, 1.0)
        group_of_top = semantic_groups(self._regions.embeddings[top], cfg.group_similarity)
        rank_of_region = np.zeros(n_regions + 1, np.int64)
        rank_of_region[top] = np.arange(len(top))
        clusters = extract_clusters(
            points,
            point_score,
            group_of_top[rank_of_region[region]],
            cfg.leaf_size_m,
            cfg.cluster_tolerance_m,
            cfg.min_points,
            cfg.max_points,
            cfg.percentile,
        )
        node_confidence = np.ones(len(clusters.centroids))
        if revising:
            in_cluster = clusters.input_cluster >= 0
            member = clusters.input_cluster[in_cluster]
            point_confidence = self._belief.confidence()[region[in_cluster]]
            node_confidence = np.bincount(
                member, weights=point_confidence, minlength=len(node_confidence)
            ) / np.maximum(np.bincount(member, minlength=len(node_confidence)), 1)
        nodes = memory_nodes(clusters, region, node_confidence, self._regions.origin, self._origins)
        if not with_points:
            return QueryResult(prompt, nodes, top, similarity[top].astype(np.float32))
        return QueryResult(
            prompt,
            nodes,
            top,
            similarity[top].astype(np.float32),
            points=clusters.points.astype(np.float32),
            point_scores=clusters.point_scores.astype(np.float32),
            point_node=clusters.point_cluster.astype(np.int32),
        )

    # ------------------------------------------------------------------ administration

    def clear(self) -> None:
        """Forget everything; the next :meth:`maybe_snapshot` records the empty memory."""
        self._volume.clear()
        self._slots.clear()
        self._regions.clear()
        self._belief.clear()
        self._origins.clear()
        self._keyframes.clear()
        self._counters = dict.fromkeys(_COUNTERS, 0)
        self._keyframes_at_snapshot = 0
        self._snapshot_now = True
        self._generation += 1

    def stats(self) -> MemoryStats:
        used = self._volume.blocks_used
        return MemoryStats(
            keyframes_integrated=self._counters["keyframes_integrated"],
            frames_received=self._counters["frames_received"],
            frames_skipped=self._counters["frames_skipped"],
            blocks_used=used,
            block_budget=self._volume.budget,
            blocks_dropped=self._counters["blocks_dropped"],
            budget_exhausted=self._counters["blocks_dropped"] > 0 or used >= self._volume.budget,
            regions=self._regions.count,
            bytes_held=self._volume.bytes_held
            + self._slots.bytes_held(used)
            + self._regions.bytes_held
            + self._belief.bytes_held
            + self._keyframes.poses.nbytes,
            bytes_per_block=self._volume.bytes_per_block + self._slots.bytes_per_block,
            device=self._volume.device,
            last_snapshot=self._last_snapshot,
        )

    def export_state(self) -> MemoryState:
        """Everything the memory holds as plain arrays, blocks ordered by coordinate."""
        buf, keys, tsdf, weight = self._volume.export_blocks()
        embeddings, weights, support = self._regions.export()
        tsdf_cfg = self._config.tsdf
        return MemoryState(
            voxel_size_m=float(tsdf_cfg.voxel_size_m),
            block_resolution=int(tsdf_cfg.block_resolution_voxels),
            slots_per_block=self._slots.slots,
            embedding_dim=self._regions.dim,
            block_keys=keys,
            tsdf=tsdf,
            weight=weight,
            slot_local=self._slots.local[buf],
            slot_label=self._slots.label[buf],
            slot_confidence=self._slots.confidence[buf],
            region_embeddings=embeddings,
            region_weight=weights,
            region_support=support,
            region_log_odds=self._belief.export(),
            region_origins=self._regions.origin[1:].copy(),
            origin_robots=self._origins.names,
            keyframe_poses=self._keyframes.poses.copy(),
            counters=dict(self._counters),
            stamp_s=self._stamp_s,
        )

    def import_state(self, state: MemoryState) -> None:
        """Replace the memory by ``state``; raises ValueError (leaving the memory as it was) if it does
        not fit this configuration."""
        state.validate()
        tsdf_cfg = self._config.tsdf
        expected = {
            "voxel_size_m": float(tsdf_cfg.voxel_size_m),
            "block_resolution": int(tsdf_cfg.block_resolution_voxels),
            "slots_per_block": self._slots.slots,
            "embedding_dim": self._regions.dim,
        }
        for name, value in expected.items():
            found = getattr(state, name)
            if not math.isclose(found, value, rel_tol=1e-9):
                raise ValueError(f"the snapshot has {name} {found}, this memory is configured for {value}")
        if len(state.block_keys) > self._volume.budget:
            raise ValueError(
                f"the snapshot holds {len(state.block_keys)} blocks, the budget is {self._volume.budget}"
            )
        if len(np.unique(state.block_keys, axis=0)) != len(state.block_keys):
            raise ValueError("the snapshot's block coordinates contain duplicates")
        buf = self._volume.import_blocks(state.block_keys, state.tsdf, state.weight)
        self._slots.clear()
        self._slots.assign(buf, state.slot_local, state.slot_label, state.slot_confidence)
        self._regions.restore(
            state.region_embeddings, state.region_weight, state.region_support, state.region_origins
        )
        self._origins.restore(state.origin_robots)
        self._belief.restore(state.region_log_odds)
        self._keyframes.restore(state.keyframe_poses)
        self._counters = {name: int(state.counters.get(name, 0)) for name in _COUNTERS}
        self._stamp_s = float(state.stamp_s)
        self._keyframes_at_snapshot = self._counters["keyframes_integrated"]
        self._changed_since_snapshot = False
        self._snapshot_now = True
        self._generation += 1

    def save(self, path: str | Path) -> SnapshotInfo:
        """Write a snapshot to ``path`` atomically."""
        info = write_snapshot(path, self.export_state())
        self._last_snapshot = str(info.path)
        return info

    def load(self, path: str | Path) -> SnapshotInfo:
        """Replace the memory by the snapshot at ``path`` (a :class:`SnapshotError`, a ValueError, if
        it is corrupt or does not fit this configuration; the memory is then unchanged)."""
        state, info = read_snapshot(path)
        self.adopt(state, info)
        return info

    def adopt(self, state: MemoryState, info: SnapshotInfo) -> None:
        """Replace the memory by a snapshot read elsewhere (by the adapter, outside its lock); a
        ValueError, leaving the memory as it was, when it does not fit this configuration."""
        self.import_state(state)
        self._last_snapshot = str(info.path)

    def restore_latest(
        self, directory: str | Path, snapshots: Iterable[tuple[MemoryState, SnapshotInfo]] | None = None
    ) -> SnapshotInfo | None:
        """Load the newest snapshot in ``directory`` (or of ``snapshots``, newest first) that verifies and
        fits; None if there is none."""
        for state, info in newest_snapshots(directory) if snapshots is None else snapshots:
            try:
                self.adopt(state, info)
            except ValueError as exc:
                log.warning("skipping snapshot %s: %s", info.path, exc)
                continue
            self._snapshot_clock_s = None
            self._snapshot_now = False
            log.info("restored memory from %s (%d blocks, %d regions)", info.path, info.blocks, info.regions)
            return info
        return None

    def maybe_snapshot(self, now_s: float, directory: str | Path) -> Path | None:
        """Write the next automatic snapshot into ``directory`` if one is due at time ``now_s``.

        Due when the memory changed since the last snapshot and either ``snapshot.every_keyframes`` new
        keyframes arrived or ``snapshot.every_s`` passed; a clear or a load is due at once. The clock
        starts at the first call.
        """
        if not self.snapshot_due(now_s):
            return None
        info = self.save_next(directory)
        self._snapshot_clock_s = now_s
        return info.path

    def snapshot_due(self, now_s: float) -> bool:
        """Whether an automatic snapshot is due at ``now_s`` (the rule of :meth:`maybe_snapshot`)."""
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        cfg = self._config.snapshot
        if self._snapshot_clock_s is None:
            self._snapshot_clock_s = now_s
        new_keyframes = self._counters["keyframes_integrated"] - self._keyframes_at_snapshot
        return self._snapshot_now or (
            self._changed_since_snapshot
            and (
                (cfg.every_keyframes > 0 and new_keyframes >= cfg.every_keyframes)
                or (cfg.every_s > 0 and now_s - self._snapshot_clock_s >= cfg.every_s)
            )
        )

    @property
    def generation(self) -> int:
        """Counts changes (keyframes, clears, loads): a snapshot records the generation it exported."""
        return self._generation

    def save_next(self, directory: str | Path) -> SnapshotInfo:
        """Write the next numbered snapshot into ``directory`` (keeping the newest ``snapshot.keep``)."""
        generation = self._generation
        info = write_next_snapshot(directory, self.export_state(), self._config.snapshot.keep)
        self.snapshot_written(info, generation)
        return info

    def snapshot_written(self, info: SnapshotInfo, generation: int, now_s: float | None = None) -> None:
        """Record a numbered snapshot of generation ``generation`` written (perhaps by the adapter outside
        its lock); a change made meanwhile stays due. ``now_s`` restarts the snapshot clock."""
        self._last_snapshot = str(info.path)
        if now_s is not None:
            self._snapshot_clock_s = now_s
        if generation == self._generation:
            self._keyframes_at_snapshot = self._counters["keyframes_integrated"]
            self._changed_since_snapshot = False
            self._snapshot_now = False
