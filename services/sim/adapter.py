"""Zenoh adapter of the simulator: sensors out, navigation requests in, in real time (``sage run sim``).

A step loop advances the core by ``time_scale / step_rate_hz`` of sim time per tick, so sim time runs
at most ``time_scale`` times faster than the wall clock, and slower while the pacer holds it: sim time
never leads the scorer's and detector's newest results by more than ``pacing.max_lead_s``
(:mod:`.clock`), so a loaded machine slows the robot down instead of blinding it. Camera frames, the
SLAM map and the base pose are published at their configured sim-time rates; every stamp is sim
time. ``nav/goto`` and ``nav/spin`` start an action and reply when it ends, like Nav2's action
servers; a new request preempts the running one, whose reply then says ``canceled``.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections.abc import Callable
from typing import ClassVar, Literal

from pydantic import Field, model_validator

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, SageError
from sage.common.frame_compression import compress_rgbd
from sage.common.scene import MeshData, Scene, load_meshes, load_scene, mesh_files
from sage.common.schemas import (
    Ack,
    CameraIntrinsics,
    Header,
    Message,
    NavCancel,
    NavGoal,
    NavResult,
    NavSpin,
    OccupancyGrid,
    Pose,
    PoseStamped,
    RGBDFrame,
    SimTruthMsg,
)
from sage.common.service import Service
from sage.common.stamps import check_not_ahead
from sage.services.sim.clock import ClockPacer, PacingConfig, SimTimer
from sage.services.sim.config import SimConfig
from sage.services.sim.core import SimCore

log = logging.getLogger(__name__)


class SimServiceConfig(ServiceSettings):
    """The simulator service: which scene, how fast, and the simulator's own parameters."""

    sim: SimConfig = Field(default_factory=SimConfig)
    scene_dir: str | None = Field(
        default=None, description="scene directory; None: `sage run sim` generates the home of scene_seed"
    )
    scene_seed: int = Field(
        default=0, ge=0, description="seed of the home `sage run sim` generates when scene_dir is None"
    )
    seed: int = Field(default=0, ge=0, description="seed of the start pose and the sensor noise")
    time_scale: float = Field(
        default=1.0, gt=0.0, le=50.0, description="sim seconds per wall second, at most (see pacing)"
    )
    pacing: PacingConfig = Field(default_factory=PacingConfig)
    step_rate_hz: float = Field(
        default=20.0, gt=0.0, le=1000.0, description="motion integration ticks per wall second"
    )
    pose_rate_hz: float = Field(
        default=10.0, gt=0.0, le=1000.0, description="base pose publications per sim second"
    )
    publish_truth: bool = Field(
        default=True, description="attach instance ids for the sim perception backends"
    )
    compressed_rate_hz: float = Field(
        default=0.0,
        ge=0.0,
        le=100.0,
        description="also publish sensors/rgbd_compressed (lossless depth) this often per sim second, for a remote memory; 0: off",
    )
    compressed_rgb_codec: Literal["png", "jpeg", "raw"] = "png"
    nav_poll_s: float = Field(
        default=0.02, gt=0.0, le=1.0, description="how often a pending nav request checks its action"
    )

    @model_validator(mode="after")
    def _lead_covers_frames(self) -> SimServiceConfig:
        """A consumer can only catch up to the newest frame, so the lead must span a few of them."""
        period = 1.0 / self.sim.camera.rate_hz
        if self.pacing.follow and self.pacing.max_lead_s < 2.0 * period:
            raise ValueError(
                f"pacing.max_lead_s is {self.pacing.max_lead_s} s but frames come every {period:.3g} s of sim "
                "time: it must be at least two frame periods, or the clock would wait for a frame it has "
                "not rendered (raise it, or set pacing.follow to [] to run on the wall clock alone)"
            )
        return self


