"""The search API (thesis section 3.6): start, cancel, follow and read a search, and its pictures.

``Image`` is here because a search result carries its capture; the detector's overlays and the
``sage view`` picture set are the same message.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from sage.common.arrays import ArraySpec
from sage.common.schemas.base import MAX_PROMPT_CHARS, Header, Message, Pose, Prompt, Vec3, register


@register
class Image(Message):
    """An encoded picture (JPEG or PNG): detector overlays, search captures."""

    SCHEMA = "sage.Image"
    header: Header
    encoding: Literal["jpeg", "png"]
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    data: bytes = Field(max_length=32 * 1024 * 1024)


@register
class ImageSet(Message):
    """Named pictures (``sage view``: value map, exploration map, nodes, trajectory)."""

    SCHEMA = "sage.ImageSet"
    images: dict[str, Image] = Field(default_factory=dict, max_length=64)


@register
class SearchRequest(Message):
    """Start a search (thesis section 3.6: prompt, optional zero-shot prompt, time limit, thresholds)."""

    SCHEMA = "sage.SearchRequest"
    prompt: Prompt
    zero_shot_prompt: Prompt | None = None
    time_limit_s: float = Field(default=300.0, gt=0.0, le=24 * 3600.0)
    soft_threshold: float = Field(default=0.6, ge=0.0, le=1.0)
    hard_threshold: float = Field(default=0.8, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> SearchRequest:
        if self.hard_threshold < self.soft_threshold:
            raise ValueError(
                f"hard_threshold {self.hard_threshold} is below soft_threshold {self.soft_threshold}"
            )
        return self


@register
class SearchAccepted(Message):
    SCHEMA = "sage.SearchAccepted"
    task_id: str


@register
class TaskRef(Message):
    """Names a task (cancel, status and result requests)."""

    SCHEMA = "sage.TaskRef"
    task_id: str = Field(default="", max_length=64)


SearchPhase = Literal["idle", "starting", "exploring", "observing", "approaching", "verifying", "done"]


SearchOutcome = Literal["running", "found", "found_by_other", "not_found", "timeout", "canceled"]
"""``found_by_other``: another robot of the fleet confirmed the target first (docs/concepts.md,
"Coordinated search"); the reason names it ("found by robot k")."""


@register
class SearchStatus(Message):
    """Progress of a search, streamed while it runs."""

    SCHEMA = "sage.SearchStatus"
    header: Header
    task_id: str
    prompt: str
    phase: SearchPhase
    outcome: SearchOutcome = "running"
    goal: Vec3 | None = None
    best_detection: float = Field(default=0.0, ge=0.0, le=1.0)
    best_frontier: float = Field(default=0.0, ge=0.0, le=1.0)
    best_memory: float = Field(default=0.0, ge=0.0, le=1.0)
    elapsed_s: float = Field(default=0.0, ge=0.0)
    sources_alive: dict[str, bool] = Field(default_factory=dict)
    message: str = ""


@register
class SearchResult(Message):
    """How a search ended, where the robot stopped, how far it drove, and what it saw."""

    SCHEMA = "sage.SearchResult"
    task_id: str
    prompt: str
    outcome: SearchOutcome
    reason: str = ""
    start_pose: Pose
    final_pose: Pose
    target_position: Vec3 | None = None
    path_length_m: float = Field(ge=0.0)
    elapsed_s: float = Field(ge=0.0)
    image: Image | None = None


@register
class SearchMap(Message):
    """The running search's value map and its confidence, for viewers (the ROS 2 bridge, dashboards).

    ``value`` is the target prompt's channel (thesis eq. 14's map, the one frontiers are scored on),
    ``confidence`` how sure the map is of each cell; both float32 in [0, 1] on the coordinator's grid,
    indexed [row=iy, col=ix] from ``origin_xy`` like ``sage.OccupancyGrid``. Published at the
    coordinator's ``maps_rate_hz`` while a search runs.
    """

    SCHEMA = "sage.SearchMap"
    header: Header
    task_id: str = Field(max_length=64)
    prompt: str = Field(max_length=MAX_PROMPT_CHARS)
    resolution_m: float = Field(gt=0.0, le=10.0)
    origin_xy: tuple[float, float]
    value: Annotated[np.ndarray, ArraySpec("float32", (None, None))]
    confidence: Annotated[np.ndarray, ArraySpec("float32", (None, None))]

    @model_validator(mode="after")
    def _consistent(self) -> SearchMap:
        if self.value.shape != self.confidence.shape:
            raise ValueError(f"value is {self.value.shape} but confidence is {self.confidence.shape}")
        for name, array in (("value", self.value), ("confidence", self.confidence)):
            if array.size and (array.min() < 0.0 or array.max() > 1.0):
                raise ValueError(f"{name} must lie in [0, 1], got [{array.min()}, {array.max()}]")
        return self
