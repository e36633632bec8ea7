"""Frame compression for a memory that runs on another machine (DESIGN.md: "may run on another machine").

Keyframes are the memory's only heavy input. Depth must arrive unchanged, since the TSDF is built from
it, so its codecs are lossless at 1 mm: depth in metres becomes uint16 millimetres (0: no return), then
either ``zlib`` (after a row-wise delta filter, which turns smooth surfaces into runs of small numbers)
or a 16-bit ``png``. RGB only feeds the embedding backend, so besides lossless ``png`` it may travel as
``jpeg`` with a quality setting, or ``raw``. :func:`compress_frame` reports the bytes per frame.
"""

from __future__ import annotations

import io
import zlib
from dataclasses import dataclass
from typing import Literal

import numpy as np
from PIL import Image

from sage.common.arrays import check_array
from sage.common.geometry.rgbd import DEPTH_UNITS_PER_M, depth_metres
from sage.common.schemas import CompressedRGBDFrame, RGBDFrame, SimTruthMsg

DepthCodec = Literal["zlib", "png"]
RgbCodec = Literal["png", "jpeg", "raw"]
DEPTH_UNIT_M = 1.0 / DEPTH_UNITS_PER_M
MAX_DEPTH_M = 65535 * DEPTH_UNIT_M


@dataclass(frozen=True)
class CompressedFrame:
    """One RGB-D frame as bytes, with what is needed to decode it."""

    width: int
    height: int
    rgb_codec: RgbCodec
    rgb: bytes
    depth_codec: DepthCodec
    depth: bytes

    @property
    def bytes_total(self) -> int:
        return len(self.rgb) + len(self.depth)

    @property
    def raw_bytes(self) -> int:
        """Size of the uncompressed frame (uint8 RGB and float32 depth)."""
        return self.width * self.height * (3 + 4)

    @property
    def ratio(self) -> float:
        return self.raw_bytes / max(self.bytes_total, 1)


def depth_to_millimetres(depth_m: np.ndarray) -> np.ndarray:
    """float32 metres to uint16 millimetres, rounding to the nearest; 0, NaN and inf become 0."""
    check_array(depth_m, "float32", (None, None), finite=False, what="depth")
    valid = np.isfinite(depth_m) & (depth_m > 0.0)
    if valid.any() and depth_m[valid].max() > MAX_DEPTH_M:
        raise ValueError(
            f"depth up to {float(depth_m[valid].max()):.3f} m exceeds the codec's {MAX_DEPTH_M} m"
        )
    if (np.isfinite(depth_m) & (depth_m < 0.0)).any():
        raise ValueError("depth must not be negative")
    return np.where(valid, np.rint(np.where(valid, depth_m, 0.0) / DEPTH_UNIT_M), 0).astype(np.uint16)


def encode_depth(depth_m: np.ndarray, codec: DepthCodec = "zlib", level: int = 6) -> bytes:
    """Lossless (to 1 mm) depth bytes."""
    millimetres = depth_to_millimetres(depth_m)
    if codec == "zlib":
        delta = np.diff(millimetres, axis=1, prepend=np.uint16(0))  # wraps modulo 2^16, undone by cumsum
        return zlib.compress(delta.astype("<u2").tobytes(), level)
    if codec == "png":
        buffer = io.BytesIO()
        Image.fromarray(millimetres).save(buffer, format="PNG", compress_level=level)
        return buffer.getvalue()
    raise ValueError(f"unknown depth codec {codec!r}; use zlib or png")


def decode_depth(data: bytes, codec: DepthCodec, width: int, height: int) -> np.ndarray:
    """float32 metres (0: no return) from :func:`encode_depth` bytes."""
    if codec == "zlib":
        try:
            raw = zlib.decompress(data)
        except zlib.error as exc:
            raise ValueError(f"depth bytes are not valid zlib data: {exc}") from exc
        if len(raw) != width * height * 2:
            raise ValueError(
                f"depth holds {len(raw)} bytes, a {width}x{height} uint16 image needs {width * height * 2}"
            )
        delta = np.frombuffer(raw, "<u2").reshape(height, width)
        millimetres = np.cumsum(delta, axis=1, dtype=np.uint16)
    elif codec == "png":
        millimetres = _read_image(data, width, height, mode_16bit=True)
    else:
        raise ValueError(f"unknown depth codec {codec!r}; use zlib or png")
    return depth_metres(millimetres)


def encode_rgb(rgb: np.ndarray, codec: RgbCodec = "png", jpeg_quality: int = 90) -> bytes:
    check_array(rgb, "uint8", (None, None, 3), finite=False, what="rgb")
    if codec == "raw":
        return np.ascontiguousarray(rgb).tobytes()
    buffer = io.BytesIO()
    if codec == "png":
        Image.fromarray(rgb).save(buffer, format="PNG")
    elif codec == "jpeg":
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must lie in 1..100, got {jpeg_quality}")
        Image.fromarray(rgb).save(buffer, format="JPEG", quality=jpeg_quality)
    else:
        raise ValueError(f"unknown rgb codec {codec!r}; use png, jpeg or raw")
    return buffer.getvalue()


