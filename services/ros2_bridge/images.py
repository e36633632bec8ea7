"""sensor_msgs Image and CompressedImage to our arrays: uint8 RGB and float32 depth in metres.

Row padding (``step`` larger than ``width * bytes per pixel``) and the big-endian flag are honoured;
a size that does not add up is refused rather than guessed at. Depth follows REP 118: 16UC1 in
millimetres, 32FC1 in metres; 0, NaN and infinity mean no return and become 0 (our convention).
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np
from PIL import Image as PilImage

from sage.common.frame_compression import IMAGE_DECODE_ERRORS
from sage.services.ros2_bridge.rejection import RosInputError

MAX_SIDE_PX = 8192
"""Largest image side accepted (our CameraIntrinsics' limit)."""

COLOR_ENCODINGS: dict[str, tuple[int, tuple[int, int, int]]] = {
    "rgb8": (3, (0, 1, 2)),
    "bgr8": (3, (2, 1, 0)),
    "rgba8": (4, (0, 1, 2)),
    "bgra8": (4, (2, 1, 0)),
    "mono8": (1, (0, 0, 0)),
}
"""Colour encoding -> (channels, the channel index of R, G, B)."""

DEPTH_ENCODINGS: dict[str, tuple[str, float]] = {"16UC1": ("u2", 1e-3), "32FC1": ("f4", 1.0)}
"""Depth encoding -> (numpy kind, metres per unit)."""


def pixels(msg: Any, what: str, bytes_per_pixel: int, dtype: np.dtype[Any]) -> np.ndarray:
    """The (height, width, channels) array of ``msg.data``, with row padding dropped."""
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    if not (0 < height <= MAX_SIDE_PX and 0 < width <= MAX_SIDE_PX):
        raise RosInputError("size", f"{what}: {width}x{height} is not a size between 1 and {MAX_SIDE_PX}")
    row_bytes = width * bytes_per_pixel
    if step < row_bytes:
        raise RosInputError(
            "size", f"{what}: step {step} is less than width x {bytes_per_pixel} = {row_bytes}"
        )
    data = np.asarray(msg.data, dtype=np.uint8)
    if data.size != step * height:
        raise RosInputError(
            "size", f"{what}: {data.size} data bytes, but step {step} x height {height} = {step * height}"
        )
    rows = data.reshape(height, step)[:, :row_bytes]
    channels = bytes_per_pixel // dtype.itemsize
    return np.ascontiguousarray(rows).view(dtype).reshape(height, width, channels)


def image_to_rgb(msg: Any, what: str = "colour image") -> np.ndarray:
    """(H, W, 3) uint8 RGB from a sensor_msgs/Image in one of :data:`COLOR_ENCODINGS`."""
    encoding = str(msg.encoding).lower()
    if encoding not in COLOR_ENCODINGS:
        raise RosInputError(
            "encoding", f"{what}: encoding {msg.encoding!r} is not one of {', '.join(COLOR_ENCODINGS)}"
        )
    channels, order = COLOR_ENCODINGS[encoding]
    values = pixels(msg, what, channels, np.dtype(np.uint8))
    return np.ascontiguousarray(values[:, :, list(order)])


def image_to_depth(msg: Any, what: str = "depth image") -> np.ndarray:
    """(H, W) float32 metres from a 16UC1 (mm) or 32FC1 (m) sensor_msgs/Image; no return reads 0.

    A negative depth is refused: no sensor measures one, so the image is corrupt.
    """
    encoding = str(msg.encoding).upper()
    if encoding not in DEPTH_ENCODINGS:
        raise RosInputError(
            "encoding",
            f"{what}: encoding {msg.encoding!r} is not one of {', '.join(DEPTH_ENCODINGS)} (REP 118)",
        )
    kind, metres_per_unit = DEPTH_ENCODINGS[encoding]
    dtype = np.dtype((">" if msg.is_bigendian else "<") + kind)
    raw = pixels(msg, what, dtype.itemsize, dtype)[:, :, 0]
    depth = raw.astype(np.float32) * np.float32(metres_per_unit)
    depth[~np.isfinite(depth)] = 0.0
    if depth.size and float(depth.min()) < 0.0:
        raise RosInputError("values", f"{what}: negative depth {float(depth.min()):.3f} m")
    return depth


def compressed_to_rgb(msg: Any, what: str = "compressed colour image") -> np.ndarray:
    """(H, W, 3) uint8 RGB from a sensor_msgs/CompressedImage holding a JPEG or PNG.

    ``format`` is image_transport's ("jpeg", "png", or "rgb8; jpeg compressed bgr8"); the bytes are
    decoded by their own signature, and compressed depth (``compressedDepth``) is refused.
    """
    fmt = str(msg.format).lower()
    if "compresseddepth" in fmt:
        raise RosInputError("encoding", f"{what}: format {msg.format!r} is compressed depth, not colour")
    data = bytes(np.asarray(msg.data, dtype=np.uint8))
    if not (data.startswith(b"\xff\xd8") or data.startswith(b"\x89PNG\r\n\x1a\n")):
        raise RosInputError(
            "encoding", f"{what}: format {msg.format!r}, but the data is neither JPEG nor PNG"
        )
    try:
        with PilImage.open(io.BytesIO(data)) as picture:
            if max(picture.size) > MAX_SIDE_PX:
                raise RosInputError(
                    "size", f"{what}: {picture.size[0]}x{picture.size[1]} exceeds {MAX_SIDE_PX}"
                )
            return np.asarray(picture.convert("RGB"), dtype=np.uint8)
    except RosInputError:
        raise
    except IMAGE_DECODE_ERRORS as exc:
        raise RosInputError("decode", f"{what}: cannot decode ({exc})") from exc
