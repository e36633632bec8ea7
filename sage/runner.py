"""The synchronous runner: every core in one process, stepped deterministically on sim time.

This is DESIGN.md rule 2(b): the same cores the services run, called at the same rates, but in a fixed
order on sim time, so an evaluation is repeatable (same seed, same numbers) and as fast as the CPU
allows. Per step of ``dt_s``: the base moves; the camera renders at its rate; the scorer, detector and
memory take the newest frame at theirs; the coordinator receives pose, map, similarities, detections
and memory nodes, ticks its behavior tree, and its commands are carried out on the sim.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydantic import Field

from sage.common.config import StrictModel
from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    Command,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.core import TaskStatus
from sage.services.sim.clock import SimTimer
from sage.services.sim.core import RGBDObservation
from sage.stack import Cores

log = logging.getLogger(__name__)

Pose2D = tuple[float, float, float]


class RatesConfig(StrictModel):
    """Sim-time rates of each stage (the services' defaults: DESIGN.md section 2)."""

    step_s: float = Field(default=0.1, gt=0.0, le=1.0, description="sim time per runner step")
    camera_hz: float = Field(default=10.0, gt=0.0)
    scorer_hz: float = Field(default=10.0, gt=0.0)
    detector_hz: float = Field(default=3.5, gt=0.0)
    memory_hz: float = Field(default=2.0, gt=0.0, description="frames offered to the memory's keyframe gate")
    map_hz: float = Field(default=2.0, gt=0.0)
    coordinator_hz: float = Field(default=5.0, gt=0.0)


@dataclass
class QueryRun:
    """What happened during one query: the coordinator's verdict and the robot's motion."""

    prompt: str
    status: TaskStatus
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


class SyncRunner:
    """Drives :class:`~sage.stack.Cores` on sim time; memory persists across :meth:`run_query` calls."""

    def __init__(self, cores: Cores, rates: RatesConfig | None = None) -> None:
        self.cores = cores
        self.rates = rates or RatesConfig()
        self._prompts: tuple[str, ...] = ()
        self._task_id = ""
        self._actions: dict[str, int] = {}
        self._queries = 0

    def run_query(
        self,
        prompt: str,
        zero_shot_prompt: str | None = None,
        time_limit_s: float = 300.0,
        on_step: Callable[[float, TaskStatus], None] | None = None,
    ) -> QueryRun:
        """Search for ``prompt`` until the coordinator ends the task (found, not found or timeout)."""
        c, r = self.cores, self.rates
        self._queries += 1
        self._task_id = f"q{self._queries}"
        self._actions.clear()
        start_s = c.sim.time_s
        start_path = c.sim.path_length_m
        start_pose = c.sim.base_pose()
        clocks = {
            n: SimTimer(getattr(r, n))
            for n in ("camera_hz", "scorer_hz", "detector_hz", "memory_hz", "map_hz", "coordinator_hz")
        }
        for clock in clocks.values():
            clock.next_s = start_s
        trajectory_start = len(c.sim.trajectory) - 1
        c.coordinator.start_task(self._task_id, prompt, zero_shot_prompt, time_limit_s, now_s=start_s)
        self._prompts = (prompt,) if zero_shot_prompt is None else (prompt, zero_shot_prompt)
        captures: list[CaptureCommand] = []
        frame: RGBDObservation | None = None
        detector_frames = keyframes = frames = 0
        visible: dict[int, int] = {}
        # hard stop well past the coordinator's own limit, in case a task never ends
        deadline_s = start_s + time_limit_s + 60.0
        while c.sim.time_s < deadline_s:
            now = c.sim.time_s
            x, y, yaw = c.sim.base_pose()
            c.coordinator.on_pose(x, y, yaw, now)
            if clocks["map_hz"].due(now):
                occ = c.sim.occupancy()
                c.coordinator.on_occupancy(occ.grid, occ.resolution_m, occ.origin_xy)
            if clocks["camera_hz"].due(now):
                frame = c.sim.render_rgbd()
                frames += 1
                _record_visibility(visible, frame.instance_ids)
            if frame is not None:
                cam = _camera_xy_yaw(frame.T_map_cam)
                if clocks["scorer_hz"].due(now):
                    values = c.scorer.score(frame.rgb, list(self._prompts), frame.truth())
                    c.coordinator.on_similarity(values, *cam, stamp_s=frame.stamp_s, prompts=self._prompts)
                if clocks["detector_hz"].due(now):
                    result = c.detector.detect(
                        frame.rgb,
                        frame.depth,
                        frame.K,
                        frame.T_map_cam,
                        prompt,
                        frame.truth(),
                        seq=frames,
                    )
                    detector_frames += 1
                    nodes = [(n.instance_id, n.centroid, n.confidence) for n in result.nodes]
                    c.coordinator.on_detections(nodes, frame.stamp_s)
                if clocks["memory_hz"].due(now):
                    keyframes += int(
                        c.memory.integrate(
                            frame.rgb, frame.depth, frame.K, frame.T_map_cam, frame.stamp_s, frame.truth()
                        ).accepted
                    )
            self._poll_actions(now)
            if clocks["coordinator_hz"].due(now):
                for command in c.coordinator.tick(now):
                    capture = self._execute(command, now)
                    if capture is not None:
                        captures.append(capture)
            status = c.coordinator.status()
            if on_step is not None:
                on_step(now, status)
            if status.done:
                break
            c.sim.step(r.step_s)
        else:
            c.coordinator.cancel_task(c.sim.time_s, "runner deadline")
            status = c.coordinator.status()
        self._cancel_all()
        final = c.sim.render_rgbd()
        return QueryRun(
            prompt=prompt,
            status=status,
            start_pose=start_pose,
            final_pose=c.sim.base_pose(),
            path_length_m=c.sim.path_length_m - start_path,
            sim_time_s=c.sim.time_s - start_s,
            trajectory=c.sim.trajectory[trajectory_start:],
            final_frame=final,
            captures=captures,
            detector_frames=detector_frames,
            keyframes=keyframes,
            max_visible_px=visible,
        )

    def _execute(self, command: Command, now_s: float) -> CaptureCommand | None:
        c = self.cores
        if isinstance(command, GotoCommand):
            self._actions[command.action_id] = c.sim.goto(command.x_m, command.y_m, command.yaw_rad)
        elif isinstance(command, SpinCommand):
            self._actions[command.action_id] = c.sim.spin(command.angle_rad)
        elif isinstance(command, CancelCommand):
            sim_id = self._actions.pop(command.action_id, None)
            if sim_id is not None:
                c.sim.cancel(sim_id)
        elif isinstance(command, MemoryQueryCommand):
            result = c.memory.query(command.prompt, command.top_k)
            nodes = [(n.id, np.asarray(n.position), n.score) for n in result.nodes]
            c.coordinator.on_memory_nodes(nodes, now_s)
        elif isinstance(command, PublishPromptCommand):
            self._prompts = (
                (command.prompt,)
                if command.zero_shot_prompt is None
                else (command.prompt, command.zero_shot_prompt)
            )
        elif isinstance(command, CaptureCommand):
            return command
        return None

    def _poll_actions(self, now_s: float) -> None:
        for action_id, sim_id in list(self._actions.items()):
            status = self.cores.sim.action_status(sim_id)
            if status.state != "running":
                del self._actions[action_id]
                self.cores.coordinator.on_action_result(action_id, status.state, status.reason)

    def _cancel_all(self) -> None:
        for sim_id in self._actions.values():
            self.cores.sim.cancel(sim_id)
        self._actions.clear()


def _camera_xy_yaw(T_map_cam: np.ndarray) -> tuple[float, float, float]:
    """Camera position and heading on the floor plane (optical z axis projected)."""
    forward = T_map_cam[:3, 2]
    return float(T_map_cam[0, 3]), float(T_map_cam[1, 3]), math.atan2(float(forward[1]), float(forward[0]))


def _record_visibility(best: dict[int, int], instance_ids: np.ndarray) -> None:
    """Keep, per instance, the largest pixel count it had in any frame (ground truth for failure modes)."""
    counts = np.bincount(instance_ids.ravel())
    for iid in np.flatnonzero(counts[1:]) + 1:
        best[int(iid)] = max(best.get(int(iid), 0), int(counts[iid]))
