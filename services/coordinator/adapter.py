"""Zenoh adapter of the coordinator (``sage run coordinator``): the search API and the loop around the core.

Inputs (map, pose, similarities, detection nodes) go straight into the core under one lock; the behavior
tree ticks at ``tick_rate_hz`` with ``now`` = the newest sim-time stamp of the pose stream, so the same
core runs at any sim time scale. Commands are carried out on worker threads: navigation through
``nav/goto``, ``nav/spin`` and ``nav/cancel``, memory queries through ``memory/query``; their answers go
back into the core. The liveliness tokens of scorer, detector and memory switch fusion terms off and on
(DESIGN.md rule 7). The API: ``search/start``, ``search/cancel``, ``search/status`` and ``search/result``
(queryables) and the ``search/status`` stream.
"""

from __future__ import annotations

import logging
import math
import tempfile
import threading
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import ClassVar

from PIL import Image as PilImage
from pydantic import Field

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, RpcError, SageError
from sage.common.schemas import (
    Ack,
    Empty,
    Header,
    Image,
    ImageSet,
    MemoryQuery,
    MemoryReply,
    NavCancel,
    NavGoal,
    NavResult,
    NavSpin,
    NodeArray,
    OccupancyGrid,
    Pose,
    PoseStamped,
    SearchAccepted,
    SearchRequest,
    SearchResult,
    SearchStatus,
    Similarity,
    TaskPrompt,
    TaskRef,
)
from sage.common.service import Service
from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    Command,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.config import CoordinatorConfig
from sage.services.coordinator.core import CoordinatorCore, TaskStatus
from sage.services.coordinator.view import render_views

log = logging.getLogger(__name__)

SOURCES = ("scorer", "detector", "memory")


class CoordinatorServiceConfig(ServiceSettings):
    """The coordinator core's parameters plus the service's rates and request timeouts."""

    coordinator: CoordinatorConfig = Field(default_factory=CoordinatorConfig)
    tick_rate_hz: float = Field(default=5.0, gt=0.0, le=100.0, description="behavior-tree ticks per second")
    status_rate_hz: float = Field(
        default=2.0, gt=0.0, le=100.0, description="search/status publications per second"
    )
    nav_timeout_s: float = Field(
        default=90.0, gt=0.0, description="how long a goto may take before it counts as timeout"
    )
    spin_timeout_s: float = Field(default=30.0, gt=0.0)
    nav_wall_factor: float = Field(
        default=4.0,
        ge=1.0,
        le=100.0,
        description="a nav request waits this many times its sim-time timeout in wall seconds, plus 10 s "
        "(a paced simulator runs slower than real time; the sim itself ends the action on its timeout)",
    )
    memory_timeout_s: float = Field(default=5.0, gt=0.0)


@dataclass
class _Task:
    """What the adapter remembers of a task beyond the core: motion and evidence for the result."""

    request: SearchRequest
    task_id: str
    start_pose: Pose
    path_length_m: float = 0.0
    image: Image | None = None
    target: tuple[float, float, float] | None = None
    result: SearchResult | None = None
    done: threading.Event = field(default_factory=threading.Event)


