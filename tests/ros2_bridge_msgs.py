"""ROS messages for the bridge's tests, built from the project type store as a robot's drivers send them."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sage.common.ros2.types import msg_class, time_from_s

OPTICAL_IN_BASE = (-0.5, 0.5, -0.5, 0.5)
"""Rotation base <- optical frame of a camera looking along base +x (REP 103: rpy -90, 0, -90 deg)."""


def header(stamp_s: float, frame_id: str) -> Any:
    return msg_class("std_msgs/msg/Header")(stamp=time_from_s(stamp_s), frame_id=frame_id)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def transform(
    parent: str,
    child: str,
    stamp_s: float,
    xyz: tuple[float, float, float],
    q: tuple[float, float, float, float],
) -> Any:
    return msg_class("geometry_msgs/msg/TransformStamped")(
        header=header(stamp_s, parent),
        child_frame_id=child,
        transform=msg_class("geometry_msgs/msg/Transform")(
            translation=msg_class("geometry_msgs/msg/Vector3")(x=xyz[0], y=xyz[1], z=xyz[2]),
            rotation=msg_class("geometry_msgs/msg/Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3]),
        ),
    )


def tf_message(*transforms: Any) -> Any:
    return msg_class("tf2_msgs/msg/TFMessage")(transforms=list(transforms))


def image(
    stamp_s: float,
    pixels: np.ndarray,
    encoding: str,
    frame_id: str = "camera_color_optical_frame",
    pad: int = 0,
    big_endian: bool = False,
) -> Any:
    """A sensor_msgs/Image of ``pixels`` (H, W[, C]) with ``pad`` bytes of padding after each row."""
    h, w = pixels.shape[:2]
    dtype = pixels.dtype.newbyteorder(">" if big_endian else "<")
    rows = np.ascontiguousarray(pixels.astype(dtype)).view(np.uint8).reshape(h, -1)
    step = rows.shape[1] + pad
    data = np.zeros((h, step), dtype=np.uint8)
    data[:, : rows.shape[1]] = rows
    return msg_class("sensor_msgs/msg/Image")(
        header=header(stamp_s, frame_id),
        height=h,
        width=w,
        encoding=encoding,
        is_bigendian=int(big_endian),
        step=step,
        data=data.reshape(-1),
    )


def camera_info(
    stamp_s: float,
    width: int,
    height: int,
    fx: float,
    fy: float,
    cx_ros: float,
    cy_ros: float,
    d: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0),
    binning: int = 0,
    roi: tuple[int, int, int, int] = (0, 0, 0, 0),
) -> Any:
    """A plumb_bob CameraInfo with K = P's left block; ``roi`` is (x_offset, y_offset, width, height)."""
    k = np.array([fx, 0.0, cx_ros, 0.0, fy, cy_ros, 0.0, 0.0, 1.0])
    p = np.array([fx, 0.0, cx_ros, 0.0, 0.0, fy, cy_ros, 0.0, 0.0, 0.0, 1.0, 0.0])
    return msg_class("sensor_msgs/msg/CameraInfo")(
        header=header(stamp_s, "camera_color_optical_frame"),
        height=height,
        width=width,
        distortion_model="plumb_bob",
        d=np.array(d, dtype=np.float64),
        k=k,
        r=np.eye(3).reshape(-1),
        p=p,
        binning_x=binning,
        binning_y=binning,
        roi=msg_class("sensor_msgs/msg/RegionOfInterest")(
            x_offset=roi[0], y_offset=roi[1], width=roi[2], height=roi[3], do_rectify=False
        ),
    )


def occupancy_grid(
    stamp_s: float, data: np.ndarray, resolution: float, origin_xy: tuple[float, float], yaw: float = 0.0
) -> Any:
    h, w = data.shape
    q = yaw_quaternion(yaw)
    return msg_class("nav_msgs/msg/OccupancyGrid")(
        header=header(stamp_s, "map"),
        info=msg_class("nav_msgs/msg/MapMetaData")(
            map_load_time=time_from_s(0.0),
            resolution=resolution,
            width=w,
            height=h,
            origin=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=origin_xy[0], y=origin_xy[1], z=0.0),
                orientation=msg_class("geometry_msgs/msg/Quaternion")(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        ),
        data=data.astype(np.int8).reshape(-1),
    )
