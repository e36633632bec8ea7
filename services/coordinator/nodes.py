"""Graph nodes: the common currency of frontiers, memory and detections (docs/architecture.md).

A node is ``(id, position xyz, score in [0, 1], source, observed)``; fused detection nodes also carry
``s_det, s_map, s_mem, s_fused`` (thesis eq. 38). Inputs from the memory and the detector are parsed and
validated here, at the core's public boundary.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

NodeSource = Literal["frontier", "memory", "detection"]


@dataclass(frozen=True)
class GraphNode:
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

    @property
    def xy(self) -> tuple[float, float]:
        return (self.position[0], self.position[1])


@dataclass(frozen=True)
class DetectionObservation:
    """One instance the detector saw in one frame: its per-frame id, 3D centroid and mean confidence."""

    instance_id: int
    position: tuple[float, float, float]
    confidence: float


def _position(value: Sequence[float] | np.ndarray, what: str) -> tuple[float, float, float]:
    array = np.asarray(value, dtype=np.float64).reshape(-1)
    if array.size != 3 or not np.all(np.isfinite(array)):
        raise ValueError(f"{what} position must be 3 finite numbers (x, y, z), got {value!r}")
    return (float(array[0]), float(array[1]), float(array[2]))


def _unit_score(value: float, what: str) -> float:
    score = float(value)
    if not (math.isfinite(score) and 0.0 <= score <= 1.0):
        raise ValueError(f"{what} must be a finite number in [0, 1], got {value!r}")
    return score


def parse_detections(
    nodes: Iterable[tuple[int, Sequence[float] | np.ndarray, float]],
) -> list[DetectionObservation]:
    """Validate detector nodes given as (instance_id, xyz, confidence)."""
    out = []
    for i, node in enumerate(nodes):
        if len(node) != 3:
            raise ValueError(f"detection {i} must be (instance_id, xyz, confidence), got {node!r}")
        instance_id, xyz, confidence = node
        out.append(
            DetectionObservation(
                int(instance_id),
                _position(xyz, f"detection {i}"),
                _unit_score(confidence, f"detection {i} confidence"),
            )
        )
    return out


def parse_memory_nodes(nodes: Iterable[tuple[int, Sequence[float] | np.ndarray, float]]) -> list[GraphNode]:
    """Validate memory nodes given as (node_id, xyz, score); ``observed`` is filled in later."""
    out = []
    for i, node in enumerate(nodes):
        if len(node) != 3:
            raise ValueError(f"memory node {i} must be (node_id, xyz, score), got {node!r}")
        node_id, xyz, score = node
        out.append(
            GraphNode(
                int(node_id),
                _position(xyz, f"memory node {i}"),
                _unit_score(score, f"memory node {i} score"),
                "memory",
                False,
            )
        )
    return out


def positions_xy(nodes: Sequence[GraphNode]) -> np.ndarray:
    """(N, 2) planar positions of nodes."""
    return np.array([n.xy for n in nodes], dtype=np.float64).reshape(-1, 2)
