"""The simulator's observations as ROS 2 messages, the way a ROS 2 RGB-D robot publishes them.

Pure functions from simulator data to message objects of the project typestore
(:mod:`sage.common.ros2.types`). The conventions a real driver follows are applied here, once:

* images: ``rgb8`` colour; depth ``16UC1`` (uint16 millimetres, 0 no return, like a RealSense) or
  ``32FC1`` (float metres); both registered to the colour camera, with the same stamp and frame;
* ``CameraInfo``: ROS puts pixel centres at integers, we at ``u + 0.5`` (docs/architecture.md), so the
  principal point is ours minus half a pixel; ``plumb_bob`` with zero distortion, ``P = [K | 0]``;
* TF (REP-105): ``map -> odom`` is the identity (the simulated odometry does not drift), ``odom ->
  base_link`` is the base pose, ``base_link -> camera optical frame`` is static;
* ``OccupancyGrid``: our grid already is ROS's (row-major from the lower-left origin, rows along +y).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping

import numpy as np

from sage.common.frame_compression import depth_to_millimetres
from sage.common.ros2.types import msg_class, time_from_s
from sage.common.schemas import Pose
from sage.ros2.config import DoubleFrames

Pose2D = tuple[float, float, float]


def header(stamp_s: float, frame_id: str) -> object:
    return msg_class("std_msgs/msg/Header")(stamp=time_from_s(stamp_s), frame_id=frame_id)


def image(stamp_s: float, frame_id: str, pixels: np.ndarray, encoding: str) -> object:
    """A ``sensor_msgs/Image`` of a C-contiguous HxW or HxWxC array (little-endian, like every x86 driver)."""
    height, width = pixels.shape[:2]
    data = np.ascontiguousarray(pixels)
    return msg_class("sensor_msgs/msg/Image")(
        header=header(stamp_s, frame_id),
        height=height,
        width=width,
        encoding=encoding,
        is_bigendian=0,
        step=data.strides[0],
        data=data.view(np.uint8).reshape(-1),
    )


def color_image(stamp_s: float, frame_id: str, rgb: np.ndarray) -> object:
    return image(stamp_s, frame_id, rgb.astype(np.uint8, copy=False), "rgb8")


def depth_image(stamp_s: float, frame_id: str, depth_m: np.ndarray, encoding: str) -> object:
    """Depth in ``16UC1`` millimetres or ``32FC1`` metres; no return (0, NaN, inf) reads 0 in both."""
    if encoding == "16UC1":
        return image(stamp_s, frame_id, depth_to_millimetres(depth_m), "16UC1")
    if encoding == "32FC1":
        metres = np.where(np.isfinite(depth_m), depth_m, 0.0).astype(np.float32)
        return image(stamp_s, frame_id, metres, "32FC1")
    raise ValueError(f"depth encoding must be 16UC1 or 32FC1, got {encoding!r}")


def camera_info(stamp_s: float, frame_id: str, K: np.ndarray, width: int, height: int) -> object:
    """``CameraInfo`` of an undistorted pinhole, principal point moved to ROS's pixel-centre convention."""
    fx, fy = float(K[0, 0]), float(K[1, 1])
    cx, cy = float(K[0, 2]) - 0.5, float(K[1, 2]) - 0.5
    return msg_class("sensor_msgs/msg/CameraInfo")(
        header=header(stamp_s, frame_id),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=np.zeros(5, dtype=np.float64),
        k=np.array([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0]),
        r=np.eye(3).reshape(-1),
        p=np.array([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0]),
        binning_x=0,
        binning_y=0,
        roi=msg_class("sensor_msgs/msg/RegionOfInterest")(
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )


def _quaternion(q: tuple[float, float, float, float]) -> object:
    x, y, z, w = q
    return msg_class("geometry_msgs/msg/Quaternion")(x=x, y=y, z=z, w=w)


def _yaw_quaternion(yaw: float) -> object:
    return _quaternion((0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)))


