"""The synchronous runner: every core in one process, stepped deterministically on sim time.

This is DESIGN.md rule 2(b): the same cores the services run, called at the rates the services' own
configs give (:func:`stage_rates`), but in a fixed order on sim time, so an evaluation is repeatable
(same seed, same numbers) and as fast as the CPU allows. Per step of ``step_s``: the base moves; the
camera renders at its rate; the scorer, detector and memory take the newest frame at theirs; the
coordinator receives pose, map, similarities, detections and memory nodes, ticks its behavior tree, and
its commands go through the same :func:`~sage.services.coordinator.ports.dispatch` as in the Zenoh
adapter, to the :class:`~sage.services.coordinator.ports.WorldPort` methods of :class:`RobotStages`.
Detection nodes and memory answers travel as the very messages the detector and memory services
publish, converted by the coordinator's own ``*_from_wire`` functions; a query's path length is the
coordinator's :class:`~sage.services.coordinator.core.TaskRecord`, from the motion navigation reports,
as in process mode.
One robot's part of a step is :class:`RobotStages`, which :class:`SyncRunner` steps for its one robot
and :class:`~sage.fleet_runner.FleetRunner` for each robot of a fleet.

Rendering (``render``): a camera tick renders a frame only when a stage that reads frames (scorer,
detector, memory) is due before the camera's next tick, i.e. when the frame will be some stage's newest
frame ("consumed", the default); "camera" renders every tick as the sim service does. Both give every
stage the very frames it would read, with the same frame numbers (a tick's number counts ticks, not
renders), so results are the same, except the ground-truth bookkeeping of what was visible
(:attr:`QueryRun.max_visible_px`, from rendered frames only) and, with depth noise configured, the noise
stream, which advances per rendered frame. With the default rates (camera and scorer at 10 Hz) every tick
is read and the two are identical. Frames are rendered at the camera's full size, the size every stage
reads: the sensor models count pixels, so a smaller image would change what they report.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal, get_args

from sage.common.schemas import Header
from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.core import CoordinatorCore, TaskRecord, TaskStatus
from sage.services.coordinator.observations import (
    SimilarityObservation,
    detections_from_wire,
    memory_nodes_from_wire,
)
from sage.services.coordinator.ports import dispatch
from sage.services.detector.core import DetectorCore
from sage.services.detector.messages import nodes_message
from sage.services.memory.core import MemoryCore
from sage.services.memory.fleet import FleetFrames
from sage.services.memory.results import QueryResult, reply_message
from sage.services.scorer.core import ScorerCore
from sage.services.sim.clock import SimTimer
from sage.services.sim.core import RGBDObservation, SimCore
from sage.services.sim.navigation import ActionStatus
from sage.stack import Cores, StackConfig

log = logging.getLogger(__name__)

Pose2D = tuple[float, float, float]

STEP_S = 0.1
"""Sim time per runner step: the base's motion and every stage's clock advance by this much."""

RUNNER_ROBOT_ID = "runner"
"""Robot id in the headers of the messages the runner builds (they never leave the process)."""

DEADLINE_MARGIN_S = 60.0
"""A runner stops a query this long past its time limit, in case the coordinator never ends it."""

RenderPolicy = Literal["consumed", "camera"]
"""Which camera ticks render a frame (module docstring): only those some stage reads, or all."""

FRAME_READERS = ("scorer", "detector", "memory")
"""The stages that read camera frames."""


def stage_rates(config: StackConfig) -> dict[str, float]:
    """Sim-time rate of each stage, from the services' own configs: what each service would run at."""
    return {
        "camera": config.sim.camera.rate_hz,
        "scorer": config.scorer.rate_hz,
        "detector": config.detector.rate_hz,
        "memory": config.memory.integrate_rate_hz,
        "map": config.sim.mapping.publish_rate_hz,
        "coordinator": config.coordinator.tick_rate_hz,
    }


@dataclass
class QueryRun:
    """What happened during one query: the coordinator's verdict and the robot's motion."""

    prompt: str
    status: TaskStatus
    record: TaskRecord
    start_pose: Pose2D
    final_pose: Pose2D
    path_length_m: float
    sim_time_s: float
    trajectory: list[Pose2D]
    final_frame: RGBDObservation | None
    captures: list[CaptureCommand] = field(default_factory=list)
    detector_frames: int = 0
    keyframes: int = 0
    max_visible_px: dict[int, int] = field(default_factory=dict)
    camera_ticks: int = 0
    frames_rendered: int = 0


