"""Zenoh adapter of the coordinator (``sage run coordinator``): the search API and the loop around the core.

Inputs (map, pose, similarities, detection nodes) are converted once into the core's observations
(:mod:`.observations`) and go into the core under one lock; the behavior tree ticks at
``coordinator.tick_rate_hz`` with ``now`` = the newest sim-time stamp of the pose stream, so the same core
runs at any sim time scale. This class is the Zenoh implementation of :class:`.ports.WorldPort`: the
commands of each tick go through :func:`.ports.dispatch` and are carried out on worker threads
(navigation through ``nav/goto``, ``nav/spin`` and ``nav/cancel``, memory queries through
``memory/query``); their answers go back into the core. The liveliness tokens of scorer, detector and
memory switch fusion terms off and on (DESIGN.md rule 7). The API: ``search/start``, ``search/cancel``,
``search/status``, ``search/result`` and ``search/view`` (queryables) and the ``search/status`` stream. A
search's result is the core's :class:`.core.TaskRecord` (:mod:`.results`), written once every cancelled
action has reported the path it drove (or ``result_settle_s`` later).
"""

from __future__ import annotations

import logging
import math
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, RpcError, SageError
from sage.common.ports import Client
from sage.common.schemas import (
    Ack,
    Empty,
    GraphNode,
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
    PoseStamped,
    SearchAccepted,
    SearchMap,
    SearchRequest,
    SearchResult,
    SearchStatus,
    Similarity,
    TaskPrompt,
    TaskRef,
)
from sage.common.schemas.base import MAX_NODES
from sage.common.service import Service
from sage.common.stamps import StampClock, check_not_ahead
from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.config import CoordinatorServiceConfig
from sage.services.coordinator.core import CoordinatorCore, Pose2D, TaskStatus
from sage.services.coordinator.fleet_link import FleetLink
from sage.services.coordinator.nodes import SearchNode
from sage.services.coordinator.observations import (
    detections_from_wire,
    memory_nodes_from_wire,
    similarity_from_wire,
)
from sage.services.coordinator.ports import dispatch
from sage.services.coordinator.results import WIRE_OUTCOMES, search_result
from sage.services.coordinator.view import views_message

log = logging.getLogger(__name__)

SOURCES = ("scorer", "detector", "memory")


@dataclass
class _Task:
    """What the adapter keeps of a search beyond the core's record: the overlay image and the reply."""

    task_id: str
    image: Image | None = None
    done_at: float | None = None
    """Wall time (monotonic) when the core ended the task; the result waits ``result_settle_s`` at most."""
    result: SearchResult | None = None
    done: threading.Event = field(default_factory=threading.Event)


