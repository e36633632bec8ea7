"""The bridge's core: ROS messages in, our RGB-D frames, base poses and occupancy grids out (no Zenoh).

Subscriber callbacks only queue messages (:meth:`BridgeCore.add_image` and friends, or add TF, which
is cheap); conversion happens on the adapter's loops (:meth:`frames`, :meth:`base_pose`,
:meth:`occupancy`), so a slow conversion never blocks a Zenoh thread and messages dropped by the
synchronisation are never converted. Each refused message is reported once through ``reject``
(stream, metrics label, one-line reason) and the core carries on.

A frame's camera pose is TF's ``map <- camera`` at the colour image's stamp. When TF has not reached
that stamp yet (images often arrive before the odometry transform of their instant), the frame waits
up to ``sync.tf_wait_s`` for it.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from pydantic import ValidationError

from sage.common.ros2.types import stamp_to_s
from sage.common.schemas import Header, OccupancyGrid, Pose, PoseStamped, RGBDFrame, SimTruthMsg
from sage.services.ros2_bridge.camera_info import camera_info_to_intrinsics
from sage.services.ros2_bridge.config import Ros2BridgeConfig
from sage.services.ros2_bridge.images import compressed_to_rgb, image_to_depth, image_to_rgb
from sage.services.ros2_bridge.maps import add_tf_message, occupancy_from_ros, odometry_base_pose
from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.rigid import Rigid
from sage.services.ros2_bridge.sync import FrameSync, Matched, Stamped
from sage.services.ros2_bridge.tf_buffer import TfBuffer, TfExtrapolationError, TfLookupError, frame_name
from sage.services.ros2_bridge.truth import Labels, image_to_instance_ids, parse_labels

log = logging.getLogger(__name__)

Reject = Callable[[str, str, str], None]
"""(stream, metrics label, one-line reason) of a refused message."""
Drop = Callable[[str, str], None]
"""(stream, reason) of a message the synchronisation dropped unmatched."""

OUR_MAP_FRAME = "map"
"""The frame id of everything we publish: our map frame is the robot's ``frames.map``."""


