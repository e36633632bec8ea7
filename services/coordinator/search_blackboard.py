"""What the search tree's leaves share during one task: the task itself and the blackboard.

:class:`TaskSpec` is what a search was asked to do; :class:`SearchBlackboard` holds the world model,
the action book and every decision the leaves of :mod:`.search_tree` (built from :mod:`.search_leaves`)
record while the task runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from .approach import Pose2D
from .commands import ActionBook
from .config import CoordinatorConfig
from .nodes import SearchNode
from .world import SearchWorld

Outcome = Literal["running", "found", "found_by_other", "not_found", "timeout", "canceled"]
Phase = Literal["starting", "exploring", "observing", "approaching", "verifying", "done"]
"""The coarse phase reported in ``search/status`` (``sage.SearchStatus``); realignment counts as approaching."""


@dataclass(frozen=True)
class TaskSpec:
    """What one search was asked to do."""

    task_id: str
    prompt: str
    zero_shot_prompt: str | None
    start_s: float
    time_limit_s: float
    soft_threshold: float
    hard_threshold: float

    @property
    def prompts(self) -> tuple[str, ...]:
        """The value map's channels: the target prompt, then the zero-shot prompt if any."""
        return (self.prompt,) if self.zero_shot_prompt is None else (self.prompt, self.zero_shot_prompt)


@dataclass
class SearchBlackboard:
    """Everything the leaves read and write during one task."""

    world: SearchWorld
    actions: ActionBook
    config: CoordinatorConfig
    task: TaskSpec
    now_s: float = 0.0
    phase: Phase = "starting"
    observing: bool = False
    outcome: Outcome = "running"
    reason: str = ""
    found: SearchNode | None = None
    target_track: int | None = None
    explore_target: SearchNode | None = None
    goal: Pose2D | None = None
    goal_node: SearchNode | None = None
    last_observation_xy: tuple[float, float] | None = None
    no_candidates_since_s: float | None = None
    exhausted: bool = False
    rejected_tracks: list[int] = field(default_factory=list)
    claim: SearchNode | None = None
    """The exploration goal being driven to, which a fleet coordinator claims (docs/concepts.md)."""
    found_elsewhere: tuple[float, float, float] | None = None
    """Where another robot confirmed the target (own map frame), when the task ended found_by_other."""

    def robot_pose(self) -> tuple[float, float, float]:
        assert self.world.pose is not None, "leaves run only after WaitForInputs succeeded"
        return self.world.pose

    def target_node(self) -> SearchNode | None:
        track = self.world.detections.tracks.get(self.target_track) if self.target_track is not None else None
        return None if track is None else track.node()
