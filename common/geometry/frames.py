"""Rigid transforms between frames and planar headings.

A transform ``T_a_b`` (4x4, float64) maps points from frame ``b`` into frame ``a``: ``p_a = R p_b + t``.
Poses cross process boundaries and come from real localisation stacks, so :func:`check_rigid` is the
one rule every core applies before trusting one.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np

from sage.common.arrays import check_array

ORTHONORMAL_TOLERANCE = 1e-5
"""Largest ``|R^T R - I|`` entry accepted: a float64 pose from a quaternion is orthonormal to ~1e-15,
a float32 one to ~1e-7; a scaled or sheared block is off by far more."""
LAST_ROW_TOLERANCE = 1e-9
"""Largest deviation of the last row from [0, 0, 0, 1]: an inverse or product of rigid transforms may
carry rounding there, a projective matrix does not come close."""

TWO_PI = 2.0 * math.pi


def check_rigid(T: object, what: str) -> np.ndarray:
    """``T`` if it is a finite float64 4x4 rigid transform; ValueError naming ``what`` otherwise.

    Rigid means a last row [0, 0, 0, 1] and a rotation block that is orthonormal with determinant +1
    (within the tolerances above): a reflection (determinant -1) or a singular block would mirror or
    flatten every lifted point.
    """
    T = check_array(T, "float64", (4, 4), finite=True, what=what)
    if np.abs(T[3] - (0.0, 0.0, 0.0, 1.0)).max() > LAST_ROW_TOLERANCE:
        raise ValueError(f"{what}'s last row must be [0, 0, 0, 1], got {T[3].tolist()}")
    rotation = T[:3, :3]
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > ORTHONORMAL_TOLERANCE:
        raise ValueError(
            f"{what}'s rotation block is not orthonormal: |R^T R - I| reaches {error:.3g} "
            f"(limit {ORTHONORMAL_TOLERANCE:g})"
        )
    (a, b, c), (d, e, f), (g, h, i) = rotation.tolist()
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)  # LAPACK's det: 20x the time
    if det <= 0.0:
        raise ValueError(f"{what}'s rotation block has determinant {det:.6g}; a rotation has determinant +1")
    return T


def planar_transform(x_m: float, y_m: float, yaw_deg: float) -> np.ndarray:
    """The 4x4 rigid transform of a planar pose (a robot map's place in a fleet's common frame, as
    ``map_from_robot: [x_m, y_m, yaw_deg]`` configures it): a turn of ``yaw_deg`` about z, then
    (x, y, 0)."""
    yaw = math.radians(yaw_deg)
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = ((c, -s), (s, c))
    T[:2, 3] = (x_m, y_m)
    return T


def camera_to_map(points_cam: np.ndarray, T_map_cam: np.ndarray) -> np.ndarray:
    """Apply ``T_map<-cam = [R t; 0 1]`` to (n, 3) points, dropping the homogeneous 1 (thesis eq. 23, 24).

    Written out per coordinate, not ``@``: BLAS matmul of an (n, 3) by a 3x3 costs several times more
    here and rounds as the CPU's BLAS kernel does. Each coordinate is ``(r0 x + r2 z) + r1 y + t``, in
    this order: the order ``np.einsum("ij,nj->ni")`` summed in, which this replaced at 0.55 of its time,
    so every lifted point kept its value to the last bit.
    """
    R, t = T_map_cam[:3, :3], T_map_cam[:3, 3]
    x, y, z = points_cam[:, 0], points_cam[:, 1], points_cam[:, 2]
    out = np.empty(points_cam.shape, dtype=np.result_type(points_cam, R))
    for i in range(3):
        out[:, i] = (R[i, 0] * x + R[i, 2] * z) + R[i, 1] * y + t[i]
    return out


def rigid_inverse(T: np.ndarray) -> np.ndarray:
    """``T^-1 = [R^T, -R^T t; 0 1]`` of a rigid transform: exact where ``np.linalg.inv`` rounds."""
    inverse = np.eye(4)
    inverse[:3, :3] = T[:3, :3].T
    inverse[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return inverse


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: np.ndarray) -> np.ndarray: ...
def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """``angle - 2 pi n`` for the integer ``n`` nearest ``angle / 2 pi``: the IEEE remainder, in [-pi, pi].

    The remainder is exact (no rounding), so an angle already in [-pi, pi] comes back unchanged and the
    simulator can wrap its heading every step without drifting. Exactly +-pi stays as it is; larger odd
    multiples of pi go to the even ``n`` (``math.remainder``'s tie rule). Arrays get the same values
    element-wise: ``fmod`` is exact, and so is folding its result once by ``2 pi`` (Sterbenz). Arrays
    within one turn of zero, such as a difference of two wrapped headings, take a shortcut with the same
    bits: there ``fmod`` returns its argument and no fold lands on a tie.
    """
    if not isinstance(angle, np.ndarray):
        return math.remainder(angle, TWO_PI)
    a = angle.astype(np.float64, copy=False)
    if a.size:
        lo, hi = a.min(), a.max()  # NaN fails both tests below
        if lo > -TWO_PI and hi < TWO_PI:
            r = a.copy()
            if hi > math.pi:
                np.subtract(r, TWO_PI, out=r, where=a > math.pi)
            if lo < -math.pi:
                np.add(r, TWO_PI, out=r, where=a < -math.pi)
            return r
    r = np.fmod(a, TWO_PI)
    r = np.where(r > math.pi, r - TWO_PI, np.where(r < -math.pi, r + TWO_PI, r))
    # a tie (r is +-pi) goes to the even multiple: flip it when fmod took an odd number of turns
    odd_turns = np.abs(np.fmod(a, 2.0 * TWO_PI)) > TWO_PI
    return np.where((np.abs(r) == math.pi) & odd_turns, -r, r)
