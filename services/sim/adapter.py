"""Zenoh adapter of the simulator: sensors out, navigation requests in, in real time (``sage run sim``).

The step loop and its pacing are :mod:`.paced`'s (shared with the ROS 2 robot double): sim time runs
at most ``time_scale`` times faster than the wall clock and never leads the scorer's and detector's
newest results by more than ``pacing.max_lead_s``. Camera frames, the SLAM map and the base pose are
published at their configured sim-time rates; every stamp is sim time. ``nav/goto`` and ``nav/spin`` start an action and reply when it ends, like Nav2's action
servers; a new request preempts the running one, whose reply then says ``canceled``.

With ``fleet.robots`` one process simulates several robots in one home on one clock
(:mod:`.fleet`): each robot's frames, map and pose go out on its own ``sage/<robot>/...`` keys with
its own header robot id and sequence numbers, and each answers its own ``nav/*`` requests
(:class:`SimRobot`). With none it serves its ``robot_id`` alone, as a single robot.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from typing import ClassVar, Literal

from pydantic import Field

from sage.common.config import ServiceSettings
from sage.common.errors import ErrorCode, SageError
from sage.common.frame_compression import compress_rgbd
from sage.common.ports import Ports
from sage.common.schemas import (
    Ack,
    CameraIntrinsics,
    Header,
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
from sage.services.sim.config import FleetConfig
from sage.services.sim.core import SimCore
from sage.services.sim.paced import PacedSimulation, SimRunSettings

log = logging.getLogger(__name__)


class SimServiceConfig(SimRunSettings):
    """The simulator service: which scene, how fast, the simulator's own parameters, what it publishes."""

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
    fleet: FleetConfig = Field(default_factory=FleetConfig)


class SimService(PacedSimulation[SimServiceConfig]):
    """Simulates the scene in ``scene_dir``; scene generation belongs to the top layer (:meth:`load_scene`)."""

    name: ClassVar[str] = "sim"
    config_model: ClassVar[type[ServiceSettings]] = SimServiceConfig

    def fleet_settings(self) -> FleetConfig:
        return self.config.fleet

    def on_configure(self) -> None:
        cfg = self.config
        rates = {
            "camera": cfg.sim.camera.rate_hz,
            "map": cfg.sim.mapping.publish_rate_hz,
            "pose": cfg.pose_rate_hz,
        }
        scene = self.start_simulation(rates, self._publish_due_streams)
        cam = cfg.sim.camera
        intrinsics = CameraIntrinsics.from_K(self.core.K, cam.width_px, cam.height_px)
        self._robots = [
            SimRobot(self, robot, core, self.robot_ports(robot), intrinsics)
            for robot, core in self.fleet.robots.items()
        ]
        log.info(
            "sim: scene %s (%.0f m2, %d objects), robots %s",
            scene.name,
            scene.area_m2,
            len(scene.objects),
            ", ".join(self.fleet.robots),
        )

    def _publish_due_streams(self, _now_s: float, due: set[str]) -> None:
        for robot in self._robots:
            if "pose" in due:
                robot.publish_pose()
            if "camera" in due:
                robot.publish_frame()
            if "map" in due:
                robot.publish_map()


class SimRobot:
    """One simulated robot's side of the service: its streams out and its navigation requests in."""

    def __init__(
        self, service: SimService, robot: str, core: SimCore, ports: Ports, intrinsics: CameraIntrinsics
    ) -> None:
        self.robot = robot
        self.core = core
        self._service = service
        self._config = service.config
        self._lock = service._lock
        self._metrics = service.metrics
        self._intrinsics = intrinsics
        self._seq = {"rgbd": 0, "occupancy": 0, "pose": 0}
        self._pub_rgbd = ports.publisher("rgbd")
        self._pub_compressed = ports.publisher("compressed")
        self._last_compressed_s = -math.inf
        self._pub_map = ports.publisher("occupancy")
        self._pub_pose = ports.publisher("pose")
        ports.serve("goto", self._goto)
        ports.serve("spin", self._spin)
        ports.serve("cancel", self._cancel)
        self._requests: dict[str, int] = {}

    def _header(self, stream: str) -> Header:
        self._seq[stream] += 1
        return Header(robot_id=self.robot, frame_id="map", stamp_s=self.core.time_s, seq=self._seq[stream])

    # -- streams ---------------------------------------------------------------------------------------
    def publish_frame(self) -> None:
        with self._lock, self._metrics.stage("render"):
            obs = self.core.render_rgbd()
            header = self._header("rgbd")
        truth = (
            SimTruthMsg(instance_ids=obs.instance_ids, categories=obs.categories, room_type=obs.room_type)
            if self._config.publish_truth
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
        with self._metrics.stage("publish_rgbd"):
            self._pub_rgbd(frame)
        rate = self._config.compressed_rate_hz
        if rate > 0 and header.stamp_s - self._last_compressed_s >= 1.0 / rate - 1e-9:
            self._last_compressed_s = header.stamp_s
            with self._metrics.stage("compress_rgbd"):
                self._pub_compressed(compress_rgbd(frame, self._config.compressed_rgb_codec))

    def publish_map(self) -> None:
        with self._lock, self._metrics.stage("map"):
            occ = self.core.occupancy()
            header = self._header("occupancy")
        self._pub_map(
            OccupancyGrid(
                header=header, resolution_m=occ.resolution_m, origin_xy=occ.origin_xy, data=occ.grid
            )
        )

    def publish_pose(self) -> None:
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
            if self._service.stopping:
                with self._lock:
                    status = self.core.cancel(action)
                break
            time.sleep(self._config.nav_poll_s)
        if request_id:
            with self._lock:
                self._requests.pop(request_id, None)
        return NavResult(
            state="failed" if status.state == "running" else status.state,
            reason=status.reason or status.message,
            path_length_m=status.path_length_m,
            final_pose=Pose.from_xy_yaw(*pose),
        )
