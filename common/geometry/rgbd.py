"""The one rule for an RGB-D frame handed to a core: what is accepted, and depth in metres.

Depth comes from two kinds of source. The simulator and most drivers give float32 metres, where 0,
NaN and infinity mean "no return" (real sensors produce all three, ROS REP 117). Real cameras also
give uint16 units, millimetres by ROS REP 118 (16UC1; 0 means no return), and the lossless frame
codec carries depth that way. :func:`depth_metres` is the only place where units become metres, so
the detector, the memory and the codec agree to the bit on every pixel.
"""

from __future__ import annotations

import numpy as np

from sage.common.arrays import check_array
from sage.common.geometry.camera import check_pinhole
from sage.common.geometry.frames import check_rigid

DEPTH_UNITS_PER_M = 1000
"""Units of uint16 depth per metre: millimetres (REP 118)."""
MAX_IMAGE_SIDE_PX = 8192
"""Largest accepted image side, as in the wire schema's intrinsics."""


def depth_metres(depth: np.ndarray, units_per_m: float = DEPTH_UNITS_PER_M) -> np.ndarray:
    """float32 metres: float32 input unchanged (the same array), uint16 units divided by ``units_per_m``.

    Division by an exact float32 such as 1000 rounds once, to the float32 nearest the true value.
    """
    if depth.dtype == np.uint16:
        return depth.astype(np.float32) / np.float32(units_per_m)
    return depth


def check_rgbd(
    rgb: object,
    depth: object,
    K: object,
    T_map_cam: object,
    instance_ids: np.ndarray | None = None,
    min_side_px: int = 1,
    depth_units_per_m: float = DEPTH_UNITS_PER_M,
) -> np.ndarray:
    """Check one frame at a core's boundary and return its depth in float32 metres.

    ``depth`` HxW float32 metres (0, NaN, infinity: no return; negative values are refused) or uint16
    units of ``1 / depth_units_per_m`` metres (millimetres unless a camera says otherwise); ``rgb``
    uint8 HxWx3; ``K`` a float64 pinhole matrix (:func:`check_pinhole`); ``T_map_cam`` a float64 rigid
    camera-to-map transform (:func:`check_rigid`); ``instance_ids`` the simulator's HxW id image, if any.
    Each side must lie in ``min_side_px``..8192. A frame without a single return is valid (a camera
    facing the sky or covered): cores report it, they do not fail on it. Raises ValueError naming the
    first problem found.
    """
    if not isinstance(depth, np.ndarray) or depth.dtype not in (np.float32, np.uint16) or depth.ndim != 2:
        found = (
            f"{depth.dtype} with shape {'x'.join(map(str, depth.shape)) or 'scalar'}"
            if isinstance(depth, np.ndarray)
            else type(depth).__name__
        )
        raise ValueError(
            f"depth must be a float32 (metres) or uint16 (depth units, mm by default) HxW array, got {found}"
        )
    height, width = depth.shape
    if not (min_side_px <= height <= MAX_IMAGE_SIDE_PX and min_side_px <= width <= MAX_IMAGE_SIDE_PX):
        raise ValueError(
            f"the depth image is {width}x{height} px; each side must be {min_side_px}..{MAX_IMAGE_SIDE_PX} px"
        )
    rgb = check_array(rgb, "uint8", (None, None, 3), finite=False, what="rgb")
    if rgb.shape[:2] != (height, width):
        raise ValueError(f"rgb is {rgb.shape[1]}x{rgb.shape[0]} but depth is {width}x{height}")
    if depth.dtype == np.float32:
        negative = (depth < 0) & np.isfinite(depth)  # -inf is a return below the range (REP 117)
        if negative.any():
            raise ValueError(
                f"depth has {int(negative.sum())} negative values "
                f"(down to {float(depth[negative].min()):.3g} m); depth is metres >= 0"
            )
    check_pinhole(K)
    check_rigid(T_map_cam, "T_map_cam")
    if instance_ids is not None and instance_ids.shape != (height, width):
        raise ValueError(f"truth.instance_ids has shape {instance_ids.shape}, expected {(height, width)}")
    return depth_metres(depth, depth_units_per_m)
