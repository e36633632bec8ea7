"""The simulator run in real time, paced by its consumers: what the sim service and the ROS 2 robot double share.

Both processes drive a :class:`~sage.services.sim.core.SimCore` from a step loop that advances sim
time by ``time_scale / step_rate_hz`` per tick, unless the pacer holds the clock because a followed
stream (the scorer's, the detector's results) lags by more than ``pacing.max_lead_s`` (:mod:`.clock`):
a loaded machine then slows the robot down instead of blinding it. What each publishes when a stream
falls due differs (SAGE messages, or ROS 2 ones), so a subclass names its streams' sim-time rates and
the function that publishes them (:meth:`PacedSimulation.start_simulation`).

The core is a :class:`~sage.services.sim.fleet.SimFleet`: one robot (the service's ``robot_id``)
unless :meth:`PacedSimulation.fleet_settings` lists several, which then share the home and the clock.
Each robot's followed streams are read on its own keys, and the clock holds while any robot's lag.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable
from typing import TypeVar

from pydantic import Field, model_validator

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, SageError
from sage.common.ports import Ports
from sage.common.scene import MeshData, Scene, load_meshes, load_scene, mesh_files
from sage.common.schemas import Header, Message
from sage.common.service import Service
from sage.common.stamps import check_not_ahead
from sage.services.sim.clock import ClockPacer, PacingConfig, SimTimer
from sage.services.sim.config import FleetConfig, SimConfig
from sage.services.sim.fleet import SimFleet


class SimRunSettings(ServiceSettings):
    """Which scene, how fast, and the simulator's own parameters: every real-time run of the simulator."""

    sim: SimConfig = Field(default_factory=SimConfig)
    scene_dir: str | None = Field(
        default=None,
        description="scene directory; None: the home of scene_seed, generated (`sage run sim`, "
        "`sage run robot-double`)",
    )
    scene_seed: int = Field(default=0, ge=0, description="seed of the home generated when scene_dir is None")
    seed: int = Field(default=0, ge=0, description="seed of the start pose and the sensor noise")
    time_scale: float = Field(
        default=1.0, gt=0.0, le=50.0, description="sim seconds per wall second, at most (see pacing)"
    )
    pacing: PacingConfig = Field(default_factory=PacingConfig)
    step_rate_hz: float = Field(
        default=20.0, gt=0.0, le=1000.0, description="motion integration ticks per wall second"
    )

    @model_validator(mode="after")
    def _lead_covers_frames(self) -> SimRunSettings:
        """A consumer can only catch up to the newest frame, so the lead must span a few of them."""
        period = 1.0 / self.sim.camera.rate_hz
        if self.pacing.follow and self.pacing.max_lead_s < 2.0 * period:
            raise ValueError(
                f"pacing.max_lead_s is {self.pacing.max_lead_s} s but frames come every {period:.3g} s of sim "
                "time: it must be at least two frame periods, or the clock would wait for a frame it has "
                "not rendered (raise it, or set pacing.follow to [] to run on the wall clock alone)"
            )
        return self


S = TypeVar("S", bound=SimRunSettings)


