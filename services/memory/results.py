"""What the memory core returns: integration outcomes, query results with graph nodes, and stats.

Field names follow the message schemas (``sage.common.schemas``: ``GraphNode``, ``MemoryReply``,
``MemoryStats``) so that the adapter copies them across without translation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sage.common.schemas import GraphNode, MemoryReply
from sage.services.memory.clustering import Clusters
from sage.services.memory.origins import OriginTable


@dataclass(frozen=True)
class IntegrateResult:
    """Whether a frame became a keyframe, and what it changed.

    ``reason`` says why a frame was not integrated, or notes a budget shortfall when it was.
    ``regions_missed`` counts regions in view that no segment matched, ``regions_removed`` those whose
    belief reached the removal floor (both 0 without revision).
    """

    accepted: bool
    reason: str
    new_regions: int = 0
    fused_regions: int = 0
    blocks_used: int = 0
    blocks_new: int = 0
    blocks_dropped: int = 0
    regions_missed: int = 0
    regions_removed: int = 0


@dataclass(frozen=True)
class MemoryNode:
    """A memory graph node (thesis eq. 20): an object hypothesis at a cluster centroid.

    ``score`` is eq. 19 normalised to [0, 1] (see :mod:`sage.services.memory.clustering`);
    ``percentile_score`` is eq. 18 and ``weighted_score`` eq. 19 before normalisation. ``id`` is the
    node's rank in its reply (0 is the best); ``region_ids`` are the regions its points came from.
    ``confidence`` is the belief that the object is still there (the mean confidence of its points'
    regions, :mod:`sage.services.memory.revision`); 1 without revision. ``origins`` are the robots whose
    keyframes built those regions (:mod:`sage.services.memory.origins`).
    """

    id: int
    position: tuple[float, float, float]
    score: float
    n_points: int
    region_ids: tuple[int, ...]
    percentile_score: float
    weighted_score: float
    confidence: float = 1.0
    source: str = "memory"
    origins: tuple[str, ...] = ()
    observed: bool = True


def memory_nodes(
    clusters: Clusters,
    region_of_point: np.ndarray,
    confidence: np.ndarray,
    region_origin: np.ndarray,
    origins: OriginTable,
) -> list[MemoryNode]:
    """One node per cluster: ``region_of_point`` gives the region of each clustered input point,
    ``confidence`` each node's belief, ``region_origin`` each region's robot bitmask."""
    in_cluster = clusters.input_cluster >= 0
    pairs = np.unique(
        np.stack([clusters.input_cluster[in_cluster], region_of_point[in_cluster]], axis=1), axis=0
    )
    nodes = []
    for i, c in enumerate(clusters.centroids):
        regions = pairs[pairs[:, 0] == i, 1]
        nodes.append(
            MemoryNode(
                id=i,
                position=(float(c[0]), float(c[1]), float(c[2])),
                score=float(clusters.scores[i]),
                n_points=int(clusters.sizes[i]),
                region_ids=tuple(int(r) for r in regions),
                percentile_score=float(clusters.percentile[i]),
                weighted_score=float(clusters.weighted[i]),
                confidence=float(confidence[i]),
                origins=origins.names_of(int(np.bitwise_or.reduce(region_origin[regions], initial=0))),
            )
        )
    return nodes


@dataclass(frozen=True)
class QueryResult:
    """Nodes for a query, best first, and optionally the downsampled semantic point cloud behind them.

    ``regions`` and ``similarities`` are the retrieved top-k region ids and their cosine similarity
    with the query. With points: ``points`` (N, 3) float32, ``point_scores`` (N,) float32 in [0, 1] and
    ``point_node`` (N,) int32, the id of the node each point belongs to.
    """

    prompt: str
    nodes: list[MemoryNode]
    regions: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    similarities: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    points: np.ndarray | None = None
    point_scores: np.ndarray | None = None
    point_node: np.ndarray | None = None


def reply_message(result: QueryResult, with_points: bool, latency_s: float) -> MemoryReply:
    """The ``memory/query`` reply for a result: what the adapter sends and the synchronous runner hands
    the coordinator, so memory nodes take the same path in both run modes. Scores are clamped to [0, 1]
    (eq. 19 normalised can overshoot by rounding)."""
    nodes = [
        GraphNode(
            id=n.id,
            position=n.position,
            score=min(1.0, max(0.0, n.score)),
            source="memory",
            observed=n.observed,
            n_points=n.n_points,
            s_mem=min(1.0, max(0.0, n.score)),
            confidence=min(1.0, max(0.0, n.confidence)),
            origins=list(n.origins),
        )
        for n in result.nodes
    ]
    return MemoryReply(
        prompt=result.prompt,
        nodes=nodes,
        points=result.points if with_points else None,
        point_scores=result.point_scores if with_points else None,
        latency_s=latency_s,
    )


@dataclass(frozen=True)
class MemoryStats:
    """What the memory holds (the adapter's metrics and the ``memory/stats`` reply)."""

    keyframes_integrated: int
    frames_received: int
    frames_skipped: int
    blocks_used: int
    block_budget: int
    blocks_dropped: int
    budget_exhausted: bool
    regions: int
    bytes_held: int
    bytes_per_block: int
    device: str
    last_snapshot: str