@dataclass(frozen=True)
class MemoryLink:
    """How one robot's stages reach the memory core.

    Without ``robot`` the core is the robot's own and frames and answers are in its map frame. A fleet's
    shared memory is reached with the robot's id and the fleet's frames, as the memory service's fleet
    mode does it (:mod:`sage.services.memory.fleet`): a frame goes in moved into the common frame with
    the robot as its origin, an answer comes back in the robot's map frame.
    """

    core: MemoryCore
    robot: str | None = None
    frames: FleetFrames | None = None

    def __post_init__(self) -> None:
        if (self.robot is None) != (self.frames is None):
            raise ValueError("a shared memory needs both the robot's id and the fleet's frames")

    def integrate(self, frame: RGBDObservation) -> bool:
        """Offer the frame to the memory's keyframe gate; whether it was integrated."""
        T_map_cam = frame.T_map_cam
        if self.robot is not None and self.frames is not None:
            T_map_cam = self.frames.to_common(self.robot, T_map_cam)
        result = self.core.integrate(
            frame.rgb, frame.depth, frame.K, T_map_cam, frame.stamp_s, frame.truth(), origin=self.robot
        )
        return result.accepted

    def query(self, prompt: str, top_k: int) -> QueryResult:
        result = self.core.query(prompt, top_k)
        if self.robot is not None and self.frames is not None:
            result = self.frames.into_robot(self.robot, result)
        return result


