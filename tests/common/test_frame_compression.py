"""Frame compression for a remote memory: lossless depth to 1 mm, lossless or JPEG colour."""

from __future__ import annotations

import numpy as np
import pytest

from sage.common.frame_compression import (
    MAX_DEPTH_M,
    compress_frame,
    compress_rgbd,
    decode_depth,
    decode_rgb,
    decompress_frame,
    decompress_rgbd,
    encode_depth,
)
from sage.common.schemas import CameraIntrinsics, Header, Pose, RGBDFrame, SimTruthMsg
from sage.scenes.generator import generate_scene
from sage.services.sim.config import SimConfig
from sage.services.sim.core import RGBDObservation, SimCore


@pytest.fixture(scope="module")
def observation() -> RGBDObservation:
    return SimCore(generate_scene(3), SimConfig(), seed=0).render_rgbd()


@pytest.fixture(scope="module")
def frame(observation: RGBDObservation) -> tuple[np.ndarray, np.ndarray]:
    rgb, depth = observation.rgb.copy(), observation.depth.copy()
    depth[:4, :4] = 0.0
    depth[5, 5] = np.nan
    depth[6, 6] = np.inf
    depth[7, 7] = MAX_DEPTH_M
    return rgb, depth


@pytest.mark.parametrize("depth_codec", ["zlib", "png"])
def test_depth_round_trip_is_exact_to_a_millimetre(
    frame: tuple[np.ndarray, np.ndarray], depth_codec: str
) -> None:
    _, depth = frame
    decoded = decode_depth(encode_depth(depth, depth_codec), depth_codec, 320, 240)  # type: ignore[arg-type]
    valid = np.isfinite(depth) & (depth > 0)
    assert np.abs(decoded[valid] - depth[valid]).max() <= 0.0005 + 1e-6
    assert (decoded[~valid] == 0).all()
    assert decoded.dtype == np.float32


@pytest.mark.parametrize(("rgb_codec", "depth_codec"), [("png", "zlib"), ("raw", "png"), ("jpeg", "zlib")])
def test_frames_round_trip_and_report_their_size(
    frame: tuple[np.ndarray, np.ndarray], rgb_codec: str, depth_codec: str
) -> None:
    rgb, depth = frame
    compressed = compress_frame(rgb, depth, rgb_codec, depth_codec, jpeg_quality=90)  # type: ignore[arg-type]
    rgb_out, depth_out = decompress_frame(compressed)
    assert compressed.bytes_total == len(compressed.rgb) + len(compressed.depth)
    assert compressed.raw_bytes == 320 * 240 * 7
    assert compressed.ratio > 1.0
    if rgb_codec == "jpeg":
        assert np.abs(rgb_out.astype(int) - rgb).mean() < 3.0
    else:
        np.testing.assert_array_equal(rgb_out, rgb)
    valid = np.isfinite(depth) & (depth > 0)
    assert np.abs(depth_out[valid] - depth[valid]).max() <= 0.0005 + 1e-6


def test_smooth_depth_compresses_well(frame: tuple[np.ndarray, np.ndarray]) -> None:
    _, depth = frame
    assert len(encode_depth(depth, "zlib")) < depth.size * 2 / 3  # well under the raw uint16 size


@pytest.mark.parametrize(
    ("depth", "message"),
    [
        (np.full((2, 2), -1.0, np.float32), "negative"),
        (np.full((2, 2), 70.0, np.float32), "exceeds"),
        (np.ones((2, 2), np.float64), "float32"),
    ],
)
def test_unrepresentable_depth_is_refused(depth: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        encode_depth(depth)


def test_corrupt_bytes_are_refused() -> None:
    with pytest.raises(ValueError, match="zlib"):
        decode_depth(b"not zlib", "zlib", 4, 4)
    with pytest.raises(ValueError, match="needs"):
        decode_depth(encode_depth(np.ones((4, 4), np.float32)), "zlib", 5, 4)
    with pytest.raises(ValueError, match="cannot be decoded"):
        decode_rgb(b"not a png", "png", 4, 4)


def test_rgbd_message_round_trip_keeps_depth_and_truth(observation: RGBDObservation) -> None:
    obs = observation
    frame = RGBDFrame(
        header=Header(seq=5, stamp_s=1.0),
        intrinsics=CameraIntrinsics.from_K(obs.K, obs.rgb.shape[1], obs.rgb.shape[0]),
        camera_pose=Pose.from_matrix(obs.T_map_cam),
        rgb=obs.rgb,
        depth=obs.depth,
        truth=SimTruthMsg(instance_ids=obs.instance_ids, categories=obs.categories, room_type=obs.room_type),
    )
    packed = compress_rgbd(frame)
    assert len(packed.rgb) + len(packed.depth) + len(packed.truth_ids) < frame.rgb.nbytes // 4
    back = decompress_rgbd(packed)
    assert np.array_equal(back.rgb, frame.rgb)
    assert np.abs(back.depth - frame.depth).max() <= 0.0005 + 1e-6
    assert back.truth is not None and np.array_equal(back.truth.instance_ids, obs.instance_ids)
    assert back.header == frame.header and back.truth.categories == obs.categories


def test_damaged_truth_is_refused(observation: RGBDObservation) -> None:
    obs = observation
    frame = RGBDFrame(
        header=Header(),
        intrinsics=CameraIntrinsics.from_K(obs.K, obs.rgb.shape[1], obs.rgb.shape[0]),
        camera_pose=Pose(),
        rgb=obs.rgb,
        depth=obs.depth,
        truth=SimTruthMsg(instance_ids=obs.instance_ids),
    )
    packed = compress_rgbd(frame).model_copy(update={"truth_ids": b"not zlib"})
    with pytest.raises(ValueError, match="truth_ids are not zlib data"):
        decompress_rgbd(packed)
