"""Rigid transforms as SDF writes them: ``<pose>x y z roll pitch yaw</pose>``.

SDF's roll, pitch and yaw are fixed-axis rotations about x, then y, then z (the ROS/URDF
convention), so the rotation matrix is ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``. Every pose is a 4x4
float64 homogeneous matrix that maps points from the child frame to the parent frame; composing a
chain world <- model <- link <- visual is a left-to-right matrix product.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """3x3 rotation of SDF roll-pitch-yaw: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def pose_matrix(
    x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0
) -> np.ndarray:
    """4x4 transform child -> parent of an SDF pose."""
    values = (x, y, z, roll, pitch, yaw)
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"a pose needs finite numbers, got {values}")
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(roll, pitch, yaw)
    T[:3, 3] = (x, y, z)
    return T


def parse_pose(text: str | None) -> np.ndarray:
    """The transform of a ``<pose>`` element's text: six numbers, or empty for the identity."""
    if text is None or not text.strip():
        return np.eye(4)
    fields = text.split()
    if len(fields) != 6:
        raise ValueError(f"a pose is six numbers 'x y z roll pitch yaw', got {text.strip()!r}")
    try:
        numbers = [float(f) for f in fields]
    except ValueError as exc:
        raise ValueError(f"a pose is six numbers 'x y z roll pitch yaw', got {text.strip()!r}") from exc
    return pose_matrix(*numbers)


def scale_matrix(sx: float, sy: float, sz: float) -> np.ndarray:
    """4x4 axis scaling (a mesh's ``<scale>``)."""
    T = np.eye(4)
    T[0, 0], T[1, 1], T[2, 2] = sx, sy, sz
    return T


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map N x 3 points through a 4x4 transform."""
    return points @ T[:3, :3].T + T[:3, 3]


def yaw_of(T: np.ndarray) -> float:
    """Heading of a frame's x axis projected on the floor (radians, counter-clockwise from +x).

    A frame whose x axis points straight up has no heading; its y axis decides instead.
    """
    x_axis = T[:3, 0]
    if math.hypot(x_axis[0], x_axis[1]) > 1e-9:
        return math.atan2(x_axis[1], x_axis[0])
    y_axis = T[:3, 1]
    return math.atan2(y_axis[1], y_axis[0]) - math.pi / 2.0


def yaw_frame(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    """4x4 transform of an upright frame at ``(x, y, z)`` turned by ``yaw`` about z."""
    return pose_matrix(x, y, z, 0.0, 0.0, yaw)