class RobotStages:
    """One robot's stages on the runner's clock and its world port: what every runner steps per robot.

    :meth:`start` begins a query, :meth:`step` is the robot's part of one runner step (pose, map,
    camera, scorer, detector, memory, action reports, coordinator tick), :meth:`stop` ends a query the
    runner gives up on, and :meth:`finish` reports it. The coordinator's commands go through
    :func:`~sage.services.coordinator.ports.dispatch` to this object's
    :class:`~sage.services.coordinator.ports.WorldPort` methods: goto, spin and cancel act on the
    simulator core, whose action statuses are polled every step and reported back (a cancelled action
    at once, with the path it drove); memory queries are answered in place. ``after_tick`` runs after
    each tick and before its commands are carried out, where the Zenoh adapter sends its fleet messages.
    """

    def __init__(
        self,
        sim: SimCore,
        scorer: ScorerCore,
        detector: DetectorCore,
        memory: MemoryLink,
        coordinator: CoordinatorCore,
        rates: dict[str, float],
        step_s: float,
        render: RenderPolicy,
        robot_id: str = RUNNER_ROBOT_ID,
        after_tick: Callable[[float], None] | None = None,
    ) -> None:
        self.sim, self.scorer, self.detector = sim, scorer, detector
        self.memory, self.coordinator = memory, coordinator
        self.rates, self.step_s, self.render = rates, step_s, render
        self.robot_id = robot_id
        self._after_tick = after_tick
        self._prompt = ""
        self._prompts: tuple[str, ...] = ()
        self._actions: dict[str, int] = {}
        self._captures: list[CaptureCommand] = []
        self._now_s = 0.0
        self._clocks: dict[str, SimTimer] = {}
        self._frame: RGBDObservation | None = None
        self._start_s = 0.0
        self._start_pose: Pose2D = (0.0, 0.0, 0.0)
        self._trajectory_start = 0
        self._detector_frames = self._keyframes = self._ticks = self._rendered = self._frame_tick = 0
        self._visible: dict[int, int] = {}

    def start(self, task_id: str, prompt: str, zero_shot_prompt: str | None, time_limit_s: float) -> None:
        """Begin a query at the simulator's time: every stage's clock starts now."""
        self._actions.clear()
        self._captures = []
        self._start_s = self.sim.time_s
        self._start_pose = self.sim.base_pose()
        self._clocks = {name: SimTimer(rate) for name, rate in self.rates.items()}
        for clock in self._clocks.values():
            clock.next_s = self._start_s
        self._trajectory_start = len(self.sim.trajectory) - 1
        self.coordinator.start_task(task_id, prompt, zero_shot_prompt, time_limit_s, now_s=self._start_s)
        self._prompt = prompt
        self._prompts = (prompt,) if zero_shot_prompt is None else (prompt, zero_shot_prompt)
        self._frame = None
        self._detector_frames = self._keyframes = self._ticks = self._rendered = self._frame_tick = 0
        self._visible = {}

    def step(self, now: float) -> None:
        """The robot's stages at ``now``, each at its own rate, in the order of the module docstring."""
        c, clocks = self.coordinator, self._clocks
        self._now_s = now
        x, y, yaw = self.sim.base_pose()
        c.on_pose(x, y, yaw, now)
        if clocks["map"].due(now):
            occ = self.sim.occupancy()
            c.on_occupancy(occ.grid, occ.resolution_m, occ.origin_xy)
        if clocks["camera"].due(now):
            self._ticks += 1
            if self.render == "camera" or self._frame_read(now):
                self._frame, self._frame_tick = self.sim.render_rgbd(), self._ticks
                self._rendered += 1
                _record_visibility(self._visible, self._frame.pixels)
        frame = self._frame
        if frame is not None:
            reading = [name for name in FRAME_READERS if clocks[name].due(now)]
            if (
                reading and self._frame_tick != self._ticks
            ):  # _frame_read must never skip a frame a stage reads
                raise RuntimeError(
                    f"runner: {reading} due at {now:.3f} s, but camera tick {self._ticks} was skipped"
                )
            if "scorer" in reading:
                values = self.scorer.score(frame.rgb, list(self._prompts), frame.truth())
                c.on_similarity(SimilarityObservation(values, frame.T_map_cam, frame.stamp_s, self._prompts))
            if "detector" in reading:
                result = self.detector.detect(
                    frame.rgb,
                    frame.depth,
                    frame.K,
                    frame.T_map_cam,
                    self._prompt,
                    frame.truth(),
                    seq=self._ticks,
                )
                self._detector_frames += 1
                header = Header(robot_id=self.robot_id, stamp_s=frame.stamp_s, seq=self._detector_frames)
                message = nodes_message(result, header, c.status().task_id or "", self._prompt, self._ticks)
                c.on_detections(detections_from_wire(message), frame.stamp_s)
            if "memory" in reading:
                self._keyframes += int(self.memory.integrate(frame))
        self._poll_actions()
        if clocks["coordinator"].due(now):
            self.tick(now)

    def tick(self, now: float) -> None:
        """Tick the coordinator, run ``after_tick``, and carry out the tick's commands."""
        commands = self.coordinator.tick(now)
        if self._after_tick is not None:
            self._after_tick(now)
        dispatch(commands, self)

    def stop(self, now: float, reason: str) -> None:
        """Cancel a task that is still running (the runner's deadline) and carry out the cancel."""
        self.coordinator.cancel_task(now, reason)
        self.tick(now)

    def finish(self) -> QueryRun:
        """Stop what still runs and report the query, with the frame the robot ends on."""
        self._cancel_leftovers()
        record = self.coordinator.record()
        assert record is not None and record.settled, "every action reports at once in the runner"
        return QueryRun(
            prompt=self._prompt,
            status=self.coordinator.status(),
            record=record,
            start_pose=self._start_pose,
            final_pose=self.sim.base_pose(),
            path_length_m=record.path_length_m,
            sim_time_s=self.sim.time_s - self._start_s,
            trajectory=self.sim.trajectory[self._trajectory_start :],
            final_frame=self.sim.render_rgbd(),
            captures=self._captures,
            detector_frames=self._detector_frames,
            keyframes=self._keyframes,
            max_visible_px=self._visible,
            camera_ticks=self._ticks,
            frames_rendered=self._rendered,
        )

    def _frame_read(self, now_s: float) -> bool:
        """Whether a frame-reading stage is due at a step before the camera's next tick.

        A stage fires at the first step ``now + k step_s`` that reaches its ``next_s`` (within the
        timers' 1e-9 s), and the frame rendered now stays the newest until the camera fires again.
        """
        next_camera_s = self._clocks["camera"].next_s
        for name in FRAME_READERS:
            steps = max(0, math.ceil((self._clocks[name].next_s - 1e-9 - now_s) / self.step_s))
            if now_s + steps * self.step_s + 1e-9 < next_camera_s:
                return True
        return False

    # -- the world port (sage.services.coordinator.ports.WorldPort) ------------------------------------
    def goto(self, command: GotoCommand) -> None:
        self._actions[command.action_id] = self.sim.goto(
            command.x_m, command.y_m, command.yaw_rad, command.nav_timeout_s
        )

    def spin(self, command: SpinCommand) -> None:
        self._actions[command.action_id] = self.sim.spin(command.angle_rad, command.nav_timeout_s)

    def cancel(self, command: CancelCommand) -> None:
        sim_id = self._actions.pop(command.action_id, None)
        if sim_id is not None:
            self._report(command.action_id, self.sim.cancel(sim_id))

    def query_memory(self, command: MemoryQueryCommand) -> None:
        reply = reply_message(self.memory.query(command.prompt, command.top_k), False, 0.0)
        self.coordinator.on_memory_nodes(memory_nodes_from_wire(reply), self._now_s)

    def publish_prompt(self, command: PublishPromptCommand) -> None:
        self._prompts = (
            (command.prompt,)
            if command.zero_shot_prompt is None
            else (command.prompt, command.zero_shot_prompt)
        )

    def capture(self, command: CaptureCommand) -> None:
        self._captures.append(command)

    # -- actions ---------------------------------------------------------------------------------------
    def _report(self, action_id: str, status: ActionStatus) -> None:
        assert status.state != "running", "only ended actions are reported"
        self.coordinator.on_action_result(action_id, status.state, status.reason, status.path_length_m)

    def _poll_actions(self) -> None:
        for action_id, sim_id in list(self._actions.items()):
            status = self.sim.action_status(sim_id)
            if status.state != "running":
                del self._actions[action_id]
                self._report(action_id, status)

    def _cancel_leftovers(self) -> None:
        """Stop whatever still runs after the task ended (the core cancels its own actions first)."""
        for action_id, sim_id in list(self._actions.items()):
            self._report(action_id, self.sim.cancel(sim_id))
        self._actions.clear()


