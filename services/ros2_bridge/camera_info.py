"""sensor_msgs/CameraInfo to our CameraIntrinsics: the principal point moved by half a pixel, once.

ROS puts the centre of the top-left pixel at (0, 0) (REP 104, image_geometry); we put pixel centres at
``u + 0.5`` (common/geometry/camera.py), so ``cx_ours = cx_ros + 0.5`` and likewise for ``cy``; focal
lengths are the same. Both optical frames are x right, y down, z forward (REP 103's ``_optical``
suffix), so the camera pose needs no rotation.

Binning and a region of interest are handled in pixel-corner coordinates, where both are exact
scalings and shifts: ``cx = (cx_ros + 0.5 - roi.x_offset) / binning_x``. Distortion cannot be undone
by a pinhole model: an unrectified image with non-zero coefficients is refused unless the config
accepts it knowingly (``camera.ignore_distortion``); a rectified one takes its intrinsics from ``P``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import ValidationError

from sage.common.schemas import CameraIntrinsics
from sage.services.ros2_bridge.rejection import RosInputError

PIXEL_CENTRE_OFFSET = 0.5
"""Our principal point minus ROS's, in pixels: ROS has pixel centres at integers, we at u + 0.5."""


@dataclass(frozen=True)
class Intrinsics:
    """What a CameraInfo gives: our intrinsics, and whether it carries distortion we ignore."""

    intrinsics: CameraIntrinsics
    distorted: bool


def camera_info_to_intrinsics(
    msg: Any, rectified: bool, ignore_distortion: bool, what: str = "camera info"
) -> Intrinsics:
    """Our intrinsics for the image this CameraInfo describes (after ROI and binning)."""
    if rectified:
        p = np.asarray(msg.p, dtype=np.float64)
        if p.shape != (12,) or not np.isfinite(p).all():
            raise RosInputError("intrinsics", f"{what}: P must be 12 finite numbers")
        k = p.reshape(3, 4)[:, :3]
        if p[3] != 0.0 or p[7] != 0.0:
            raise RosInputError(
                "intrinsics",
                f"{what}: P has a baseline term (Tx {p[3]}, Ty {p[7]}): use the left camera's info",
            )
    else:
        k = np.asarray(msg.k, dtype=np.float64).reshape(-1)
        if k.shape != (9,) or not np.isfinite(k).all():
            raise RosInputError("intrinsics", f"{what}: K must be 9 finite numbers")
        k = k.reshape(3, 3)
    fx, fy, cx, cy = float(k[0, 0]), float(k[1, 1]), float(k[0, 2]), float(k[1, 2])
    if fx <= 0 or fy <= 0 or k[0, 1] != 0 or k[1, 0] != 0 or k[2].tolist() != [0.0, 0.0, 1.0]:
        raise RosInputError(
            "intrinsics",
            f"{what}: {'P' if rectified else 'K'} is not a pinhole matrix with fx, fy > 0 and no skew",
        )
    distorted = False
    if not rectified:
        d = np.asarray(msg.d, dtype=np.float64).reshape(-1)
        if not np.isfinite(d).all():
            raise RosInputError("intrinsics", f"{what}: distortion coefficients are not finite")
        if np.any(d != 0.0):
            if not ignore_distortion:
                raise RosInputError(
                    "distortion",
                    f"{what}: {msg.distortion_model or 'unnamed'} distortion {d.tolist()} on an unrectified image: "
                    "subscribe to the rectified image and set camera.rectified, or accept the error with "
                    "camera.ignore_distortion",
                )
            distorted = True
    bx, by = max(int(msg.binning_x), 1), max(int(msg.binning_y), 1)
    roi = msg.roi
    full_w, full_h = int(msg.width), int(msg.height)
    x_off, y_off = int(roi.x_offset), int(roi.y_offset)
    roi_w, roi_h = int(roi.width), int(roi.height)
    if roi_w == 0 and roi_h == 0:  # ROS: an all-zero ROI means the full image
        x_off = y_off = 0
        roi_w, roi_h = full_w, full_h
    if roi_w <= 0 or roi_h <= 0 or x_off + roi_w > full_w or y_off + roi_h > full_h:
        raise RosInputError(
            "roi", f"{what}: ROI {roi_w}x{roi_h} at ({x_off}, {y_off}) does not lie inside {full_w}x{full_h}"
        )
    width, height = roi_w // bx, roi_h // by
    if width <= 0 or height <= 0 or roi_w % bx or roi_h % by:
        raise RosInputError("roi", f"{what}: ROI {roi_w}x{roi_h} is not a whole number of {bx}x{by} bins")
    try:
        intrinsics = CameraIntrinsics(
            width=width,
            height=height,
            fx=fx / bx,
            fy=fy / by,
            cx=(cx + PIXEL_CENTRE_OFFSET - x_off) / bx,
            cy=(cy + PIXEL_CENTRE_OFFSET - y_off) / by,
        )
    except ValidationError as exc:  # a size beyond our limits
        raise RosInputError(
            "size", f"{what}: {width}x{height} is not a size we take ({exc.errors()[0]['msg']})"
        ) from exc
    return Intrinsics(intrinsics, distorted)
