"""Image conversions: every colour encoding, row padding, byte order, depth units and refusals."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
from PIL import Image as PilImage
from ros2_bridge_msgs import header, image

from sage.common.ros2.types import msg_class
from sage.services.ros2_bridge.images import compressed_to_rgb, image_to_depth, image_to_rgb
from sage.services.ros2_bridge.rejection import RosInputError

RGB = np.array(
    [[[10, 20, 30], [40, 50, 60], [70, 80, 90]], [[1, 2, 3], [4, 5, 6], [7, 8, 9]]], dtype=np.uint8
)


def test_rgb8_with_row_padding_reads_the_pixels_not_the_padding() -> None:
    msg = image(0.0, RGB, "rgb8", pad=7)
    assert msg.step == 3 * 3 + 7
    np.testing.assert_array_equal(image_to_rgb(msg), RGB)


def test_bgr8_is_swapped_to_rgb() -> None:
    np.testing.assert_array_equal(image_to_rgb(image(0.0, RGB[:, :, ::-1], "bgr8", pad=1)), RGB)


@pytest.mark.parametrize(("encoding", "order"), [("rgba8", [0, 1, 2]), ("bgra8", [2, 1, 0])])
def test_four_channel_encodings_drop_alpha(encoding: str, order: list[int]) -> None:
    four = np.concatenate([RGB[:, :, order], np.full((2, 3, 1), 255, np.uint8)], axis=2)
    np.testing.assert_array_equal(image_to_rgb(image(0.0, four, encoding)), RGB)


def test_mono8_becomes_grey_rgb() -> None:
    grey = RGB[:, :, 0]
    np.testing.assert_array_equal(
        image_to_rgb(image(0.0, grey, "mono8", pad=3)), np.stack([grey] * 3, axis=2)
    )


def test_unknown_encoding_short_step_and_short_data_are_refused() -> None:
    with pytest.raises(RosInputError, match="encoding 'yuv422' is not one of rgb8") as exc:
        image_to_rgb(image(0.0, RGB, "yuv422"))
    assert exc.value.label == "encoding"
    short_step = image(0.0, RGB, "rgb8")
    short_step.step = 8
    with pytest.raises(RosInputError, match="step 8 is less than width x 3 = 9"):
        image_to_rgb(short_step)
    short_data = image(0.0, RGB, "rgb8")
    short_data.data = short_data.data[:-1]
    with pytest.raises(RosInputError, match="17 data bytes, but step 9 x height 2 = 18"):
        image_to_rgb(short_data)


@pytest.mark.parametrize("big_endian", [False, True])
def test_16uc1_is_millimetres_in_either_byte_order(big_endian: bool) -> None:
    mm = np.array([[0, 1500], [65535, 250]], dtype=np.uint16)
    depth = image_to_depth(image(0.0, mm, "16UC1", pad=2, big_endian=big_endian))
    assert depth.dtype == np.float32
    np.testing.assert_allclose(depth, [[0.0, 1.5], [65.535, 0.25]], rtol=1e-6)


def test_32fc1_is_metres_and_nan_or_infinity_is_no_return() -> None:
    metres = np.array([[1.25, math.nan], [math.inf, 0.0]], dtype=np.float32)
    depth = image_to_depth(image(0.0, metres, "32FC1", big_endian=True))
    np.testing.assert_array_equal(depth, [[1.25, 0.0], [0.0, 0.0]])


def test_negative_depth_and_colour_encodings_are_refused_as_depth() -> None:
    with pytest.raises(RosInputError, match=r"negative depth -0\.500 m"):
        image_to_depth(image(0.0, np.array([[-0.5]], dtype=np.float32), "32FC1"))
    with pytest.raises(RosInputError, match="'rgb8' is not one of 16UC1, 32FC1"):
        image_to_depth(image(0.0, RGB, "rgb8"))


def _compressed(data: bytes, fmt: str) -> object:
    return msg_class("sensor_msgs/msg/CompressedImage")(
        header=header(0.0, "camera_color_optical_frame"), format=fmt, data=np.frombuffer(data, np.uint8)
    )


def _encoded(kind: str) -> bytes:
    buffer = io.BytesIO()
    PilImage.fromarray(RGB).save(buffer, format=kind)
    return buffer.getvalue()


def test_compressed_png_is_exact_and_jpeg_decodes() -> None:
    np.testing.assert_array_equal(compressed_to_rgb(_compressed(_encoded("PNG"), "png")), RGB)
    assert compressed_to_rgb(_compressed(_encoded("JPEG"), "rgb8; jpeg compressed bgr8")).shape == (2, 3, 3)


def test_compressed_garbage_and_compressed_depth_are_refused() -> None:
    with pytest.raises(RosInputError, match="neither JPEG nor PNG"):
        compressed_to_rgb(_compressed(b"not an image", "jpeg"))
    with pytest.raises(RosInputError, match="cannot decode"):
        compressed_to_rgb(_compressed(_encoded("PNG")[:40], "png"))
    with pytest.raises(RosInputError, match="compressed depth"):
        compressed_to_rgb(_compressed(_encoded("PNG"), "16UC1; compressedDepth"))