class BridgeCore:
    """TF buffer, synchronisation and conversions of one robot; thread-safe."""

    def __init__(self, config: Ros2BridgeConfig, reject: Reject, drop: Drop) -> None:
        self.config = config
        self._reject = reject
        self._drop = drop
        tf = config.tf
        self.tf = TfBuffer(tf.cache_s, tf.extrapolation_s, tf.max_frames)
        self._lock = threading.Lock()
        partners = ("depth", "instance_ids", "instance_labels") if config.truth else ("depth",)
        self.sync = FrameSync(config.sync.slop_s, config.sync.queue_size, self._dropped, partners)
        self._waiting: list[tuple[Matched, float]] = []
        self._seq = {"rgbd": 0, "pose": 0, "occupancy": 0}
        self._odom_pose: tuple[float, Rigid] | None = None
        self._last_pose_stamp = -1.0
        self._map_msg: Any = None
        self._warned_distortion = False
        self.dropped: dict[str, int] = {}

    def _dropped(self, stream: str, reason: str) -> None:
        key = f"{stream}:{reason}"
        self.dropped[key] = self.dropped.get(key, 0) + 1
        self._drop(stream, reason)

    def _header(self, stream: str, stamp_s: float) -> Header:
        self._seq[stream] += 1
        return Header(
            robot_id=self.config.robot_id, frame_id=OUR_MAP_FRAME, stamp_s=stamp_s, seq=self._seq[stream]
        )

    # -- in (subscriber threads) -----------------------------------------------------------------------
    def add_image(self, stream: str, msg: Any) -> None:
        """Queue a colour (raw or compressed), depth, camera info or instance-id message by its stamp."""
        stamp = stamp_to_s(msg.header.stamp)
        with self._lock:
            self.sync.add(
                "color" if stream == "compressed" else stream, Stamped(stamp, time.monotonic(), msg)
            )

    def add_labels(self, msg: Any) -> None:
        """Queue the labels of an instance-id image (a std_msgs/String of JSON, stamped inside)."""
        try:
            labels = parse_labels(str(msg.data))
        except RosInputError as exc:
            self._reject("instance_labels", exc.label, str(exc))
            return
        with self._lock:
            self.sync.add("instance_labels", Stamped(labels.stamp_s, time.monotonic(), labels))

    def add_tf(self, msg: Any, static: bool) -> None:
        for refused in add_tf_message(msg, self.tf, static):
            self._reject("tf_static" if static else "tf", refused.label, str(refused))

    def add_map(self, msg: Any) -> None:
        with self._lock:
            self._map_msg = msg

    def add_odometry(self, msg: Any) -> None:
        cfg = self.config.frames
        try:
            pose = odometry_base_pose(msg, self.tf, cfg.map, cfg.base)
        except RosInputError as exc:
            self._reject("odom", exc.label, str(exc))
            return
        except TfLookupError as exc:
            self._reject("odom", "tf", f"odometry: {exc}")
            return
        with self._lock:
            self._odom_pose = pose

    # -- out (loops) -----------------------------------------------------------------------------------
    def frames(self) -> list[RGBDFrame]:
        """Every synchronised frame that is ready, oldest first (waiting ones stay for the next call)."""
        now = time.monotonic()
        with self._lock:
            ready = self._waiting + [(m, now) for m in self.sync.pop_matched()]
            self._waiting = []
        out = []
        for matched, since in ready:
            try:
                out.append(self._frame(matched))
            except RosInputError as exc:
                self._reject("rgbd", exc.label, str(exc))
            except TfExtrapolationError as exc:
                if exc.future and now - since < self.config.sync.tf_wait_s:
                    with self._lock:
                        self._waiting.append((matched, since))
                else:
                    self._reject("rgbd", "tf", f"frame at {matched.stamp_s:.3f}: {exc}")
            except TfLookupError as exc:
                self._reject("rgbd", "tf", f"frame at {matched.stamp_s:.3f}: {exc}")
        with self._lock:
            overflow = len(self._waiting) - self.config.sync.queue_size
            if overflow > 0:
                del self._waiting[:overflow]
                for _ in range(overflow):
                    self._dropped("rgbd", "tf_wait_full")
        return out

    def _frame(self, matched: Matched) -> RGBDFrame:
        cfg = self.config
        camera = frame_name(cfg.frames.camera)
        depth_item = matched.partners["depth"]
        for stream, item in (("colour", matched.color), ("depth", depth_item)):
            frame = frame_name(str(item.msg.header.frame_id))
            if frame and frame != camera:
                raise RosInputError(
                    "frame", f"{stream} image in frame {frame!r}, expected frames.camera {camera!r}"
                )
        if cfg.camera.color_transport == "compressed":
            rgb = compressed_to_rgb(matched.color.msg)
        else:
            rgb = image_to_rgb(matched.color.msg)
        depth = image_to_depth(depth_item.msg)
        truth = None
        if cfg.truth:
            labels: Labels = matched.partners["instance_labels"].msg
            truth = SimTruthMsg(
                instance_ids=image_to_instance_ids(matched.partners["instance_ids"].msg),
                categories=labels.categories,
                room_type=labels.room_type,
            )
        info = camera_info_to_intrinsics(matched.info.msg, cfg.camera.rectified, cfg.camera.ignore_distortion)
        if info.distorted and not self._warned_distortion:
            self._warned_distortion = True
            log.warning(
                "camera info has non-zero distortion on an unrectified image; accepted because "
                "camera.ignore_distortion is set: lifted points are off by the lens distortion"
            )
        k = info.intrinsics
        if rgb.shape[:2] != depth.shape or depth.shape != (k.height, k.width):
            raise RosInputError(
                "size",
                f"colour {rgb.shape[1]}x{rgb.shape[0]}, depth {depth.shape[1]}x{depth.shape[0]} and camera "
                f"info {k.width}x{k.height} differ (is the depth aligned to colour?)",
            )
        t_map_cam = self.tf.lookup(cfg.frames.map, camera, matched.stamp_s)
        try:
            with self._lock:
                header = self._header("rgbd", matched.stamp_s)
            return RGBDFrame(
                header=header,
                intrinsics=k,
                camera_pose=Pose.from_matrix(t_map_cam.matrix()),
                rgb=rgb,
                depth=depth,
                truth=truth,
            )
        except (ValidationError, ValueError) as exc:
            raise RosInputError("invalid", f"frame at {matched.stamp_s:.3f}: {exc}") from exc

    def base_transform(self) -> tuple[float, Rigid] | None:
        """(stamp, ``T_map_base``) as of now, from TF or from odometry (None: not known yet)."""
        frames = self.config.frames
        if self.config.pose_source == "odom":
            with self._lock:
                return self._odom_pose
        try:
            stamp = self.tf.latest_common_time(frames.map, frames.base)
            t_map_base = self.tf.lookup(frames.map, frames.base, None)
        except TfLookupError:
            return None  # not connected yet: the robot's TF has not arrived
        return (0.0 if stamp == math.inf else stamp), t_map_base  # all static: the robot cannot move

    def base_pose(self) -> PoseStamped | None:
        """The newest base pose in the map frame, once per new stamp (None: nothing new)."""
        found = self.base_transform()
        if found is None:
            return None
        stamp, t_map_base = found
        with self._lock:
            if stamp <= self._last_pose_stamp:
                return None
            self._last_pose_stamp = stamp
            header = self._header("pose", stamp)
        return PoseStamped(header=header, pose=Pose.from_matrix(t_map_base.matrix()))

    def occupancy(self) -> OccupancyGrid | None:
        """The newest map, converted once (None: no new map)."""
        with self._lock:
            msg, self._map_msg = self._map_msg, None
        if msg is None:
            return None
        try:
            resolution, origin, data = occupancy_from_ros(msg, self.config.frames.map)
        except RosInputError as exc:
            self._reject("map", exc.label, str(exc))
            return None
        with self._lock:
            header = self._header("occupancy", stamp_to_s(msg.header.stamp))
        return OccupancyGrid(header=header, resolution_m=resolution, origin_xy=origin, data=data)
