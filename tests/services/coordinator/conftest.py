"""A scripted world for driving the coordinator core in tests (a fake, for unit tests of the core only).

:class:`ScriptedWorld` plays the roles of simulator, navigation, scorer, detector and memory: it
carries out the core's goto and spin commands by moving the base along straight lines and turning it at
fixed speeds, streams poses and similarity at 10 Hz, and reports a detection whenever an object is in the
camera's view (the confidence comes from a script). Everything runs on sim time, so tests are exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest

from sage.common.geometry.frames import wrap_angle
from sage.common.geometry.grid import GridGeometry
from sage.services.coordinator.commands import (
    CancelCommand,
    Command,
    GotoCommand,
    MemoryQueryCommand,
    SpinCommand,
)
from sage.services.coordinator.core import CoordinatorCore
from sage.services.coordinator.grid import segment_clear
from sage.services.coordinator.nodes import memory_node
from sage.services.coordinator.observations import DetectionObservation, SimilarityObservation

RESOLUTION_M = 0.05


def room_grid(width_m: float, height_m: float, wall_cells: int = 2) -> np.ndarray:
    """A fully mapped rectangular room: free inside, walls of ``wall_cells`` around."""
    rows, cols = round(height_m / RESOLUTION_M), round(width_m / RESOLUTION_M)
    grid = np.zeros((rows, cols), dtype=np.int8)
    grid[:wall_cells, :] = grid[-wall_cells:, :] = 100
    grid[:, :wall_cells] = grid[:, -wall_cells:] = 100
    return grid


@dataclass
class ScriptedObject:
    xy: tuple[float, float]
    confidence: Callable[[ScriptedWorld], float]
    range_m: float = 4.0


@dataclass
class _Motion:
    command: GotoCommand | SpinCommand
    start_pose: tuple[float, float, float]
    start_s: float
    end_s: float
    fails: bool = False


@dataclass
class ScriptedWorld:
    core: CoordinatorCore
    grid: np.ndarray
    pose: tuple[float, float, float]
    objects: list[ScriptedObject] = field(default_factory=list)
    similarity: float = 0.3
    memory_nodes: list[tuple[int, tuple[float, float, float], float]] = field(default_factory=list)
    speed_m_s: float = 1.0
    turn_rad_s: float = 1.5
    arrival_yaw_offset_rad: float = 0.0
    fail_gotos: int = 0  # this many gotos fail 0.3 s after they were sent (no path), without moving
    now_s: float = 0.0
    step: int = 0
    commands: list[tuple[float, Command]] = field(default_factory=list)
    finished: list[tuple[float, str, str]] = field(default_factory=list)
    detections_sent: list[float] = field(default_factory=list)
    _motion: _Motion | None = None

    def __post_init__(self) -> None:
        self.geometry = GridGeometry(self.grid.shape[0], self.grid.shape[1], RESOLUTION_M, 0.0, 0.0)
        self.core.on_occupancy(self.grid, RESOLUTION_M, (0.0, 0.0))
        self.core.on_pose(*self.pose, self.now_s)

    def visible(self, obj: ScriptedObject) -> bool:
        x, y, yaw = self.pose
        dx, dy = obj.xy[0] - x, obj.xy[1] - y
        bearing = float(wrap_angle(math.atan2(dy, dx) - yaw))
        if math.hypot(dx, dy) > obj.range_m or abs(bearing) > math.radians(35.0):
            return False
        return bool(segment_clear(self.grid, self.geometry, np.array([x, y]), np.array(obj.xy), 0.3)[0])

    def _advance_motion(self) -> None:
        m = self._motion
        if m is None:
            return
        frac = 1.0 if m.end_s <= m.start_s else min(1.0, (self.now_s - m.start_s) / (m.end_s - m.start_s))
        x0, y0, yaw0 = m.start_pose
        if m.fails:
            if frac >= 1.0:
                self._motion = None
                self.finished.append((self.now_s, m.command.action_id, "failed"))
                self.core.on_action_result(m.command.action_id, "failed", "scripted: no path")
            return
        if isinstance(m.command, GotoCommand):
            gx, gy = m.command.x_m, m.command.y_m
            heading = math.atan2(gy - y0, gx - x0) if math.hypot(gx - x0, gy - y0) > 1e-9 else yaw0
            yaw = heading if frac < 1.0 else m.command.yaw_rad + self.arrival_yaw_offset_rad
            self.pose = (x0 + frac * (gx - x0), y0 + frac * (gy - y0), float(wrap_angle(yaw)))
        else:
            self.pose = (x0, y0, float(wrap_angle(yaw0 + frac * m.command.angle_rad)))
        if frac >= 1.0:
            self._motion = None
            self.finished.append((self.now_s, m.command.action_id, "succeeded"))
            self.core.on_pose(*self.pose, self.now_s)
            self.core.on_action_result(m.command.action_id, "succeeded", "scripted")

    def _execute(self, commands: list[Command]) -> None:
        for command in commands:
            self.commands.append((self.now_s, command))
            if isinstance(command, CancelCommand):
                if self._motion is not None and self._motion.command.action_id == command.action_id:
                    self._motion = None
            elif isinstance(command, GotoCommand) and self.fail_gotos > 0:
                self.fail_gotos -= 1
                self._motion = _Motion(command, self.pose, self.now_s, self.now_s + 0.3, fails=True)
            elif isinstance(command, GotoCommand):
                distance = math.hypot(command.x_m - self.pose[0], command.y_m - self.pose[1])
                self._motion = _Motion(
                    command, self.pose, self.now_s, self.now_s + distance / self.speed_m_s + 0.1
                )
            elif isinstance(command, SpinCommand):
                duration = abs(command.angle_rad) / self.turn_rad_s + 0.1
                self._motion = _Motion(command, self.pose, self.now_s, self.now_s + duration)
            elif isinstance(command, MemoryQueryCommand) and self.core.world.alive["memory"]:
                self.core.on_memory_nodes([memory_node(*n) for n in self.memory_nodes], self.now_s)

    def advance(self, dt_s: float = 0.1) -> list[Command]:
        """One 10 Hz step: move, sense, tick, execute; returns the commands of this tick."""
        self.step += 1
        self.now_s = round(self.step * dt_s, 6)
        self._advance_motion()
        self.core.on_pose(*self.pose, self.now_s)
        if self.core.world.alive["scorer"]:
            n = 1 if self.core._bb is None else len(self.core._bb.task.prompts)
            self.core.on_similarity(
                SimilarityObservation.facing(np.full(n, self.similarity), *self.pose, self.now_s)
            )
        if self.step % 3 == 0 and self.core.world.alive["detector"]:
            seen = [
                DetectionObservation(i, (o.xy[0], o.xy[1], 0.5), o.confidence(self))
                for i, o in enumerate(self.objects)
                if self.visible(o)
            ]
            if seen:
                self.core.on_detections(seen, self.now_s)
                self.detections_sent.append(self.now_s)
        commands = self.core.tick(self.now_s)
        self._execute(commands)
        return commands

    def run_until(self, predicate: Callable[[ScriptedWorld], bool], max_s: float) -> bool:
        while self.now_s < max_s:
            self.advance()
            if predicate(self):
                return True
        return False

    def of_type(self, kind: type) -> list[tuple[float, Command]]:
        return [(t, c) for t, c in self.commands if isinstance(c, kind)]


class Harness:
    """What the ``harness`` fixture hands to tests (test modules cannot import conftest directly)."""

    room = staticmethod(room_grid)

    @staticmethod
    def world(
        core: CoordinatorCore, grid: np.ndarray, pose: tuple[float, float, float], **kwargs: object
    ) -> ScriptedWorld:
        return ScriptedWorld(core, grid, pose, **kwargs)  # type: ignore[arg-type]

    @staticmethod
    def obj(
        xy: tuple[float, float], confidence: Callable[[ScriptedWorld], float], range_m: float = 4.0
    ) -> ScriptedObject:
        return ScriptedObject(xy, confidence, range_m)


@pytest.fixture
def harness() -> type[Harness]:
    return Harness