class CoordinatorService(Service[CoordinatorServiceConfig]):
    name: ClassVar[str] = "coordinator"
    config_model: ClassVar[type[ServiceSettings]] = CoordinatorServiceConfig

    def on_configure(self) -> None:
        self.core = CoordinatorCore(self.config.coordinator, self.config.robot_id)
        self._lock = threading.RLock()
        self._pool = ThreadPoolExecutor(max_workers=4, thread_name_prefix="coordinator-io")
        self._now_s = 0.0
        self._clock = StampClock(self.config.stamps)
        self._pose: Pose2D | None = None
        self._tasks: dict[str, _Task] = {}
        self._current: _Task | None = None
        self._memory_busy = False
        ports = self.ports
        self._occupancy = ports.latest("occupancy", OccupancyGrid)
        self._overlay = ports.latest("overlay", Image)
        ports.subscribe("pose", self._on_pose)
        ports.subscribe("similarity", self._on_similarity)
        ports.subscribe("detections", self._on_detections)
        self._pub_prompt = ports.publisher("prompt")
        self._pub_status = ports.publisher("status")
        self._pub_map = ports.publisher("map")
        self._pub_nodes = ports.publisher("nodes")
        ports.serve("start", self._start)
        ports.serve("cancel", self._cancel)
        ports.serve("status", self._status_request)
        ports.serve("result", self._result)
        ports.serve("view", self._views)
        self._nav_goto = ports.client("nav_goto", NavGoal, NavResult)
        self._nav_spin = ports.client("nav_spin", NavSpin, NavResult)
        self._nav_cancel = ports.client("nav_cancel", NavCancel, Ack)
        self._memory_query = ports.client("memory_query", MemoryQuery, MemoryReply)
        for outcome in WIRE_OUTCOMES:  # start at 0 so increase() sees the first
            self.metrics.count(
                "sage_search_outcomes_total", "Searches ended, by outcome", 0.0, outcome=outcome
            )
        self._presence = self.transport.presence()
        self._presence.add_listener(self._on_presence)
        for source in SOURCES:
            self.core.set_source_alive(source, self._presence.is_alive(source))
        self._fleet: FleetLink | None = None
        if self.config.coordinator.fleet.enabled:  # coordinated search (docs/concepts.md)
            session = self.transport.session
            self._fleet = FleetLink(self.core, ports, session, self._lock, self._header, lambda: self._now_s)

    def on_activate(self) -> None:
        self.add_loop("tick", self.config.coordinator.tick_rate_hz, self._tick)
        self.add_loop("status", self.config.status_rate_hz, lambda: self._pub_status(self._status()))
        if self.config.maps_rate_hz > 0:
            self.add_loop("maps", self.config.maps_rate_hz, self._publish_maps)

    def on_deactivate(self) -> None:
        self._presence.close()
        if self._fleet is not None:
            self._fleet.close()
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
        x, y, _ = msg.pose.position
        with self._lock:  # a stamp too far ahead is refused with the pose (counted by the transport)
            self._now_s = self._clock.advance(msg.header.stamp_s, time.monotonic(), "pose stamp")
            self._pose = (x, y, msg.pose.yaw)
            self.core.on_pose(x, y, msg.pose.yaw, msg.header.stamp_s)

    def _on_similarity(self, msg: Similarity) -> None:
        sample = similarity_from_wire(msg)
        with self._lock:
            self.core.on_similarity(sample)

    def _on_detections(self, msg: NodeArray) -> None:
        observations = detections_from_wire(msg)
        with self._lock:
            if self._pose is not None:  # the clock runs once poses come
                check_not_ahead(
                    msg.header.stamp_s, self._now_s, self.config.stamps.max_skew_s, "detection stamp"
                )
            self.core.on_detections(observations, msg.header.stamp_s)

    # -- the loop --------------------------------------------------------------------------------------
    def _tick(self) -> None:
        grid = self._occupancy.take()
        with self._lock:
            if grid is not None:
                self.core.on_occupancy(grid.data, grid.resolution_m, grid.origin_xy)
            if self._pose is not None and self.core.world.occupancy is not None:
                with self.metrics.stage("tick"):
                    commands = self.core.tick(self._now_s)
                if self._fleet is not None:
                    self._fleet.after_tick()
                dispatch(commands, self)
            self._finish_if_done()
        self._export_metrics()

    # -- the world port (sage.services.coordinator.ports.WorldPort) ------------------------------------
    def goto(self, command: GotoCommand) -> None:
        timeout_s = command.nav_timeout_s
        goal = NavGoal(
            request_id=command.action_id,
            x=command.x_m,
            y=command.y_m,
            yaw=command.yaw_rad,
            timeout_s=timeout_s,
        )
        self._pool.submit(self._navigate, command.action_id, self._nav_goto, goal, timeout_s)

    def spin(self, command: SpinCommand) -> None:
        timeout_s = command.nav_timeout_s
        spin = NavSpin(request_id=command.action_id, angle_rad=command.angle_rad, timeout_s=timeout_s)
        self._pool.submit(self._navigate, command.action_id, self._nav_spin, spin, timeout_s)

    def cancel(self, command: CancelCommand) -> None:
        """Ask the navigation to stop; the cancelled request's own reply reports how far it drove."""
        self._pool.submit(self._cancel_nav, command.action_id)

    def query_memory(self, command: MemoryQueryCommand) -> None:
        if not self._memory_busy:
            self._memory_busy = True
            self._pool.submit(self._query_memory, command.prompt, command.top_k)

    def publish_prompt(self, command: PublishPromptCommand) -> None:
        self._pub_prompt(
            TaskPrompt(
                header=self._header(),
                task_id=command.task_id,
                prompt=command.prompt,
                zero_shot_prompt=command.zero_shot_prompt,
            )
        )

    def capture(self, command: CaptureCommand) -> None:
        if self._current is not None and self._current.task_id == command.task_id:
            self._current.image = self._overlay.peek()

    # -- requests on worker threads --------------------------------------------------------------------
    def _navigate(
        self, action_id: str, nav: Client[Any, NavResult], request: NavGoal | NavSpin, timeout_s: float
    ) -> None:
        path_length_m = 0.0
        try:
            wall_timeout_s = timeout_s * self.config.nav_wall_factor + 10.0
            reply = nav(request, timeout_s=wall_timeout_s)
            state, reason, path_length_m = reply.state, reply.reason, reply.path_length_m
        except RpcError as exc:
            state = "timeout" if exc.code in (ErrorCode.TIMEOUT, ErrorCode.UNAVAILABLE) else "failed"
            reason = f"navigation request failed: {exc.message}"
        with self._lock:
            self.core.on_action_result(action_id, state, reason, path_length_m)
            self._finish_if_done()

    def _query_memory(self, prompt: str, top_k: int) -> None:
        try:
            reply = self._memory_query(
                MemoryQuery(prompt=prompt, top_k=top_k), timeout_s=self.config.memory_timeout_s
            )
            nodes = memory_nodes_from_wire(reply)
            with self._lock:
                self.core.on_memory_nodes(nodes, self._now_s)
        except RpcError as exc:
            log.warning("memory query failed: %s", exc)
        finally:
            self._memory_busy = False

    def _cancel_nav(self, action_id: str) -> None:
        try:
            self._nav_cancel(NavCancel(request_id=action_id), timeout_s=5.0)
        except RpcError as exc:
            log.warning("cancel of %s failed: %s", action_id, exc)

    # -- the API ---------------------------------------------------------------------------------------
    def _start(self, request: SearchRequest) -> SearchAccepted:
        with self._lock:
            if self._pose is None or self.core.world.occupancy is None:
                raise SageError(
                    ErrorCode.NOT_READY, "no pose or map yet: is the sim (or robot bridge) running?"
                )
            previous = self._current
            if previous is not None and previous.result is None:
                if self.core.running:
                    self.core.cancel_task(self._now_s, "superseded by a new search")
                    dispatch(self.core.tick(self._now_s), self)
                self._finish(previous)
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
            task = _Task(task_id=task_id)
            self._tasks[task_id] = task
            self._current = task
        log.info("search %s started: %r", task_id, request.prompt)
        return SearchAccepted(task_id=task_id)

    def _cancel(self, ref: TaskRef) -> Ack:
        with self._lock:
            current = self._current
            if (
                current is None
                or current.done_at is not None
                or (ref.task_id and ref.task_id != current.task_id)
            ):
                raise SageError(ErrorCode.NOT_FOUND, f"no running search {ref.task_id!r}")
            self.core.cancel_task(self._now_s)
            dispatch(self.core.tick(self._now_s), self)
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

    def _views(self, _: Empty) -> ImageSet:
        """The coordinator's maps and nodes as PNGs (what ``sage view`` writes)."""
        with self._lock:
            snapshot = self.core.snapshot()
        if snapshot.geometry is None:
            raise SageError(ErrorCode.NOT_READY, "no map yet: nothing to draw")
        with self.metrics.stage("view"):
            return views_message(snapshot, self._header())

    def _finish_if_done(self) -> None:
        """Write the current search's result once the core ended it and its actions have all reported."""
        task = self._current
        record = self.core.record()
        if task is None or task.result is not None or record is None or record.task_id != task.task_id:
            return
        if record.outcome == "running":
            return
        now = time.monotonic()
        if task.done_at is None:
            task.done_at = now
        if record.settled or now - task.done_at >= self.config.result_settle_s:
            self._finish(task)

    def _finish(self, task: _Task) -> None:
        """Write ``task``'s result from the core's record as it stands (a superseded task: at once)."""
        record = self.core.record()
        if task.result is not None or record is None or record.task_id != task.task_id:
            return
        if not record.settled:
            log.warning("search %s: writing the result before every cancelled action reported", task.task_id)
        task.result = search_result(record, self._pose or (0.0, 0.0, 0.0), task.image)
        task.done_at = task.done_at or time.monotonic()
        task.done.set()
        outcome = task.result.outcome
        self.metrics.count("sage_search_outcomes_total", "Searches ended, by outcome", outcome=outcome)
        log.info("search %s ended: %s (%s)", task.task_id, outcome, record.reason)

    def _status_request(self, _: TaskRef) -> SearchStatus:
        return self._status()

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

    def _publish_maps(self) -> None:
        """The running search's value map and weighed nodes, for viewers (the ROS 2 bridge's RViz topics)."""
        with self._lock:
            published = self.core.published_map()
            nodes = self.core.published_nodes() if published is not None else []
        if published is None:
            return
        header, geometry = self._header(), published.geometry
        self._pub_map(
            SearchMap(
                header=header,
                task_id=published.task_id,
                prompt=published.prompt,
                resolution_m=geometry.resolution_m,
                origin_xy=(geometry.origin_x_m, geometry.origin_y_m),
                value=np.clip(published.value, 0.0, 1.0).astype(np.float32),
                confidence=np.clip(published.confidence, 0.0, 1.0).astype(np.float32),
            )
        )
        ranked = sorted(nodes, key=lambda n: -n.score)[:MAX_NODES]
        self._pub_nodes(
            NodeArray(
                header=header,
                task_id=published.task_id,
                prompt=published.prompt,
                nodes=[wire_node(i, n) for i, n in enumerate(ranked)],
            )
        )


def wire_node(index: int, node: SearchNode) -> GraphNode:
    """A weighed node as ``search/nodes`` carries it; ``index`` (its rank) is its id there."""
    return GraphNode(
        id=index,
        position=node.position,
        score=node.score,
        source=node.source,
        observed=node.observed,
        s_det=node.s_det,
        s_map=node.s_map,
        s_mem=node.s_mem,
        s_fused=node.s_fused,
    )


def _unit(value: float | None) -> float:
    return 0.0 if value is None or not math.isfinite(value) else min(1.0, max(0.0, value))
