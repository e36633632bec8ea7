"""Search nodes: the common currency of frontiers, memory and detections (docs/architecture.md).

A node is ``(id, position xyz, score in [0, 1], source, observed)``; fused detection nodes also carry
``s_det, s_map, s_mem, s_fused`` (thesis eq. 38). On the wire the same idea is ``sage.GraphNode``
(:mod:`sage.common.schemas`); :mod:`.observations` converts between the two, once, at the core's boundary.
The class is validated on construction, so a node that exists is well formed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

NodeSource = Literal["frontier", "memory", "detection"]


def finite_position(value: Sequence[float] | np.ndarray, what: str) -> tuple[float, float, float]:
    """``value`` as three finite floats, or a ValueError that names ``what``."""
    array = np.asarray(value, dtype=np.float64).reshape(-1)
    if array.size != 3 or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} position must be 3 finite numbers (x, y, z), got {value!r}")
    return (float(array[0]), float(array[1]), float(array[2]))


def unit_score(value: float, what: str) -> float:
    """``value`` as a float in [0, 1], or a ValueError that names ``what``."""
    score = float(value)
    if not (math.isfinite(score) and 0.0 <= score <= 1.0):
        raise ValueError(f"{what} must be a finite number in [0, 1], got {value!r}")
    return score


@dataclass(frozen=True)
class SearchNode:
    """One hypothesis of where to go or what was found, in the map frame."""

    node_id: int
    position: tuple[float, float, float]
    score: float
    source: NodeSource
    observed: bool
    s_det: float | None = None
    s_map: float | None = None
    s_mem: float | None = None
    s_fused: float | None = None
    confidence: float = 1.0
    """Memory nodes: the memory's belief that the object is still there (docs/memory.md, "Revision");
    fusion and relevance weigh a memory node by ``score * confidence``."""

    @property
    def xy(self) -> tuple[float, float]:
        return (self.position[0], self.position[1])


def memory_node(
    node_id: int, position: Sequence[float] | np.ndarray, score: float, confidence: float = 1.0
) -> SearchNode:
    """A validated memory node as the memory answers it; ``observed`` is filled in by the world later."""
    what = f"memory node {node_id}"
    return SearchNode(
        int(node_id),
        finite_position(position, what),
        unit_score(score, f"{what} score"),
        "memory",
        False,
        confidence=unit_score(confidence, f"{what} confidence"),
    )


def believed_scores(nodes: Sequence[SearchNode]) -> np.ndarray:
    """(N,) memory node scores weighed by the memory's belief in them: ``score * confidence``."""
    return np.array([n.score * n.confidence for n in nodes], dtype=np.float64)


def positions_xy(nodes: Sequence[SearchNode]) -> np.ndarray:
    """(N, 2) planar positions of nodes."""
    return np.array([n.xy for n in nodes], dtype=np.float64).reshape(-1, 2)