def decode_rgb(data: bytes, codec: RgbCodec, width: int, height: int) -> np.ndarray:
    if codec == "raw":
        if len(data) != width * height * 3:
            raise ValueError(
                f"raw rgb holds {len(data)} bytes, a {width}x{height} image needs {width * height * 3}"
            )
        return np.frombuffer(data, np.uint8).reshape(height, width, 3).copy()
    if codec not in ("png", "jpeg"):
        raise ValueError(f"unknown rgb codec {codec!r}; use png, jpeg or raw")
    return _read_image(data, width, height, mode_16bit=False)


def compress_frame(
    rgb: np.ndarray,
    depth_m: np.ndarray,
    rgb_codec: RgbCodec = "png",
    depth_codec: DepthCodec = "zlib",
    jpeg_quality: int = 90,
    level: int = 6,
) -> CompressedFrame:
    height, width = depth_m.shape[:2]
    if rgb.shape[:2] != (height, width):
        raise ValueError(f"rgb is {rgb.shape[1]}x{rgb.shape[0]}, depth {width}x{height}")
    return CompressedFrame(
        width=width,
        height=height,
        rgb_codec=rgb_codec,
        rgb=encode_rgb(rgb, rgb_codec, jpeg_quality),
        depth_codec=depth_codec,
        depth=encode_depth(depth_m, depth_codec, level),
    )


def decompress_frame(frame: CompressedFrame) -> tuple[np.ndarray, np.ndarray]:
    """(rgb uint8 HxWx3, depth float32 metres HxW)."""
    return (
        decode_rgb(frame.rgb, frame.rgb_codec, frame.width, frame.height),
        decode_depth(frame.depth, frame.depth_codec, frame.width, frame.height),
    )


IMAGE_DECODE_ERRORS = (OSError, ValueError, ImportError, Image.DecompressionBombError)
"""What Pillow can raise on bytes or files it cannot read. ImportError: once ultralytics is imported in a
process, it patches ``Image.open`` to retry with pi-heif on bytes Pillow cannot read, and without pi-heif
that raises ImportError instead of Pillow's own error. Every decoder of untrusted images catches these."""


def _read_image(data: bytes, width: int, height: int, mode_16bit: bool) -> np.ndarray:
    """Decode an image file's bytes and check its size and kind (PNG or JPEG, by Pillow)."""
    try:
        with Image.open(io.BytesIO(data)) as image:
            image.load()
            array = np.asarray(image)
    except IMAGE_DECODE_ERRORS as exc:
        raise ValueError(f"image bytes cannot be decoded: {exc}") from exc
    expected = (height, width) if mode_16bit else (height, width, 3)
    if array.shape != expected:
        raise ValueError(f"decoded image has shape {array.shape}, expected {expected}")
    if mode_16bit:
        return array.astype(np.uint16)
    return array.astype(np.uint8)


def compress_rgbd(
    frame: RGBDFrame, rgb_codec: RgbCodec = "png", depth_codec: DepthCodec = "zlib", jpeg_quality: int = 90
) -> CompressedRGBDFrame:
    """An ``RGBDFrame`` message as a ``CompressedRGBDFrame`` (what a remote memory subscribes to)."""
    packed = compress_frame(frame.rgb, frame.depth, rgb_codec, depth_codec, jpeg_quality)
    truth = frame.truth
    return CompressedRGBDFrame(
        header=frame.header,
        intrinsics=frame.intrinsics,
        camera_pose=frame.camera_pose,
        rgb_codec=rgb_codec,
        rgb=packed.rgb,
        depth_codec=depth_codec,
        depth=packed.depth,
        truth_ids=b"" if truth is None else zlib.compress(truth.instance_ids.astype("<i4").tobytes(), 6),
        categories={} if truth is None else dict(truth.categories),
        room_type="" if truth is None else truth.room_type,
    )


def decompress_rgbd(message: CompressedRGBDFrame) -> RGBDFrame:
    """Back to a validated ``RGBDFrame``; ValueError saying what is wrong with a damaged payload."""
    width, height = message.intrinsics.width, message.intrinsics.height
    rgb, depth = decompress_frame(
        CompressedFrame(width, height, message.rgb_codec, message.rgb, message.depth_codec, message.depth)
    )
    truth = None
    if message.truth_ids:
        try:
            raw = zlib.decompress(message.truth_ids)
        except zlib.error as exc:
            raise ValueError(f"truth_ids are not zlib data: {exc}") from exc
        if len(raw) != width * height * 4:
            raise ValueError(
                f"truth_ids hold {len(raw)} bytes, a {width}x{height} int32 image needs {width * height * 4}"
            )
        ids = np.frombuffer(raw, dtype="<i4").reshape(height, width).astype(np.int32)
        truth = SimTruthMsg(instance_ids=ids, categories=message.categories, room_type=message.room_type)
    return RGBDFrame(
        header=message.header,
        intrinsics=message.intrinsics,
        camera_pose=message.camera_pose,
        rgb=rgb,
        depth=depth.astype(np.float32, copy=False),
        truth=truth,
    )
