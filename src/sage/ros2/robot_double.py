"""The ROS 2 robot double: the built-in simulator, seen from Zenoh as a ROS 2 robot with Nav2 (``sage run robot-double``).

It drives the same :class:`~sage.services.sim.core.SimCore`, clock pacing and scene loading as the
simulator service, but speaks ROS 2 instead of SAGE's keys: colour and depth images, ``CameraInfo``,
``/tf`` and ``/tf_static``, ``/map``, ``/odom`` and ``/clock`` through
:class:`~sage.common.ros2.node.Ros2Node` (rmw_zenoh's or zenoh-bridge-ros2dds's keys, CDR payloads),
and Nav2's ``navigate_to_pose`` and ``spin`` actions (:mod:`sage.ros2.nav2_actions`). What the bridge
(``sage run ros2-bridge``) turns into SAGE's streams is therefore exactly what a real robot would
send, which is what the double is for: the whole ROS 2 path, tested without a robot.

Stamps are sim time, as on a robot running with ``use_sim_time`` (``/clock`` carries it). For the
simulator's perception sensor models, which need to know what each pixel shows, the double also
publishes an instance-segmentation image (``32SC1``) and its labels (``std_msgs/String`` JSON), the way
Isaac Sim does; a real robot sends neither (``publish_truth: false`` here).
"""

from __future__ import annotations

import logging
import math
from typing import ClassVar

from sage.common.config import ServiceSettings
from sage.common.ros2.node import Ros2Node
from sage.common.scene import MeshData, Scene
from sage.ros2 import messages
from sage.ros2.config import TOPIC_TYPES, TRUTH_TOPICS, RobotDoubleConfig
from sage.ros2.nav2_actions import Nav2Actions
from sage.scenes.generator import generate_scene
from sage.services.sim.paced import PacedSimulation

log = logging.getLogger(__name__)


class RobotDouble(PacedSimulation[RobotDoubleConfig]):
    """The simulator behind a ROS 2 face: topics out, Nav2 actions in."""

    name: ClassVar[str] = "robot-double"
    config_model: ClassVar[type[ServiceSettings]] = RobotDoubleConfig

    def load_scene(self) -> tuple[Scene, dict[str, MeshData] | None]:
        """The scene in ``scene_dir`` with its meshes, else the generated home of ``scene_seed``."""
        if self.config.scene_dir:
            return super().load_scene()
        return generate_scene(self.config.scene_seed), None

    def on_configure(self) -> None:
        cfg = self.config
        rates = {
            "camera": cfg.sim.camera.rate_hz,
            "map": cfg.sim.mapping.publish_rate_hz,
            "pose": cfg.pose_rate_hz,
            "tf_static": 1.0 / cfg.tf_static_period_s,
        }
        scene = self.start_simulation(rates, self._publish_due_streams)
        link = cfg.ros
        assert self.session is not None
        self.node = Ros2Node(self.session, link.keys(), link.node_name)
        topics = cfg.topics.model_dump()
        wanted = [t for t in TOPIC_TYPES if cfg.publish_truth or t not in TRUTH_TOPICS]
        self._pub = {t: self.node.publisher(topics[t], TOPIC_TYPES[t]) for t in wanted}
        self.nav = Nav2Actions(self.node, self.core, self._lock, cfg, lambda: self.stopping)
        self._last_pose: tuple[float, float, float, float] | None = None  # (t, x, y, yaw)
        self._T_base_cam = self.core.camera_pose((0.0, 0.0, 0.0))
        log.info(
            "robot double: scene %s (%.0f m2, %d objects), ROS 2 over %s, domain %d, namespace %r",
            scene.name,
            scene.area_m2,
            len(scene.objects),
            link.convention,
            link.domain_id,
            link.namespace or "/",
        )

    def cleanup(self) -> None:
        node = getattr(self, "node", None)
        if node is not None:  # goals still running end CANCELED (``stopping``) before the node goes
            for server in self.nav.servers:
                server.close()
            node.close()
        super().cleanup()

    def health_detail(self) -> dict[str, object]:
        ros = self.config.ros
        return {**super().health_detail(), "ros": f"{ros.convention} domain {ros.domain_id}"}

    def _publish_due_streams(self, now: float, due: set[str]) -> None:
        with self._lock:
            pose = self.core.base_pose()
        self._pub["clock"].publish(messages.clock(now))
        if "tf_static" in due:
            self._pub["tf_static"].publish(messages.static_tf(now, self._T_base_cam, self.config.frames))
        if "pose" in due:
            self._publish_pose(now, pose)
        if "camera" in due:
            self._publish_frame()
        if "map" in due:
            self._publish_map()

    # -- streams ---------------------------------------------------------------------------------------
    def _publish_pose(self, now: float, pose: tuple[float, float, float]) -> None:
        frames = self.config.frames
        velocity = (0.0, 0.0)
        if self._last_pose is not None and now > self._last_pose[0]:
            t0, x0, y0, yaw0 = self._last_pose
            dt = now - t0
            heading = (math.cos(pose[2]), math.sin(pose[2]))
            v = ((pose[0] - x0) * heading[0] + (pose[1] - y0) * heading[1]) / dt
            velocity = (v, math.remainder(pose[2] - yaw0, 2.0 * math.pi) / dt)
        self._last_pose = (now, *pose)
        self._pub["tf"].publish(messages.dynamic_tf(now, pose, frames))
        self._pub["odom"].publish(messages.odometry(now, pose, velocity, frames))

    def _publish_frame(self) -> None:
        cfg = self.config
        with self._lock, self.metrics.stage("render"):
            obs = self.core.render_rgbd()
        camera = cfg.frames.camera
        height, width = obs.rgb.shape[:2]
        with self.metrics.stage("publish_rgbd"):
            self._pub["color"].publish(messages.color_image(obs.stamp_s, camera, obs.rgb))
            self._pub["depth"].publish(
                messages.depth_image(obs.stamp_s, camera, obs.depth, cfg.depth_encoding)
            )
            self._pub["color_info"].publish(messages.camera_info(obs.stamp_s, camera, obs.K, width, height))
            if cfg.publish_truth:
                ids = obs.instance_ids.astype("<i4", copy=False)
                self._pub["instance_ids"].publish(messages.image(obs.stamp_s, camera, ids, "32SC1"))
                self._pub["instance_labels"].publish(
                    messages.instance_labels(obs.stamp_s, obs.categories, obs.room_type)
                )

    def _publish_map(self) -> None:
        with self._lock, self.metrics.stage("map"):
            occ = self.core.occupancy()
        self._pub["map"].publish(
            messages.occupancy_grid(
                occ.stamp_s, self.config.frames.map, occ.grid, occ.resolution_m, occ.origin_xy
            )
        )
