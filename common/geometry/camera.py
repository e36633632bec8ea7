"""The pinhole camera of docs/architecture.md: intrinsics ``K`` and back-projection of pixel centres.

Pixel ``(u, v)`` (column, row) has its centre at ``(u + 0.5, v + 0.5)``; the optical frame is x right,
y down, z forward, and depth is the distance along z. The simulator renders with these conventions and
the detector and memory lift with them, so a rendered pixel lifts back onto the surface it shows.
"""

from __future__ import annotations

import math

import numpy as np

from sage.common.arrays import check_array


def pinhole_from_hfov(width_px: int, height_px: int, hfov_deg: float) -> np.ndarray:
    """3x3 ``K`` with square pixels and the principal point at the image centre, focal length from the HFOV.

    ``f = (width / 2) / tan(hfov / 2)``: a 90 degree HFOV gives ``f = width / 2``.
    """
    f = (width_px / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
    return np.array([[f, 0.0, width_px / 2.0], [0.0, f, height_px / 2.0], [0.0, 0.0, 1.0]])


def check_pinhole(K: object) -> np.ndarray:
    """``K`` if it is a float64 pinhole matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` with fx, fy > 0.

    Skew and a projective last row are refused rather than ignored: :func:`backproject` has no term for
    them, so accepting them would lift every pixel to the wrong place without a word.
    """
    K = check_array(K, "float64", (3, 3), finite=True, what="K")
    if (
        K[0, 0] <= 0
        or K[1, 1] <= 0
        or K[0, 1] != 0
        or K[1, 0] != 0
        or not np.array_equal(K[2], [0.0, 0.0, 1.0])
    ):
        raise ValueError(
            "K must be a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, "
            f"got {K.tolist()}"
        )
    return K


def backproject(u: np.ndarray, v: np.ndarray, depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Camera-frame points ``z K^-1 [u + 0.5, v + 0.5, 1]^T`` of pixels at depth ``z`` (thesis eq. 21, 22).

    ``u`` columns and ``v`` rows (integer or float arrays), ``depth`` metres along the optical axis;
    returns float64 (n, 3). Each coordinate is computed as ``(u + 0.5 - cx) / fx * z``, in this order,
    so callers that switched to this function kept their numbers to the last bit.
    """
    fx, fy, cx, cy = K[0, 0], K[1, 1], K[0, 2], K[1, 2]
    z = depth.astype(np.float64)
    x = (u + 0.5 - cx) / fx * z
    y = (v + 0.5 - cy) / fy * z
    return np.stack([x, y, z], axis=-1)