class SyncRunner:
    """Drives :class:`~sage.stack.Cores` on sim time; memory persists across :meth:`run_query` calls."""

    def __init__(self, cores: Cores, step_s: float = STEP_S, render: RenderPolicy = "consumed") -> None:
        check_runner_settings(step_s, render)
        self.render: RenderPolicy = render
        self.cores = cores
        self.rates = stage_rates(cores.config)
        self.step_s = step_s
        self.stages = RobotStages(
            cores.sim,
            cores.scorer,
            cores.detector,
            MemoryLink(cores.memory),
            cores.coordinator,
            self.rates,
            step_s,
            render,
        )
        self._queries = 0

    def run_query(
        self,
        prompt: str,
        zero_shot_prompt: str | None = None,
        time_limit_s: float = 300.0,
        on_step: Callable[[float, TaskStatus], None] | None = None,
    ) -> QueryRun:
        """Search for ``prompt`` until the coordinator ends the task (found, not found or timeout)."""
        sim, stages = self.cores.sim, self.stages
        self._queries += 1
        stages.start(f"q{self._queries}", prompt, zero_shot_prompt, time_limit_s)
        deadline_s = sim.time_s + time_limit_s + DEADLINE_MARGIN_S
        while sim.time_s < deadline_s:
            now = sim.time_s
            stages.step(now)
            status = self.cores.coordinator.status()
            if on_step is not None:
                on_step(now, status)
            if status.done:
                break
            sim.step(self.step_s)
        else:
            stages.stop(sim.time_s, "runner deadline")
        return stages.finish()


def check_runner_settings(step_s: float, render: str) -> None:
    """A runner's step and render policy, refused with what is allowed."""
    if not 0.0 < step_s <= 1.0:
        raise ValueError(f"step_s must be in (0, 1] s, got {step_s}")
    if render not in get_args(RenderPolicy):
        raise ValueError(f"render must be one of {', '.join(get_args(RenderPolicy))}, got {render!r}")


def _record_visibility(best: dict[int, int], pixels: Mapping[int, int]) -> None:
    """Keep, per instance, the largest pixel count it had in any frame (ground truth for failure modes)."""
    for iid, n in pixels.items():
        best[iid] = max(best.get(iid, 0), n)
