"""The synchronous runner: every core in one process, stepped deterministically on sim time.

This is DESIGN.md rule 2(b): the same cores the services run, called at the rates the services' own
configs give (:func:`stage_rates`), but in a fixed order on sim time, so an evaluation is repeatable
(same seed, same numbers) and as fast as the CPU allows. Per step of ``step_s``: the base moves; the
camera renders at its rate; the scorer, detector and memory take the newest frame at theirs; the
coordinator receives pose, map, similarities, detections and memory nodes, ticks its behavior tree, and
its commands go through the same :func:`~sage.services.coordinator.ports.dispatch` as in the Zenoh
adapter, to this runner's :class:`~sage.services.coordinator.ports.WorldPort` methods. Detection nodes and
memory answers travel as the very messages the detector and memory services publish, converted by the
coordinator's own ``*_from_wire`` functions; a query's path length is the coordinator's
:class:`~sage.services.coordinator.core.TaskRecord`, from the motion navigation reports, as in process mode.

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
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np

from sage.common.schemas import Header
from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.core import TaskRecord, TaskStatus
from sage.services.coordinator.observations import (
    SimilarityObservation,
    detections_from_wire,
    memory_nodes_from_wire,
)
from sage.services.coordinator.ports import dispatch
from sage.services.detector.messages import nodes_message
from sage.services.memory.results import reply_message
from sage.services.sim.clock import SimTimer
from sage.services.sim.core import RGBDObservation
from sage.services.sim.navigation import ActionStatus
from sage.stack import Cores, StackConfig

log = logging.getLogger(__name__)

Pose2D = tuple[float, float, float]

STEP_S = 0.1
"""Sim time per runner step: the base's motion and every stage's clock advance by this much."""

RUNNER_ROBOT_ID = "runner"
"""Robot id in the headers of the messages the runner builds (they never leave the process)."""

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


class SyncRunner:
    """Drives :class:`~sage.stack.Cores` on sim time; memory persists across :meth:`run_query` calls.

    The runner is the synchronous :class:`~sage.services.coordinator.ports.WorldPort`: goto, spin and
    cancel act on the simulator core, whose action statuses are polled every step and reported back
    (a cancelled action at once, with the path it drove); memory queries are answered in place.
    """

    def __init__(self, cores: Cores, step_s: float = STEP_S, render: RenderPolicy = "consumed") -> None:
        if not 0.0 < step_s <= 1.0:
            raise ValueError(f"step_s must be in (0, 1] s, got {step_s}")
        if render not in get_args(RenderPolicy):
            raise ValueError(f"render must be one of {', '.join(get_args(RenderPolicy))}, got {render!r}")
        self.render: RenderPolicy = render
        self.cores = cores
        self.rates = stage_rates(cores.config)
        self.step_s = step_s
        self._prompts: tuple[str, ...] = ()
        self._actions: dict[str, int] = {}
        self._captures: list[CaptureCommand] = []
        self._now_s = 0.0
        self._queries = 0

    def run_query(
        self,
        prompt: str,
        zero_shot_prompt: str | None = None,
        time_limit_s: float = 300.0,
        on_step: Callable[[float, TaskStatus], None] | None = None,
    ) -> QueryRun:
        """Search for ``prompt`` until the coordinator ends the task (found, not found or timeout)."""
        c = self.cores
        self._queries += 1
        task_id = f"q{self._queries}"
        self._actions.clear()
        self._captures = []
        start_s = c.sim.time_s
        start_pose = c.sim.base_pose()
        clocks = {name: SimTimer(rate) for name, rate in self.rates.items()}
        for clock in clocks.values():
            clock.next_s = start_s
        trajectory_start = len(c.sim.trajectory) - 1
        c.coordinator.start_task(task_id, prompt, zero_shot_prompt, time_limit_s, now_s=start_s)
        self._prompts = (prompt,) if zero_shot_prompt is None else (prompt, zero_shot_prompt)
        frame: RGBDObservation | None = None
        detector_frames = keyframes = frames = rendered = frame_tick = 0
        visible: dict[int, int] = {}
        # hard stop well past the coordinator's own limit, in case a task never ends
        deadline_s = start_s + time_limit_s + 60.0
        while c.sim.time_s < deadline_s:
            now = self._now_s = c.sim.time_s
            x, y, yaw = c.sim.base_pose()
            c.coordinator.on_pose(x, y, yaw, now)
            if clocks["map"].due(now):
                occ = c.sim.occupancy()
                c.coordinator.on_occupancy(occ.grid, occ.resolution_m, occ.origin_xy)
            if clocks["camera"].due(now):
                frames += 1
                if self.render == "camera" or self._frame_read(clocks, now):
                    frame, frame_tick = c.sim.render_rgbd(), frames
                    rendered += 1
                    _record_visibility(visible, frame.instance_ids)
            if frame is not None:
                reading = [name for name in FRAME_READERS if clocks[name].due(now)]
                if reading and frame_tick != frames:  # _frame_read must never skip a frame a stage reads
                    raise RuntimeError(
                        f"runner: {reading} due at {now:.3f} s, but camera tick {frames} was skipped"
                    )
                if "scorer" in reading:
                    values = c.scorer.score(frame.rgb, list(self._prompts), frame.truth())
                    c.coordinator.on_similarity(
                        SimilarityObservation(values, frame.T_map_cam, frame.stamp_s, self._prompts)
                    )
                if "detector" in reading:
                    result = c.detector.detect(
                        frame.rgb, frame.depth, frame.K, frame.T_map_cam, prompt, frame.truth(), seq=frames
                    )
                    detector_frames += 1
                    header = Header(robot_id=RUNNER_ROBOT_ID, stamp_s=frame.stamp_s, seq=detector_frames)
                    message = nodes_message(
                        result, header, c.coordinator.status().task_id or "", prompt, frames
                    )
                    c.coordinator.on_detections(detections_from_wire(message), frame.stamp_s)
                if "memory" in reading:
                    keyframes += int(
                        c.memory.integrate(
                            frame.rgb, frame.depth, frame.K, frame.T_map_cam, frame.stamp_s, frame.truth()
                        ).accepted
                    )
            self._poll_actions()
            if clocks["coordinator"].due(now):
                dispatch(c.coordinator.tick(now), self)
            status = c.coordinator.status()
            if on_step is not None:
                on_step(now, status)
            if status.done:
                break
            c.sim.step(self.step_s)
        else:
            c.coordinator.cancel_task(c.sim.time_s, "runner deadline")
            dispatch(c.coordinator.tick(c.sim.time_s), self)
            status = c.coordinator.status()
        self._cancel_leftovers()
        record = c.coordinator.record()
        assert record is not None and record.settled, "every action reports at once in the runner"
        final = c.sim.render_rgbd()
        return QueryRun(
            prompt=prompt,
            status=status,
            record=record,
            start_pose=start_pose,
            final_pose=c.sim.base_pose(),
            path_length_m=record.path_length_m,
            sim_time_s=c.sim.time_s - start_s,
            trajectory=c.sim.trajectory[trajectory_start:],
            final_frame=final,
            captures=self._captures,
            detector_frames=detector_frames,
            keyframes=keyframes,
            max_visible_px=visible,
            camera_ticks=frames,
            frames_rendered=rendered,
        )

    def _frame_read(self, clocks: dict[str, SimTimer], now_s: float) -> bool:
        """Whether a frame-reading stage is due at a step before the camera's next tick.

        A stage fires at the first step ``now + k step_s`` that reaches its ``next_s`` (within the
        timers' 1e-9 s), and the frame rendered now stays the newest until the camera fires again.
        """
        next_camera_s = clocks["camera"].next_s
        for name in FRAME_READERS:
            steps = max(0, math.ceil((clocks[name].next_s - 1e-9 - now_s) / self.step_s))
            if now_s + steps * self.step_s + 1e-9 < next_camera_s:
                return True
        return False

    # -- the world port (sage.services.coordinator.ports.WorldPort) ------------------------------------
    def goto(self, command: GotoCommand) -> None:
        self._actions[command.action_id] = self.cores.sim.goto(
            command.x_m, command.y_m, command.yaw_rad, command.nav_timeout_s
        )

    def spin(self, command: SpinCommand) -> None:
        self._actions[command.action_id] = self.cores.sim.spin(command.angle_rad, command.nav_timeout_s)

    def cancel(self, command: CancelCommand) -> None:
        sim_id = self._actions.pop(command.action_id, None)
        if sim_id is not None:
            self._report(command.action_id, self.cores.sim.cancel(sim_id))

    def query_memory(self, command: MemoryQueryCommand) -> None:
        reply = reply_message(self.cores.memory.query(command.prompt, command.top_k), False, 0.0)
        self.cores.coordinator.on_memory_nodes(memory_nodes_from_wire(reply), self._now_s)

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
        self.cores.coordinator.on_action_result(action_id, status.state, status.reason, status.path_length_m)

    def _poll_actions(self) -> None:
        for action_id, sim_id in list(self._actions.items()):
            status = self.cores.sim.action_status(sim_id)
            if status.state != "running":
                del self._actions[action_id]
                self._report(action_id, status)

    def _cancel_leftovers(self) -> None:
        """Stop whatever still runs after the task ended (the core cancels its own actions first)."""
        for action_id, sim_id in list(self._actions.items()):
            self._report(action_id, self.cores.sim.cancel(sim_id))
        self._actions.clear()


def _record_visibility(best: dict[int, int], instance_ids: np.ndarray) -> None:
    """Keep, per instance, the largest pixel count it had in any frame (ground truth for failure modes)."""
    counts = np.bincount(instance_ids.ravel())
    for iid in np.flatnonzero(counts[1:]) + 1:
        best[int(iid)] = max(best.get(int(iid), 0), int(counts[iid]))
