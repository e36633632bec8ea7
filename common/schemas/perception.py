"""What the perception services follow and give: the target prompt, similarities and graph nodes.

``GraphNode`` is the one wire form of a hypothesis, whichever of detector, memory or coordinator
made it; it travels inside node arrays, detections and memory replies.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, StringConstraints, model_validator

from sage.common.arrays import ArraySpec
from sage.common.schemas.base import MAX_NODES, Header, Message, Pose, Prompt, Vec3, register


@register
class TaskPrompt(Message):
    """The current search target, latched for late joiners (scorer, detector follow it)."""

    SCHEMA = "sage.TaskPrompt"
    header: Header
    task_id: str = Field(min_length=1, max_length=64)
    prompt: Prompt
    zero_shot_prompt: Prompt | None = None

    @property
    def prompts(self) -> list[str]:
        """Prompts the scorer scores: the target, then the value-map prompt when given."""
        return [self.prompt] if self.zero_shot_prompt is None else [self.prompt, self.zero_shot_prompt]


@register
class Similarity(Message):
    """Image-text cosine similarity of one frame per prompt (scorer output)."""

    SCHEMA = "sage.Similarity"
    header: Header
    task_id: str
    prompts: list[str] = Field(min_length=1, max_length=8)
    values: list[float] = Field(min_length=1, max_length=8)
    camera_pose: Pose
    frame_seq: int = Field(ge=0)

    @model_validator(mode="after")
    def _paired(self) -> Similarity:
        if len(self.prompts) != len(self.values):
            raise ValueError(f"{len(self.prompts)} prompts but {len(self.values)} values")
        if any(not -1.0 <= v <= 1.0 for v in self.values):
            raise ValueError(f"cosine similarities must lie in [-1, 1], got {self.values}")
        return self


NodeSource = Literal["frontier", "memory", "detection"]


class GraphNode(Message):
    """A semantic hypothesis ``(id, position, score, source, observed)``; detections add eq. 38's terms,
    memory nodes their ``confidence``: the memory's belief that the object is still there (docs/memory.md,
    "Revision"; 1 with revision off, None for other sources) and their ``origins``: the robots whose
    keyframes the node's regions came from (docs/memory.md, "Fleet mode"; empty when not recorded)."""

    SCHEMA = "sage.GraphNode"
    id: int = Field(ge=0)
    position: Vec3
    score: float = Field(ge=0.0, le=1.0)
    source: NodeSource
    observed: bool = True
    instance_id: int | None = None
    n_points: int = Field(default=0, ge=0)
    s_det: float | None = Field(default=None, ge=0.0, le=1.0)
    s_map: float | None = Field(default=None, ge=0.0, le=1.0)
    s_mem: float | None = Field(default=None, ge=0.0, le=1.0)
    s_fused: float | None = Field(default=None, ge=0.0, le=1.0)
    confidence: float | None = Field(default=None, ge=0.0, le=1.0)
    origins: list[Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_-]{1,64}$")]] = Field(
        default_factory=list, max_length=64
    )


@register
class NodeArray(Message):
    """Graph nodes of one source for one prompt (detector output, memory reply, coordinator view)."""

    SCHEMA = "sage.NodeArray"
    header: Header
    task_id: str = ""
    prompt: str = ""
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    frame_seq: int = Field(default=0, ge=0)


@register
class Detections(Message):
    """2D detections of one frame (boxes xyxy in pixels), with their lifted 3D nodes."""

    SCHEMA = "sage.Detections"
    header: Header
    task_id: str
    prompt: str
    boxes: Annotated[np.ndarray, ArraySpec("float32", (None, 4))]
    scores: Annotated[np.ndarray, ArraySpec("float32", (None,))]
    labels: list[str]
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    frame_seq: int = Field(ge=0)

    @model_validator(mode="after")
    def _paired(self) -> Detections:
        n = self.boxes.shape[0]
        if self.scores.shape[0] != n or len(self.labels) != n:
            raise ValueError(f"{n} boxes, {self.scores.shape[0]} scores and {len(self.labels)} labels differ")
        return self
