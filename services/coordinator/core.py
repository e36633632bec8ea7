"""The coordinator core: a state machine driven with plain data (DESIGN.md section 2, "coordinator").

The adapter (Zenoh) and the synchronous runner feed it typed observations (:mod:`.observations`)
through ``on_*`` methods and call :meth:`CoordinatorCore.tick` at their own rate; every call that depends
on time takes the time as an argument (sim time in the runner, the robot's clock on a robot). ``tick``
returns the commands to carry out (navigation requests, memory queries, the prompt to publish and image
captures), which both run modes hand to :func:`.ports.dispatch`. Nothing here does I/O or reads a clock,
so the same inputs always give the same commands. The task's bookkeeping (start and final pose, path
length from the motion that navigation reports) is kept here too, in :class:`TaskRecord`, so that both
modes measure a query the same way.

Multi-object search is a sequence of tasks: each ``start_task`` resets the per-task maps (exploration,
value and relevance maps, recorded poses, frontiers, detections) while the memory, which lives in its
own service, persists.

In a fleet (``fleet.enabled``, :mod:`.fleet`) the core also leaves the places other robots claimed
(``core.fleet.table``, fed by the adapter) out of its candidates, says what claim to send after each tick
(:meth:`CoordinatorCore.fleet_claim`) and ends a search that another robot found
(:meth:`CoordinatorCore.on_fleet_found`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sage.common.geometry.grid import GridGeometry

from .behavior_tree import Node, Status, render, running_leaf
from .commands import ACTION_STATES, ActionBook, ActionState, CaptureCommand, Command, MemoryQueryCommand
from .config import CoordinatorConfig
from .fleet import FleetState, FoundAnnouncement, OutgoingClaim, same_query
from .nodes import SearchNode
from .observations import DetectionObservation, SimilarityObservation
from .search_blackboard import Outcome, Phase, SearchBlackboard, TaskSpec
from .search_tree import build_search_tree
from .world import SOURCES, SearchWorld

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TaskStatus:
    """Progress of the current (or last) task, for ``search/status``.

    ``phase`` uses the vocabulary of ``sage.SearchStatus``; ``activity`` names the behavior-tree leaf that
    is running (e.g. "realign to object"). Best scores are those of the fused candidate nodes (eqs. 31,
    32) and of the unsuppressed fused detections (eq. 34).
    """

    task_id: str | None
    prompt: str | None
    outcome: Outcome | Literal["idle"]
    phase: Phase | Literal["idle"]
    activity: str
    reason: str
    elapsed_s: float
    time_limit_s: float | None
    goal: tuple[float, float, float] | None
    goal_source: str | None
    best_frontier_score: float | None
    best_memory_score: float | None
    best_detection_score: float | None
    sources_alive: dict[str, bool]
    found_position: tuple[float, float, float] | None
    n_frontiers: int
    n_memory_nodes: int
    n_detection_tracks: int
    n_rejected_detections: int

    @property
    def done(self) -> bool:
        """The task has ended (found, not found, timeout or canceled)."""
        return self.outcome not in ("running", "idle")


Pose2D = tuple[float, float, float]


@dataclass(frozen=True)
class TaskRecord:
    """How a task went, as both run modes report it (``search/result``, the evaluation's query record).

    ``path_length_m`` is the motion the navigation reported for the task's actions (``NavResult``),
    cancelled ones included; ``settled`` is False while an action of the task has not reported yet (a
    cancelled goto's reply may still be on its way), so a caller can wait for the last metres.
    """

    task_id: str
    prompt: str
    outcome: Outcome
    reason: str
    start_pose: Pose2D | None
    final_pose: Pose2D | None
    path_length_m: float
    elapsed_s: float
    found_position: tuple[float, float, float] | None
    capture: CaptureCommand | None
    settled: bool


@dataclass(frozen=True)
class PublishedMap:
    """The target prompt's value map and the confidence map of the running search (``search/map``)."""

    task_id: str
    prompt: str
    geometry: GridGeometry
    value: np.ndarray
    confidence: np.ndarray


@dataclass(frozen=True)
class CoordinatorSnapshot:
    """Copies of the current maps and node sets, for visualisation (``view.render_views``)."""

    geometry: GridGeometry | None
    occupancy: np.ndarray | None
    exploration_map: np.ndarray | None
    value_maps: np.ndarray | None
    prompts: tuple[str, ...]
    confidence: np.ndarray | None
    relevance_maps: dict[str, np.ndarray]
    frontier_nodes: list[SearchNode]
    memory_nodes: list[SearchNode]
    candidates: list[SearchNode]
    detection_nodes: list[SearchNode]
    trajectory: np.ndarray
    robot_pose: tuple[float, float, float] | None
    goal: tuple[float, float, float] | None


def _finite(*values: float) -> None:
    for v in values:
        if not math.isfinite(float(v)):
            raise ValueError(f"expected finite numbers, got {values}")


class CoordinatorCore:
    """Exploration, fusion and the behavior tree of one robot's search (see module docstring)."""

    def __init__(self, config: CoordinatorConfig | None = None, robot_id: str = "robot0") -> None:
        self.config = config or CoordinatorConfig()
        self.world = SearchWorld(self.config)
        self.fleet = FleetState(robot_id, self.config.fleet)
        self._announcement: FoundAnnouncement | None = None
        self.actions = ActionBook()
        self._bb: SearchBlackboard | None = None
        self._tree: Node[SearchBlackboard] | None = None
        self._last_query_s: float | None = None
        self._last_tick_s: float | None = None
        self._start_pose: Pose2D | None = None
        self._capture: CaptureCommand | None = None

    # ----------------------------------------------------------------------------------------- tasks

    def start_task(
        self,
        task_id: str,
        prompt: str,
        zero_shot_prompt: str | None = None,
        time_limit_s: float | None = None,
        soft_threshold: float | None = None,
        hard_threshold: float | None = None,
        now_s: float = 0.0,
    ) -> None:
        """Begin a search; a task still running is canceled first. Resets all per-task maps."""
        if not task_id or not prompt or not prompt.strip():
            raise ValueError(f"task_id and prompt must be non-empty, got {task_id!r}, {prompt!r}")
        if zero_shot_prompt is not None and not zero_shot_prompt.strip():
            raise ValueError("zero_shot_prompt must be None or a non-empty string")
        d = self.config.detection
        soft = d.soft_threshold if soft_threshold is None else float(soft_threshold)
        hard = d.hard_threshold if hard_threshold is None else float(hard_threshold)
        limit = self.config.behavior.default_time_limit_s if time_limit_s is None else float(time_limit_s)
        _finite(soft, hard, limit, now_s)
        if not (0.0 <= soft <= hard <= 1.0):
            raise ValueError(f"thresholds must satisfy 0 <= soft <= hard <= 1, got soft {soft}, hard {hard}")
        if limit <= 0.0:
            raise ValueError(f"time_limit_s must be positive, got {limit}")
        if self.running:
            self.cancel_task(now_s, f"superseded by task {task_id}")
        spec = TaskSpec(task_id, prompt.strip(), zero_shot_prompt, float(now_s), limit, soft, hard)
        self.world.reset_task(len(spec.prompts))
        self.actions.start_task(task_id)
        self._start_pose, self._capture = self.world.pose, None
        self._bb = SearchBlackboard(self.world, self.actions, self.config, spec, now_s=float(now_s))
        self._tree = build_search_tree()
        self._last_query_s = None
        log.info(
            "task %s started: %r (zero-shot %r), limit %.0f s", task_id, spec.prompt, zero_shot_prompt, limit
        )

    def cancel_task(self, now_s: float, reason: str = "canceled by request") -> None:
        """Stop the running task: its navigation is cancelled at the next tick."""
        if not self.running or self._bb is None or self._tree is None:
            return
        self._tree.halt(self._bb)
        self._finish("canceled", reason, now_s)

    @property
    def running(self) -> bool:
        """A task is running (inputs are used, the tree ticks)."""
        return self._bb is not None and self._bb.outcome == "running"

    def _finish(self, outcome: Outcome, reason: str, now_s: float) -> None:
        assert self._bb is not None
        self._bb.outcome, self._bb.reason = outcome, reason
        self._bb.phase = "done"
        self._bb.claim = None
        self._bb.observing = False
        self._bb.now_s = now_s
        self.actions.cancel_all()
        log.info("task %s ended: %s (%s)", self._bb.task.task_id, outcome, reason)

    # ----------------------------------------------------------------------------------------- inputs

    def on_occupancy(self, grid: np.ndarray, resolution_m: float, origin_xy: Sequence[float]) -> None:
        """A new SLAM grid (int8: -1 unknown, 0 free, 100 occupied)."""
        _finite(resolution_m, *origin_xy)
        self.world.set_occupancy(grid, resolution_m, origin_xy)

    def on_pose(self, x_m: float, y_m: float, yaw_rad: float, now_s: float) -> None:
        """The base pose in the map frame; recorded for the exploration map while a task runs."""
        _finite(x_m, y_m, yaw_rad, now_s)
        self.world.set_pose(x_m, y_m, yaw_rad, record=self.running)
        if self._start_pose is None and self._bb is not None:
            self._start_pose = self.world.pose

    def on_similarity(self, sample: SimilarityObservation) -> bool:
        """One cosine similarity per prompt for a frame taken at the sample's camera pose (algorithm 4).

        Returns False (and ignores the sample) when no task runs, the frame predates the task, or the
        sample was scored against other prompts than the task's.
        """
        if not self.running or self._bb is None or sample.stamp_s < self._bb.task.start_s:
            return False
        if sample.prompts is not None and sample.prompts != self._bb.task.prompts:
            log.debug(
                "similarity for prompts %r ignored (task has %r)", sample.prompts, self._bb.task.prompts
            )
            return False
        if sample.values.size != len(self._bb.task.prompts):
            raise ValueError(
                f"expected {len(self._bb.task.prompts)} similarity values for prompts {self._bb.task.prompts}, "
                f"got {sample.values.size}"
            )
        x, y, yaw = sample.camera_xy_yaw
        return self.world.add_similarity(sample.values, x, y, yaw, self._bb.observing)

    def on_detections(self, observations: Sequence[DetectionObservation], stamp_s: float) -> bool:
        """Detector nodes of one frame; fused on arrival (eqs. 33-38)."""
        _finite(stamp_s)
        if not self.running or self._bb is None or stamp_s < self._bb.task.start_s:
            return False
        self.world.add_detections(observations, stamp_s, self._bb.task.soft_threshold)
        return True

    def on_memory_nodes(self, nodes: Sequence[SearchNode], stamp_s: float) -> bool:
        """The memory's answer to the last query (memory nodes); replaces the previous answer."""
        _finite(stamp_s)
        if any(n.source != "memory" for n in nodes):
            raise ValueError("memory nodes must have source 'memory'")
        if not self.running or self._bb is None or stamp_s < self._bb.task.start_s:
            return False
        self.world.set_memory_nodes(list(nodes))
        return True

    def on_action_result(
        self, action_id: str, state: ActionState, reason: str = "", path_length_m: float = 0.0
    ) -> bool:
        """Outcome of a goto or spin and the path it drove; False for ids the core does not wait for.

        The path of an action of the current task counts towards the task's path length whether or not
        the core still waits for it (a cancelled goto moved the base too).
        """
        if state not in ACTION_STATES:
            raise ValueError(f"action state must be one of {ACTION_STATES}, got {state!r}")
        _finite(path_length_m)
        if path_length_m < 0.0:
            raise ValueError(f"path_length_m must not be negative, got {path_length_m}")
        return self.actions.receive(action_id, state, reason, float(path_length_m))

    def set_source_alive(self, source: str, alive: bool) -> None:
        """Liveliness of the scorer, detector or memory; fusion goes on without a missing source."""
        if source not in SOURCES:
            raise ValueError(f"source must be one of {SOURCES}, got {source!r}")
        if self.world.alive[source] != bool(alive):
            log.info("source %s is now %s", source, "alive" if alive else "gone")
            if source == "memory" and alive:
                self._last_query_s = None
        self.world.alive[source] = bool(alive)

    # ----------------------------------------------------------------------------------------- tick

    def tick(self, now_s: float) -> list[Command]:
        """Update the maps and nodes, tick the behavior tree, and return the commands to carry out."""
        _finite(now_s)
        if self._last_tick_s is not None and now_s < self._last_tick_s:
            log.warning("time went backwards (%.3f s after %.3f s)", now_s, self._last_tick_s)
        self._last_tick_s = now_s
        if self.running and self._bb is not None and self._tree is not None:
            if self.fleet.enabled:
                self.world.claimed_xy = self.fleet.excluded_xy(now_s)
            self.world.update(now_s)
            self._query_memory(now_s)
            self._bb.now_s = now_s
            status = self._tree.tick(self._bb)
            if status is not Status.RUNNING:
                if status is Status.SUCCESS:
                    self._finish("found", self._bb.reason, now_s)
                    self._announce_found()
                else:
                    outcome = self._bb.outcome if self._bb.outcome != "running" else "not_found"
                    self._finish(outcome, self._bb.reason or "search tree failed", now_s)
        commands = self.actions.take()
        for command in commands:
            if isinstance(command, CaptureCommand):
                self._capture = command
        return commands

    def record(self) -> TaskRecord | None:
        """The current or last task's record (None before the first task); final once ``settled``."""
        bb = self._bb
        if bb is None:
            return None
        return TaskRecord(
            task_id=bb.task.task_id,
            prompt=bb.task.prompt,
            outcome=bb.outcome,
            reason=bb.reason,
            start_pose=self._start_pose,
            final_pose=self.world.pose,
            path_length_m=self.actions.path_length_m,
            elapsed_s=bb.now_s - bb.task.start_s,
            found_position=bb.found.position if bb.found is not None else bb.found_elsewhere,
            capture=self._capture,
            settled=self.actions.settled,
        )

    # ----------------------------------------------------------------------------------------- fleet

    def on_fleet_found(
        self, robot_id: str, prompt: str, position: tuple[float, float, float], now_s: float
    ) -> bool:
        """Another robot confirmed ``prompt``'s target at ``position`` (common frame).

        A running search for the same prompt (:func:`.fleet.same_query`) ends at once as
        ``found_by_other``, "found by robot k"; its navigation is cancelled. Returns whether it ended one.
        """
        _finite(now_s, *position)
        bb = self._bb
        if not (self.fleet.enabled and self.running and bb is not None and self._tree is not None):
            return False
        if robot_id == self.fleet.table.robot_id or not same_query(prompt, bb.task.prompt):
            return False
        self._tree.halt(bb)
        bb.found_elsewhere = self.fleet.alignment.to_robot(position)
        self._finish("found_by_other", f"found by robot {robot_id}", now_s)
        return True

    def fleet_claim(self, now_s: float) -> OutgoingClaim | None:
        """The claim to send now (new, renewed or released; common frame), None when nothing is due.

        Called after each tick and before its commands are carried out, so a new goal is claimed before
        the robot drives there. Always None outside fleet mode.
        """
        bb = self._bb
        if not self.fleet.enabled or bb is None:
            return None
        node = bb.claim if self.running else None
        goal = None if node is None else node.position
        source = "frontier" if node is None else node.source
        return self.fleet.outgoing(bb.task.task_id, bb.task.prompt, goal, source, now_s)

    def take_found(self) -> FoundAnnouncement | None:
        """The target this robot just confirmed, once, for the fleet (None outside fleet mode)."""
        announcement, self._announcement = self._announcement, None
        return announcement

    def _announce_found(self) -> None:
        bb = self._bb
        if self.fleet.enabled and bb is not None and bb.found is not None:
            position = self.fleet.alignment.to_common(bb.found.position)
            self._announcement = FoundAnnouncement(bb.task.task_id, bb.task.prompt, position)

    def _query_memory(self, now_s: float) -> None:
        assert self._bb is not None
        if not self.world.alive["memory"]:
            return
        period = self.config.behavior.memory_query_period_s
        if self._last_query_s is None or now_s - self._last_query_s >= period - 1e-9:
            self.actions.emit(MemoryQueryCommand(self._bb.task.prompt, self.config.behavior.top_k))
            self._last_query_s = now_s

    # ----------------------------------------------------------------------------------------- outputs

    def status(self) -> TaskStatus:
        """Outcome, phase, goal, best scores and liveness; outcome "idle" before the first task."""
        bb = self._bb
        world = self.world
        detections = [n.score for n in world.detection_nodes]
        running = self.running
        goal = None
        if bb is not None and bb.goal is not None and running:
            goal = (bb.goal.x_m, bb.goal.y_m, bb.goal.yaw_rad)
        return TaskStatus(
            task_id=None if bb is None else bb.task.task_id,
            prompt=None if bb is None else bb.task.prompt,
            outcome="idle" if bb is None else bb.outcome,
            phase="idle" if bb is None else bb.phase,
            activity=self._activity(),
            reason="" if bb is None else bb.reason,
            elapsed_s=0.0 if bb is None else bb.now_s - bb.task.start_s,
            time_limit_s=None if bb is None else bb.task.time_limit_s,
            goal=goal,
            goal_source=bb.goal_node.source if goal is not None and bb is not None and bb.goal_node else None,
            best_frontier_score=max(
                (n.score for n in world.candidates if n.source == "frontier"), default=None
            ),
            best_memory_score=max((n.score for n in world.candidates if n.source == "memory"), default=None),
            best_detection_score=max(detections) if detections else None,
            sources_alive=dict(world.alive),
            found_position=None if bb is None else bb.found.position if bb.found else bb.found_elsewhere,
            n_frontiers=len(world.frontier_nodes),
            n_memory_nodes=len(world.memory_nodes),
            n_detection_tracks=len(world.detections.tracks),
            n_rejected_detections=0 if bb is None else len(bb.rejected_tracks),
        )

    def _activity(self) -> str:
        leaf = None if self._tree is None else running_leaf(self._tree)
        return "" if leaf is None else leaf.name

    def published_map(self) -> PublishedMap | None:
        """The running search's target value map and confidence, for viewers; None without a search or grid.

        Lighter than :meth:`snapshot` (one channel, no exploration or relevance grids), so the adapter can
        publish it every second while a search runs.
        """
        world, bb = self.world, self._bb
        if bb is None or bb.outcome != "running" or world.geometry is None:
            return None
        return PublishedMap(
            task_id=bb.task.task_id,
            prompt=bb.task.prompt,
            geometry=world.geometry,
            value=world.value_map.values(0),
            confidence=world.value_map.confidence(),
        )

    def published_nodes(self) -> list[SearchNode]:
        """What the search weighs now: its ranked frontier and memory candidates, then its detection tracks."""
        return [*self.world.candidates, *self.world.detection_nodes]

    def snapshot(self) -> CoordinatorSnapshot:
        """Copies of the maps and node sets for pictures (``view.render_views``); not for the tick loop."""
        world = self.world
        prompts = self._bb.task.prompts if self._bb is not None else ()
        have_grid = world.geometry is not None and world.occupancy is not None
        value_maps = (
            np.stack([world.value_map.values(k) for k in range(world.value_map.n_channels)])
            if have_grid
            else None
        )
        status = self.status()
        return CoordinatorSnapshot(
            geometry=world.geometry,
            occupancy=None if world.occupancy is None else world.occupancy.copy(),
            exploration_map=world.exploration_grid(),
            value_maps=value_maps,
            prompts=prompts,
            confidence=world.value_map.confidence() if have_grid else None,
            relevance_maps={name: rmap.values() for name, rmap in world.relevance.items()}
            if have_grid
            else {},
            frontier_nodes=list(world.frontier_nodes),
            memory_nodes=list(world.memory_view),
            candidates=list(world.candidates),
            detection_nodes=list(world.detection_nodes),
            trajectory=np.array(world.exploration.poses, dtype=np.float64).reshape(-1, 3),
            robot_pose=world.pose,
            goal=status.goal,
        )

    def tree_text(self) -> str:
        """The behavior tree with each node's last status (empty before the first task)."""
        return "" if self._tree is None else render(self._tree)