class CoordinatorService(Service[CoordinatorServiceConfig]):
    name: ClassVar[str] = "coordinator"
    config_model: ClassVar[type[ServiceSettings]] = CoordinatorServiceConfig

    def on_configure(self) -> None:
        self.core = CoordinatorCore(self.config.coordinator)
        self._lock = threading.RLock()
        self._pool = ThreadPoolExecutor(max_workers=4, thread_name_prefix="coordinator-io")
        self._now_s = 0.0
        self._pose: Pose | None = None
        self._tasks: dict[str, _Task] = {}
        self._current: _Task | None = None
        self._memory_busy = False
        t = self.transport
        self._occupancy = t.latest("map/occupancy", OccupancyGrid)
        self._overlay = t.latest("detector/overlay", Image)
        t.subscribe("state/pose", PoseStamped, self._on_pose)
        t.subscribe("scorer/similarity", Similarity, self._on_similarity)
        t.subscribe("detector/nodes", NodeArray, self._on_detections)
        self._pub_prompt = t.publisher("task/prompt", latched=True)
        self._pub_status = t.publisher("search/status")
        t.serve("search/start", SearchRequest, self._start)
        t.serve("search/cancel", TaskRef, self._cancel)
        t.serve("search/status", TaskRef, lambda _: self._status())
        t.serve("search/result", TaskRef, self._result)
        t.serve("search/view", Empty, lambda _: self._views())
        for outcome in (
            "found",
            "not_found",
            "timeout",
            "canceled",
        ):  # start at 0 so increase() sees the first
            self.metrics.count(
                "sage_search_outcomes_total", "Searches ended, by outcome", 0.0, outcome=outcome
            )
        self._presence = t.presence()
        self._presence.add_listener(self._on_presence)
        for source in SOURCES:
            self.core.set_source_alive(source, self._presence.is_alive(source))

    def on_activate(self) -> None:
        self.add_loop("tick", self.config.tick_rate_hz, self._tick)
        self.add_loop("status", self.config.status_rate_hz, lambda: self._pub_status(self._status()))

    def on_deactivate(self) -> None:
        self._presence.close()
        self._pool.shutdown(wait=False, cancel_futures=True)

    def health_detail(self) -> dict[str, object]:
        status = self._status()
        return {
            "task": status.task_id,
            "phase": status.phase,
            "outcome": status.outcome,
            "sources_alive": status.sources_alive,
        }

    # -- inputs ----------------------------------------------------------------------------------------
    def _on_presence(self, service: str, _instance: str, _alive: bool) -> None:
        if service in SOURCES:
            alive = self._presence.is_alive(service)
            with self._lock:
                self.core.set_source_alive(service, alive)
            log.info("source %s is %s", service, "back" if alive else "gone: fusion goes on without it")

    def _on_pose(self, msg: PoseStamped) -> None:
        with self._lock:
            if self._pose is not None and self._current is not None and self._current.result is None:
                a, b = self._pose.position, msg.pose.position
                self._current.path_length_m += math.hypot(b[0] - a[0], b[1] - a[1])
            self._pose = msg.pose
            self._now_s = max(self._now_s, msg.header.stamp_s)
            x, y, _ = msg.pose.position
            self.core.on_pose(x, y, msg.pose.yaw, msg.header.stamp_s)

    def _on_similarity(self, msg: Similarity) -> None:
        x, y, _ = msg.camera_pose.position
        forward = msg.camera_pose.to_matrix()[:3, 2]
        yaw = math.atan2(float(forward[1]), float(forward[0]))
        with self._lock:
            self.core.on_similarity(msg.values, x, y, yaw, msg.header.stamp_s, msg.prompts)

    def _on_detections(self, msg: NodeArray) -> None:
        nodes = [(n.instance_id or n.id, n.position, n.score) for n in msg.nodes]
        with self._lock:
            self.core.on_detections(nodes, msg.header.stamp_s)

    # -- the loop --------------------------------------------------------------------------------------
    def _tick(self) -> None:
        grid = self._occupancy.take()
        with self._lock:
            if grid is not None:
                self.core.on_occupancy(grid.data, grid.resolution_m, grid.origin_xy)
            if self._pose is None or self.core.world.occupancy is None:
                return
            with self.metrics.stage("tick"):
                commands = self.core.tick(self._now_s)
            for command in commands:
                self._execute(command)
            self._finish_if_done()
        self._export_metrics()

    def _execute(self, command: Command) -> None:
        if isinstance(command, GotoCommand):
            goal = NavGoal(
                request_id=command.action_id,
                x=command.x_m,
                y=command.y_m,
                yaw=command.yaw_rad,
                timeout_s=self.config.nav_timeout_s,
            )
            self._pool.submit(self._navigate, command.action_id, "nav/goto", goal, self.config.nav_timeout_s)
        elif isinstance(command, SpinCommand):
            spin = NavSpin(
                request_id=command.action_id,
                angle_rad=command.angle_rad,
                timeout_s=self.config.spin_timeout_s,
            )
            self._pool.submit(self._navigate, command.action_id, "nav/spin", spin, self.config.spin_timeout_s)
        elif isinstance(command, CancelCommand):
            self._pool.submit(self._cancel_nav, command.action_id)
        elif isinstance(command, MemoryQueryCommand):
            if not self._memory_busy:
                self._memory_busy = True
                self._pool.submit(self._query_memory, command.prompt, command.top_k)
        elif isinstance(command, PublishPromptCommand):
            self._pub_prompt(
                TaskPrompt(
                    header=self._header(),
                    task_id=command.task_id,
                    prompt=command.prompt,
                    zero_shot_prompt=command.zero_shot_prompt,
                )
            )
        elif isinstance(command, CaptureCommand) and self._current is not None:
            self._current.image = self._overlay.peek()
            self._current.target = command.target_xyz

    def _navigate(self, action_id: str, key: str, request: NavGoal | NavSpin, timeout_s: float) -> None:
        try:
            wall_timeout_s = timeout_s * self.config.nav_wall_factor + 10.0
            reply = self.transport.call(key, request, NavResult, timeout_s=wall_timeout_s)
            state, reason = reply.state, reply.reason
        except RpcError as exc:
            state = "timeout" if exc.code in (ErrorCode.TIMEOUT, ErrorCode.UNAVAILABLE) else "failed"
            reason = f"navigation request failed: {exc.message}"
        with self._lock:
            self.core.on_action_result(action_id, state, reason)

    def _query_memory(self, prompt: str, top_k: int) -> None:
        try:
            reply = self.transport.call(
                "memory/query",
                MemoryQuery(prompt=prompt, top_k=top_k),
                MemoryReply,
                timeout_s=self.config.memory_timeout_s,
            )
            with self._lock:
                self.core.on_memory_nodes([(n.id, n.position, n.score) for n in reply.nodes], self._now_s)
        except RpcError as exc:
            log.warning("memory query failed: %s", exc)
        finally:
            self._memory_busy = False

    def _cancel_nav(self, action_id: str) -> None:
        try:
            self.transport.call("nav/cancel", NavCancel(request_id=action_id), Ack, timeout_s=5.0)
        except RpcError as exc:
            log.warning("cancel of %s failed: %s", action_id, exc)

    # -- the API ---------------------------------------------------------------------------------------
    def _start(self, request: SearchRequest) -> SearchAccepted:
        with self._lock:
            if self._pose is None or self.core.world.occupancy is None:
                raise SageError(
                    ErrorCode.NOT_READY, "no pose or map yet: is the sim (or robot bridge) running?"
                )
            task_id = uuid.uuid4().hex[:12]
            try:
                self.core.start_task(
                    task_id,
                    request.prompt,
                    request.zero_shot_prompt,
                    request.time_limit_s,
                    request.soft_threshold,
                    request.hard_threshold,
                    now_s=self._now_s,
                )
            except ValueError as exc:
                raise SageError(ErrorCode.BAD_REQUEST, str(exc)) from exc
            self._finish_if_done()
            task = _Task(request=request, task_id=task_id, start_pose=self._pose)
            self._tasks[task_id] = task
            self._current = task
        log.info("search %s started: %r", task_id, request.prompt)
        return SearchAccepted(task_id=task_id)

    def _cancel(self, ref: TaskRef) -> Ack:
        with self._lock:
            current = self._current
            if (
                current is None
                or current.result is not None
                or (ref.task_id and ref.task_id != current.task_id)
            ):
                raise SageError(ErrorCode.NOT_FOUND, f"no running search {ref.task_id!r}")
            self.core.cancel_task(self._now_s)
            commands = self.core.tick(self._now_s)
            for command in commands:
                self._execute(command)
            self._finish_if_done()
        return Ack(message=f"search {current.task_id} canceled")

    def _result(self, ref: TaskRef) -> SearchResult:
        with self._lock:
            task = self._tasks.get(ref.task_id) if ref.task_id else self._current
            if task is None:
                raise SageError(ErrorCode.NOT_FOUND, f"no search {ref.task_id!r}")
            if task.result is None:
                raise SageError(ErrorCode.NOT_READY, f"search {task.task_id} is still running")
            return task.result

    def _views(self) -> ImageSet:
        """The coordinator's maps and nodes as PNGs (what ``sage view`` writes)."""
        with self._lock:
            snapshot = self.core.snapshot()
        if snapshot.geometry is None:
            raise SageError(ErrorCode.NOT_READY, "no map yet: nothing to draw")
        with tempfile.TemporaryDirectory() as tmp, self.metrics.stage("view"):
            paths = render_views(snapshot, tmp)
            images = {}
            for path in paths:
                with PilImage.open(path) as picture:
                    width, height = picture.size
                images[path.stem] = Image(
                    header=self._header(), encoding="png", width=width, height=height, data=path.read_bytes()
                )
        return ImageSet(images=images)

    def _finish_if_done(self) -> None:
        task = self._current
        status = self.core.status()
        if task is None or task.result is not None or status.task_id != task.task_id or not status.done:
            return
        outcome = (
            status.outcome if status.outcome in ("found", "not_found", "timeout", "canceled") else "not_found"
        )
        task.result = SearchResult(
            task_id=task.task_id,
            prompt=task.request.prompt,
            outcome=outcome,
            reason=status.reason,
            start_pose=task.start_pose,
            final_pose=self._pose or task.start_pose,
            target_position=status.found_position or task.target,
            path_length_m=task.path_length_m,
            elapsed_s=status.elapsed_s,
            image=task.image,
        )
        task.done.set()
        self.metrics.count("sage_search_outcomes_total", "Searches ended, by outcome", outcome=outcome)
        log.info("search %s ended: %s (%s)", task.task_id, outcome, status.reason)

    def _status(self) -> SearchStatus:
        with self._lock:
            s: TaskStatus = self.core.status()
            task = self._current
        phase = "idle" if s.phase == "idle" else s.phase
        return SearchStatus(
            header=self._header(),
            task_id=s.task_id or "",
            prompt=s.prompt or "",
            phase=phase,
            outcome="running" if s.outcome == "idle" else s.outcome,
            goal=s.goal,
            best_detection=_unit(s.best_detection_score),
            best_frontier=_unit(s.best_frontier_score),
            best_memory=_unit(s.best_memory_score),
            elapsed_s=max(0.0, s.elapsed_s),
            sources_alive=s.sources_alive,
            message=s.activity if task is None or task.result is None else s.reason,
        )

    def _export_metrics(self) -> None:
        s = self.core.status()
        m = self.metrics
        m.set_gauge("sage_search_active", "1 while a search runs", float(s.outcome == "running"))
        m.set_gauge(
            "sage_search_elapsed_seconds", "Sim time since the current search started", max(0.0, s.elapsed_s)
        )
        for name in ("starting", "exploring", "observing", "approaching", "verifying", "done", "idle"):
            m.set_gauge(
                "sage_search_phase_info", "1 for the current search phase", float(s.phase == name), phase=name
            )

    def _header(self) -> Header:
        return Header(robot_id=self.config.robot_id, stamp_s=self._now_s)


def _unit(value: float | None) -> float:
    return 0.0 if value is None or not math.isfinite(value) else min(1.0, max(0.0, value))
