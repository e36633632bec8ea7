"""nav_msgs OccupancyGrid and Odometry, and tf2_msgs TFMessage, into our grid, poses and TF buffer.

ROS and we index an occupancy grid the same way: row-major, row ``iy`` and column ``ix`` counted from
the origin cell, values -1 (unknown) and 0..100. Our grid has no rotation, so a map whose origin is
rotated (yaw, or any roll or pitch) is refused with the angle rather than resampled: resampling would
blur walls by half a cell and no SLAM package publishes such maps by default.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sage.common.ros2.types import stamp_to_s
from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.rigid import Rigid, check_quaternion
from sage.services.ros2_bridge.tf_buffer import TfBuffer, frame_name

ROTATION_TOLERANCE_RAD = 1e-6
"""Largest origin rotation taken as none (float32 rounding of a zero quaternion is far below it)."""
MAX_CELLS = 64 * 1024 * 1024
"""Largest map accepted (cells): 64 MiB of int8, our message limit."""


def occupancy_from_ros(msg: Any, map_frame: str) -> tuple[float, tuple[float, float], np.ndarray]:
    """(resolution m, origin (x, y) of the first cell's corner, int8 [iy, ix] grid) of a nav_msgs map."""
    frame = frame_name(str(msg.header.frame_id))
    if frame != frame_name(map_frame):
        raise RosInputError("frame", f"map in frame {frame!r}, expected frames.map {map_frame!r}")
    info = msg.info
    resolution, width, height = float(info.resolution), int(info.width), int(info.height)
    if not (math.isfinite(resolution) and 0.0 < resolution <= 10.0):
        raise RosInputError("values", f"map resolution {resolution} is not within (0, 10] m")
    if width <= 0 or height <= 0 or width * height > MAX_CELLS:
        raise RosInputError("size", f"map {width}x{height} is empty or larger than {MAX_CELLS} cells")
    origin = _pose(info.origin, "map origin")
    tilt = 2.0 * math.acos(min(1.0, abs(float(origin.rotation[3]))))
    if tilt > ROTATION_TOLERANCE_RAD:
        raise RosInputError(
            "rotated",
            f"map origin is rotated by {math.degrees(tilt):.3f} deg (yaw {math.degrees(origin.yaw):.3f}); "
            "our grids are axis-aligned: publish the map with a zero origin rotation",
        )
    data = np.asarray(msg.data, dtype=np.int8)
    if data.size != width * height:
        raise RosInputError("size", f"map has {data.size} cells, but width x height = {width * height}")
    if data.size and (int(data.min()) < -1 or int(data.max()) > 100):
        raise RosInputError("values", f"map values span [{data.min()}, {data.max()}], not -1 and 0..100")
    x, y = float(origin.translation[0]), float(origin.translation[1])
    return resolution, (x, y), data.reshape(height, width).copy()


def _pose(pose: Any, what: str) -> Rigid:
    """A geometry_msgs/Pose as a rigid transform, refused when non-finite or not a unit quaternion."""
    p, o = pose.position, pose.orientation
    translation = np.array([p.x, p.y, p.z], dtype=np.float64)
    if not np.isfinite(translation).all():
        raise RosInputError("values", f"{what}: position is not finite")
    try:
        rotation = check_quaternion((o.x, o.y, o.z, o.w), what)
    except ValueError as exc:
        raise RosInputError("values", str(exc)) from exc
    return Rigid(translation, rotation)


def odometry_base_pose(msg: Any, tf: TfBuffer, map_frame: str, base_frame: str) -> tuple[float, Rigid]:
    """(stamp, ``T_map_base``) of a nav_msgs/Odometry: its pose in its own frame, composed with TF's
    ``map <- odom`` at its stamp. A lookup failure raises TfLookupError for the caller to count."""
    child = frame_name(str(msg.child_frame_id))
    if child != frame_name(base_frame):
        raise RosInputError("frame", f"odometry of {child!r}, expected frames.base {base_frame!r}")
    stamp = stamp_to_s(msg.header.stamp)
    t_odom_base = _pose(msg.pose.pose, "odometry pose")
    t_map_odom = tf.lookup(map_frame, str(msg.header.frame_id), stamp)
    return stamp, t_map_odom * t_odom_base


def add_tf_message(msg: Any, tf: TfBuffer, static: bool) -> list[RosInputError]:
    """Add every transform of a tf2_msgs/TFMessage; the refused ones are returned, the rest kept."""
    refused = []
    for stamped in msg.transforms:
        t, r = stamped.transform.translation, stamped.transform.rotation
        try:
            tf.set_transform(
                str(stamped.header.frame_id),
                str(stamped.child_frame_id),
                stamp_to_s(stamped.header.stamp),
                (t.x, t.y, t.z),
                (r.x, r.y, r.z, r.w),
                static,
            )
        except RosInputError as exc:
            refused.append(exc)
    return refused
