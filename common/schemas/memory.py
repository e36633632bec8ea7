"""The semantic memory's requests and replies: top-k retrieval, snapshots, and what it holds."""

from __future__ import annotations

from typing import Annotated

import numpy as np
from pydantic import Field

from sage.common.arrays import ArraySpec
from sage.common.schemas.base import MAX_NODES, Message, Prompt, register
from sage.common.schemas.perception import GraphNode


@register
class MemoryQuery(Message):
    """Text query against the semantic memory (DESIGN.md: top-k region retrieval)."""

    SCHEMA = "sage.MemoryQuery"
    prompt: Prompt
    top_k: int = Field(default=10, ge=1, le=100)
    with_points: bool = False


@register
class MemoryReply(Message):
    """Memory graph nodes for a query, optionally with the semantic point cloud behind them."""

    SCHEMA = "sage.MemoryReply"
    prompt: str
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    points: Annotated[np.ndarray, ArraySpec("float32", (None, 3))] | None = None
    point_scores: Annotated[np.ndarray, ArraySpec("float32", (None,))] | None = None
    latency_s: float = Field(default=0.0, ge=0.0)


@register
class MemorySnapshot(Message):
    """Save or load a snapshot by name, in the memory's own snapshot folder (never a path: a request
    cannot reach a file outside that folder). An empty name means the next numbered snapshot (save)
    or the newest valid one (load)."""

    SCHEMA = "sage.MemorySnapshot"
    name: str = Field(default="", max_length=72, pattern=r"^([A-Za-z0-9][A-Za-z0-9_.-]*)?$")


@register
class MemoryStats(Message):
    """What the memory holds, and whether its block budget is exhausted."""

    SCHEMA = "sage.MemoryStats"
    keyframes_integrated: int = Field(ge=0)
    frames_received: int = Field(default=0, ge=0)
    blocks_used: int = Field(ge=0)
    block_budget: int = Field(ge=0)
    budget_exhausted: bool
    regions: int = Field(ge=0)
    bytes_held: int = Field(ge=0)
    device: str
    last_snapshot: str = ""