def transform(stamp_s: float, parent: str, child: str, T: np.ndarray) -> object:
    """A ``TransformStamped`` of the 4x4 rigid transform from ``child`` to ``parent``."""
    pose = Pose.from_matrix(T)
    px, py, pz = pose.position
    return msg_class("geometry_msgs/msg/TransformStamped")(
        header=header(stamp_s, parent),
        child_frame_id=child,
        transform=msg_class("geometry_msgs/msg/Transform")(
            translation=msg_class("geometry_msgs/msg/Vector3")(x=px, y=py, z=pz),
            rotation=_quaternion(pose.orientation),
        ),
    )


def _planar(x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = ((c, -s), (s, c))
    T[:2, 3] = (x, y)
    return T


def dynamic_tf(stamp_s: float, base_pose: Pose2D, frames: DoubleFrames) -> object:
    """``/tf``: ``map -> odom`` (identity) and ``odom -> base_link`` (the base pose)."""
    return msg_class("tf2_msgs/msg/TFMessage")(
        transforms=[
            transform(stamp_s, frames.map, frames.odom, np.eye(4)),
            transform(stamp_s, frames.odom, frames.base, _planar(*base_pose)),
        ]
    )


def static_tf(stamp_s: float, T_base_cam: np.ndarray, frames: DoubleFrames) -> object:
    """``/tf_static``: the camera's optical frame on the base."""
    return msg_class("tf2_msgs/msg/TFMessage")(
        transforms=[transform(stamp_s, frames.base, frames.camera, T_base_cam)]
    )


def odometry(
    stamp_s: float, base_pose: Pose2D, velocity: tuple[float, float], frames: DoubleFrames
) -> object:
    """``nav_msgs/Odometry`` in ``odom``: the base pose and its (v, w) twist in ``base_link``."""
    x, y, yaw = base_pose
    v, w = velocity
    cov = np.zeros(36, dtype=np.float64)
    return msg_class("nav_msgs/msg/Odometry")(
        header=header(stamp_s, frames.odom),
        child_frame_id=frames.base,
        pose=msg_class("geometry_msgs/msg/PoseWithCovariance")(
            pose=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
                orientation=_yaw_quaternion(yaw),
            ),
            covariance=cov,
        ),
        twist=msg_class("geometry_msgs/msg/TwistWithCovariance")(
            twist=msg_class("geometry_msgs/msg/Twist")(
                linear=msg_class("geometry_msgs/msg/Vector3")(x=v, y=0.0, z=0.0),
                angular=msg_class("geometry_msgs/msg/Vector3")(x=0.0, y=0.0, z=w),
            ),
            covariance=cov.copy(),
        ),
    )


def occupancy_grid(
    stamp_s: float, frame_id: str, grid: np.ndarray, resolution_m: float, origin_xy: tuple[float, float]
) -> object:
    """``nav_msgs/OccupancyGrid``: int8 -1 unknown, 0 free, 100 occupied, origin yaw 0."""
    rows, cols = grid.shape
    ox, oy = origin_xy
    return msg_class("nav_msgs/msg/OccupancyGrid")(
        header=header(stamp_s, frame_id),
        info=msg_class("nav_msgs/msg/MapMetaData")(
            map_load_time=time_from_s(stamp_s),
            resolution=float(resolution_m),
            width=cols,
            height=rows,
            origin=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=ox, y=oy, z=0.0),
                orientation=_yaw_quaternion(0.0),
            ),
        ),
        data=np.ascontiguousarray(grid, dtype=np.int8).reshape(-1),
    )


def clock(stamp_s: float) -> object:
    return msg_class("rosgraph_msgs/msg/Clock")(clock=time_from_s(stamp_s))


def instance_labels(stamp_s: float, categories: Mapping[int, str], room_type: str) -> object:
    """The labels of an instance-segmentation image (``std_msgs/String`` JSON, as Isaac Sim sends them):
    the stamp of the image they belong to, instance id to category, and the camera's room."""
    stamp = time_from_s(stamp_s)
    text = json.dumps(
        {
            "stamp": {"sec": stamp.sec, "nanosec": stamp.nanosec},
            "categories": {str(int(k)): v for k, v in sorted(categories.items())},
            "room_type": room_type,
        }
    )
    return msg_class("std_msgs/msg/String")(data=text)
