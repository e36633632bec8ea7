"""Rigid transforms as translation + unit quaternion (x, y, z, w), the form TF carries them in.

TF interpolates between stamps by linear interpolation of the translation and spherical linear
interpolation (slerp) of the rotation, as tf2 does; keeping the quaternion form avoids converting to
matrices and back for every edge of a chain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

UNIT_TOLERANCE = 1e-3
"""Largest ``| |q| - 1 |`` accepted (what our Pose schema allows); tf2 itself warns at 1e-2 and renormalises."""


def check_quaternion(q: tuple[float, float, float, float], what: str) -> np.ndarray:
    """``q`` normalised, if it is finite and unit within :data:`UNIT_TOLERANCE`; ValueError otherwise."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape != (4,) or not np.isfinite(arr).all():
        raise ValueError(f"{what}: quaternion {list(q)} is not four finite numbers")
    norm = float(np.linalg.norm(arr))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise ValueError(f"{what}: quaternion {list(q)} is not a unit quaternion (norm {norm:.6g})")
    return arr / norm


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of (x, y, z, w) quaternions: rotate by ``b``, then by ``a``."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array(
        [
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ]
    )


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``v`` rotated by unit quaternion ``q`` (``q v q*`` in its expanded form)."""
    u, w = q[:3], q[3]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Spherical linear interpolation from ``a`` (fraction 0) to ``b`` (fraction 1) along the short arc."""
    dot = float(np.dot(a, b))
    if dot < 0.0:  # q and -q are the same rotation: take the shorter way round
        b, dot = -b, -dot
    if dot > 0.9995:  # nearly equal: lerp is exact to float precision and avoids dividing by sin(~0)
        out = a + fraction * (b - a)
        return out / np.linalg.norm(out)
    theta = math.acos(dot)
    s = math.sin(theta)
    return (math.sin((1.0 - fraction) * theta) / s) * a + (math.sin(fraction * theta) / s) * b


@dataclass(frozen=True)
class Rigid:
    """``T_parent_child``: maps points of ``child`` into ``parent`` (``p = R p_child + t``)."""

    translation: np.ndarray
    rotation: np.ndarray

    @classmethod
    def identity(cls) -> Rigid:
        return cls(np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]))

    def __mul__(self, other: Rigid) -> Rigid:
        """``T_a_b * T_b_c = T_a_c``."""
        return Rigid(
            self.translation + quat_rotate(self.rotation, other.translation),
            quat_multiply(self.rotation, other.rotation),
        )

    def inverse(self) -> Rigid:
        conj = self.rotation * np.array([-1.0, -1.0, -1.0, 1.0])
        return Rigid(-quat_rotate(conj, self.translation), conj)

    def interpolate(self, other: Rigid, fraction: float) -> Rigid:
        """Lerp of the translations, slerp of the rotations (tf2's interpolation)."""
        return Rigid(
            self.translation + fraction * (other.translation - self.translation),
            slerp(self.rotation, other.rotation, fraction),
        )

    def matrix(self) -> np.ndarray:
        """4x4 homogeneous matrix."""
        x, y, z, w = self.rotation
        out = np.eye(4)
        out[:3, :3] = [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
        out[:3, 3] = self.translation
        return out

    @property
    def yaw(self) -> float:
        """Heading about +z (meaningful for planar poses)."""
        x, y, z, w = self.rotation
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