class SimService(Service[SimServiceConfig]):
    """Simulates the scene in ``scene_dir``; scene generation belongs to the top layer (:meth:`load_scene`)."""

    name: ClassVar[str] = "sim"
    config_model: ClassVar[type[ServiceSettings]] = SimServiceConfig

    def load_scene(self) -> tuple[Scene, dict[str, MeshData] | None]:
        """The scene to simulate and its meshes (None: it has no mesh parts).

        This service only reads scene directories; ``sage run sim`` registers a subclass
        (``sage.scenes.service``) that generates the home of ``scene_seed`` when ``scene_dir`` is None.
        """
        scene_dir = self.config.scene_dir
        if not scene_dir:
            raise SageError(
                ErrorCode.INVALID,
                "sim: no scene_dir; set one, or start the service with `sage run sim`, which generates the "
                "home of scene_seed",
            )
        scene = load_scene(scene_dir)
        return scene, load_meshes(scene, scene_dir) if mesh_files(scene) else None

    def on_configure(self) -> None:
        cfg = self.config
        scene, meshes = self.load_scene()
        self.core = SimCore(scene, cfg.sim, cfg.seed, meshes)
        self._lock = threading.Lock()
        cam = cfg.sim.camera
        self._intrinsics = CameraIntrinsics.from_K(self.core.K, cam.width_px, cam.height_px)
        self._seq = {"rgbd": 0, "occupancy": 0, "pose": 0}
        ports = self.ports
        self._pub_rgbd = ports.publisher("rgbd")
        self._pub_compressed = ports.publisher("compressed")
        self._last_compressed_s = -math.inf
        self._pub_map = ports.publisher("occupancy")
        self._pub_pose = ports.publisher("pose")
        ports.serve("goto", self._goto)
        ports.serve("spin", self._spin)
        ports.serve("cancel", self._cancel)
        self._requests: dict[str, int] = {}
        self._pacer = ClockPacer(cfg.pacing)
        for stream in cfg.pacing.follow:
            ports.subscribe_configured(stream, functools.partial(self._on_followed, stream))
            self._count_held(stream, 0.0)  # exported from the start, so dashboards see a zero
        self._held_by: list[str] = []
        publish_rates = {
            "camera": cfg.sim.camera.rate_hz,
            "map": cfg.sim.mapping.publish_rate_hz,
            "pose": cfg.pose_rate_hz,
        }
        self._timers = {name: SimTimer(rate) for name, rate in publish_rates.items()}
        log.info("sim: scene %s (%.0f m2, %d objects)", scene.name, scene.area_m2, len(scene.objects))

    def on_activate(self) -> None:
        self.add_loop("step", self.config.step_rate_hz, self._step)

    def health_detail(self) -> dict[str, object]:
        return {
            "scene": self.core.scene.name,
            "sim_time_s": round(self.core.time_s, 2),
            "time_scale": self.config.time_scale,
            "clock_held_by": self._held_by,
        }

    def _header(self, stream: str) -> Header:
        self._seq[stream] += 1
        return Header(
            robot_id=self.config.robot_id, frame_id="map", stamp_s=self.core.time_s, seq=self._seq[stream]
        )

    # -- loops -----------------------------------------------------------------------------------------
    def _count_held(self, stream: str, steps: float) -> None:
        self.metrics.count(
            "sage_sim_clock_held_steps_total",
            "steps the sim clock held because a followed stream lagged",
            steps,
            stream=stream,
        )

    def _on_followed(self, stream: str, msg: Message) -> None:
        header = getattr(msg, "header", None)
        if not isinstance(header, Header):
            raise SageError(ErrorCode.INVALID, f"{msg.SCHEMA} on {stream} has no header to pace the clock by")
        with self._lock:  # a result for a frame not yet rendered is a forgery: refused and counted
            stamp = check_not_ahead(
                header.stamp_s, self.core.time_s, self.config.stamps.max_skew_s, f"{stream} stamp"
            )
            self._pacer.observe(stream, stamp, time.monotonic())

    def _step(self) -> None:
        """Advance the clock unless the pacer holds it, then publish each stream whose sim-time period passed.

        Rendering on this thread is deliberate: while a frame renders the clock stands still, so frames
        come at their sim-time rate however slow the CPU is, as in the synchronous runner.
        """
        with self._lock:
            self._held_by = self._pacer.holding(self.core.time_s, time.monotonic())
            for stream in self._held_by:
                self._count_held(stream, 1.0)
            if self._held_by:
                return
            with self.metrics.stage("step"):
                self.core.step(self.config.time_scale / self.config.step_rate_hz)
            now = self.core.time_s
            due = {name for name, timer in self._timers.items() if timer.due(now)}
        self.metrics.set_gauge("sage_sim_time_seconds", "simulated time since the sim started", now)
        if "pose" in due:
            self._publish_pose()
        if "camera" in due:
            self._publish_frame()
        if "map" in due:
            self._publish_map()

    def _publish_frame(self) -> None:
        with self._lock, self.metrics.stage("render"):
            obs = self.core.render_rgbd()
            header = self._header("rgbd")
        truth = (
            SimTruthMsg(instance_ids=obs.instance_ids, categories=obs.categories, room_type=obs.room_type)
            if self.config.publish_truth
            else None
        )
        frame = RGBDFrame(
            header=header,
            intrinsics=self._intrinsics,
            camera_pose=Pose.from_matrix(obs.T_map_cam),
            rgb=obs.rgb,
            depth=obs.depth,
            truth=truth,
        )
        with self.metrics.stage("publish_rgbd"):
            self._pub_rgbd(frame)
        rate = self.config.compressed_rate_hz
        if rate > 0 and header.stamp_s - self._last_compressed_s >= 1.0 / rate - 1e-9:
            self._last_compressed_s = header.stamp_s
            with self.metrics.stage("compress_rgbd"):
                self._pub_compressed(compress_rgbd(frame, self.config.compressed_rgb_codec))

    def _publish_map(self) -> None:
        with self._lock, self.metrics.stage("map"):
            occ = self.core.occupancy()
            header = self._header("occupancy")
        self._pub_map(
            OccupancyGrid(
                header=header, resolution_m=occ.resolution_m, origin_xy=occ.origin_xy, data=occ.grid
            )
        )

    def _publish_pose(self) -> None:
        with self._lock:
            x, y, yaw = self.core.base_pose()
            header = self._header("pose")
        self._pub_pose(PoseStamped(header=header, pose=Pose.from_xy_yaw(x, y, yaw)))

    # -- navigation ------------------------------------------------------------------------------------
    def _goto(self, goal: NavGoal) -> NavResult:
        return self._run_action(
            goal.request_id, lambda: self.core.goto(goal.x, goal.y, goal.yaw, goal.timeout_s)
        )

    def _spin(self, spin: NavSpin) -> NavResult:
        return self._run_action(spin.request_id, lambda: self.core.spin(spin.angle_rad, spin.timeout_s))

    def _cancel(self, request: NavCancel) -> Ack:
        """Cancel the action a request started (its pending reply then says ``canceled``)."""
        with self._lock:
            action = self._requests.get(request.request_id)
            if action is None:
                return Ack(ok=False, message=f"no running action for request {request.request_id!r}")
            self.core.cancel(action)
        return Ack(message=f"request {request.request_id} canceled")

    def _run_action(self, request_id: str, start: Callable[[], int]) -> NavResult:
        """Start an action (a new one preempts the old), then wait for its end and reply with it."""
        with self._lock:
            try:
                action = start()
            except ValueError as exc:
                raise SageError(ErrorCode.BAD_REQUEST, str(exc)) from exc
            if request_id:
                self._requests[request_id] = action
        while True:
            with self._lock:
                status = self.core.action_status(action)
                pose = self.core.base_pose()
            if status.done:
                break
            if self.stopping:
                with self._lock:
                    status = self.core.cancel(action)
                break
            time.sleep(self.config.nav_poll_s)
        if request_id:
            with self._lock:
                self._requests.pop(request_id, None)
        return NavResult(
            state="failed" if status.state == "running" else status.state,
            reason=status.reason or status.message,
            path_length_m=status.path_length_m,
            final_pose=Pose.from_xy_yaw(*pose),
        )
