"""Typed inputs of the coordinator core, and their one conversion from the wire schemas.

Both run modes hand the core the same objects (DESIGN.md rule 2): the Zenoh adapter builds them from the
messages it receives with the ``*_from_wire`` functions below; the synchronous runner builds detection
and memory inputs from the very messages the detector and memory services would publish (their own
message functions), and similarity inputs from the frame it scored. Every observation validates itself
on construction, so a direct caller (a test, a benchmark) meets the same errors as a message would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sage.common.schemas import MemoryReply, NodeArray, Similarity

from .nodes import SearchNode, finite_position, memory_node, unit_score


@dataclass(frozen=True)
class SimilarityObservation:
    """One cosine similarity per prompt for a frame taken with camera pose ``T_map_cam`` (algorithm 4).

    ``prompts`` names what the values were scored against; None means "the task's prompts" (direct
    callers); a sample scored against other prompts is ignored by the core.
    """

    values: np.ndarray
    T_map_cam: np.ndarray = field(repr=False)
    stamp_s: float
    prompts: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
            raise ValueError(
                f"similarity values must be a non-empty 1D array of finite numbers, got {self.values!r}"
            )
        pose = np.asarray(self.T_map_cam, dtype=np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValueError(f"T_map_cam must be a finite 4x4 matrix, got shape {pose.shape}")
        if not math.isfinite(float(self.stamp_s)):
            raise ValueError(f"stamp_s must be finite, got {self.stamp_s!r}")
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "T_map_cam", pose)
        object.__setattr__(self, "stamp_s", float(self.stamp_s))
        if self.prompts is not None:
            object.__setattr__(self, "prompts", tuple(self.prompts))

    @classmethod
    def facing(
        cls,
        values: Sequence[float] | np.ndarray,
        x_m: float,
        y_m: float,
        yaw_rad: float,
        stamp_s: float,
        prompts: Sequence[str] | None = None,
    ) -> SimilarityObservation:
        """A sample from a level camera at ``(x_m, y_m)`` looking along ``yaw_rad`` (tests, benchmarks)."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        T = np.eye(4)
        T[:3, :3] = [[s, 0.0, c], [-c, 0.0, s], [0.0, -1.0, 0.0]]  # x right, y down, z forward
        T[0, 3], T[1, 3] = x_m, y_m
        return cls(
            np.asarray(values, dtype=np.float64), T, stamp_s, None if prompts is None else tuple(prompts)
        )

    @property
    def camera_xy_yaw(self) -> tuple[float, float, float]:
        """Camera position and heading on the floor plane (the optical z axis projected)."""
        forward = self.T_map_cam[:3, 2]
        return (
            float(self.T_map_cam[0, 3]),
            float(self.T_map_cam[1, 3]),
            math.atan2(float(forward[1]), float(forward[0])),
        )


@dataclass(frozen=True)
class DetectionObservation:
    """One instance the detector saw in one frame: its per-frame id, 3D centroid and mean confidence."""

    instance_id: int
    position: tuple[float, float, float]
    confidence: float

    def __post_init__(self) -> None:
        what = f"detection {self.instance_id}"
        object.__setattr__(self, "instance_id", int(self.instance_id))
        object.__setattr__(self, "position", finite_position(self.position, what))
        object.__setattr__(self, "confidence", unit_score(self.confidence, f"{what} confidence"))


def similarity_from_wire(msg: Similarity) -> SimilarityObservation:
    """A received ``scorer/similarity`` sample."""
    return SimilarityObservation(
        np.asarray(msg.values, dtype=np.float64),
        msg.camera_pose.to_matrix(),
        msg.header.stamp_s,
        tuple(msg.prompts),
    )


def detections_from_wire(msg: NodeArray) -> list[DetectionObservation]:
    """The nodes of one ``detector/nodes`` message; a node's instance id is its per-frame id."""
    return [
        DetectionObservation(n.id if n.instance_id is None else n.instance_id, n.position, n.score)
        for n in msg.nodes
    ]


def memory_nodes_from_wire(reply: MemoryReply) -> list[SearchNode]:
    """The nodes of a ``memory/query`` reply."""
    return [
        memory_node(n.id, n.position, n.score, 1.0 if n.confidence is None else n.confidence)
        for n in reply.nodes
    ]