class PacedSimulation(Service[S]):
    """A service that runs the sim core on its step loop; subclasses publish what falls due."""

    def load_scene(self) -> tuple[Scene, dict[str, MeshData] | None]:
        """The scene to simulate and its meshes (None: it has no mesh parts).

        Services only read scene directories; the subclasses registered in the top layer
        (``sage.scenes.service``, ``sage.ros2``) generate the home of ``scene_seed`` when ``scene_dir``
        is None.
        """
        scene_dir = self.config.scene_dir
        if not scene_dir:
            raise SageError(
                ErrorCode.INVALID,
                f"{self.name}: no scene_dir; set one, or start the service with `sage run {self.name}`, "
                "which generates the home of scene_seed",
            )
        scene = load_scene(scene_dir)
        return scene, load_meshes(scene, scene_dir) if mesh_files(scene) else None

    def fleet_settings(self) -> FleetConfig:
        """The robots this simulator serves and how they meet; the default: its ``robot_id`` alone."""
        return FleetConfig()

    def served_robots(self) -> tuple[str, ...]:
        return tuple(self.fleet_settings().robots) or (self.config.robot_id,)

    def robot_ports(self, robot: str) -> Ports:
        """Robot ``robot``'s ports: under ``sage/<robot>/...``."""
        return self.ports if robot == self.config.robot_id else self.ports.for_robot(robot)

    def start_simulation(
        self, rates_hz: dict[str, float], publish_due: Callable[[float, set[str]], None]
    ) -> Scene:
        """Build the core on the scene and a pacer on each robot's followed streams.

        ``rates_hz``: each stream's sim-time publication rate; after each step ``publish_due(now_s,
        names)`` is called on the step thread, lock released, with the streams whose period passed.
        ``self.core`` is the first robot's core (the only one's, unless a fleet is configured).
        """
        cfg = self.config
        scene, meshes = self.load_scene()
        robots = self.served_robots()
        try:
            self.fleet = SimFleet(scene, cfg.sim, cfg.seed, robots, self.fleet_settings(), meshes)
        except ValueError as exc:
            raise SageError(ErrorCode.INVALID, f"{self.name}: {exc}") from exc
        self.core = self.fleet.robots[robots[0]]
        self._lock = threading.Lock()
        self._pacers = {robot: ClockPacer(cfg.pacing) for robot in robots}
        for robot in robots:
            for stream in cfg.pacing.follow:
                self.robot_ports(robot).subscribe_configured(
                    stream, functools.partial(self._on_followed, robot, stream)
                )
                self._count_held(self._stream_label(robot, stream), 0.0)  # dashboards see a zero
        self._held_by: list[str] = []
        self._timers = {name: SimTimer(rate) for name, rate in rates_hz.items()}
        self._publish_due = publish_due
        return scene

    def on_activate(self) -> None:
        self.add_loop("step", self.config.step_rate_hz, self._step)

    def health_detail(self) -> dict[str, object]:
        return {
            "scene": self.core.scene.name,
            "robots": list(self.fleet.robots),
            "sim_time_s": round(self.fleet.time_s, 2),
            "time_scale": self.config.time_scale,
            "clock_held_by": self._held_by,
        }

    def _stream_label(self, robot: str, stream: str) -> str:
        """A followed stream as health and metrics name it: ``robot/stream`` in a fleet."""
        return stream if len(self._pacers) == 1 else f"{robot}/{stream}"

    def _count_held(self, stream: str, steps: float) -> None:
        self.metrics.count(
            "sage_sim_clock_held_steps_total",
            "steps the sim clock held because a followed stream lagged",
            steps,
            stream=stream,
        )

    def _on_followed(self, robot: str, stream: str, msg: Message) -> None:
        header = getattr(msg, "header", None)
        label = self._stream_label(robot, stream)
        if not isinstance(header, Header):
            raise SageError(ErrorCode.INVALID, f"{msg.SCHEMA} on {label} has no header to pace the clock by")
        with self._lock:  # a result for a frame not yet rendered is a forgery: refused and counted
            stamp = check_not_ahead(
                header.stamp_s, self.fleet.time_s, self.config.stamps.max_skew_s, f"{label} stamp"
            )
            self._pacers[robot].observe(stream, stamp, time.monotonic())

    def _step(self) -> None:
        """Advance the clock unless the pacer holds it, then publish each stream whose sim-time period passed.

        Rendering on this thread is deliberate: while a frame renders the clock stands still, so frames
        come at their sim-time rate however slow the CPU is, as in the synchronous runner.
        """
        with self._lock:
            wall_s = time.monotonic()
            self._held_by = [
                self._stream_label(robot, stream)
                for robot, pacer in self._pacers.items()
                for stream in pacer.holding(self.fleet.time_s, wall_s)
            ]
            for stream in self._held_by:
                self._count_held(stream, 1.0)
            if self._held_by:
                return
            with self.metrics.stage("step"):
                self.fleet.step(self.config.time_scale / self.config.step_rate_hz)
            now = self.fleet.time_s
            due = {name for name, timer in self._timers.items() if timer.due(now)}
        self.metrics.set_gauge("sage_sim_time_seconds", "simulated time since the sim started", now)
        self._publish_due(now, due)
