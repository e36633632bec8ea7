"""Codec: every schema round-trips; every kind of bad payload is refused with a clear CodecError."""

from __future__ import annotations

import math

import msgpack
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sage.common import codec
from sage.common import schemas as s
from sage.common.errors import CodecError, ErrorCode


def _frame(h: int = 48, w: int = 64) -> s.RGBDFrame:
    rng = np.random.default_rng(0)
    return s.RGBDFrame(
        header=s.Header(robot_id="r1", stamp_s=1.5, seq=7),
        intrinsics=s.CameraIntrinsics.from_hfov(w, h, 79.0),
        camera_pose=s.Pose.from_xy_yaw(1.0, 2.0, 0.3, z=0.88),
        rgb=rng.integers(0, 255, (h, w, 3), dtype=np.uint8),
        depth=rng.uniform(0.1, 9.0, (h, w)).astype(np.float32),
        truth=s.SimTruthMsg(
            instance_ids=np.ones((h, w), np.int32), categories={1: "bed"}, room_type="bedroom"
        ),
    )


NODE = s.GraphNode(id=3, position=(1.0, 2.0, 0.5), score=0.7, source="detection", s_det=0.7, s_fused=0.8)
HEADER = s.Header(seq=1)

SAMPLES: list[s.Message] = [
    _frame(),
    s.CompressedRGBDFrame(
        header=HEADER,
        intrinsics=s.CameraIntrinsics.from_hfov(4, 3, 79.0),
        camera_pose=s.Pose(),
        rgb_codec="png",
        rgb=b"png",
        depth_codec="zlib",
        depth=b"zz",
    ),
    s.OccupancyGrid(
        header=HEADER, resolution_m=0.05, origin_xy=(-5.0, -5.0), data=np.full((20, 30), -1, np.int8)
    ),
    s.PoseStamped(header=HEADER, pose=s.Pose.from_xy_yaw(1, 2, 3)),
    s.TaskPrompt(header=HEADER, task_id="t1", prompt="bed", zero_shot_prompt="a door leading to a bed"),
    s.Similarity(
        header=HEADER, task_id="t1", prompts=["bed"], values=[0.31], camera_pose=s.Pose(), frame_seq=4
    ),
    s.NodeArray(header=HEADER, task_id="t1", prompt="bed", nodes=[NODE]),
    s.Detections(
        header=HEADER,
        task_id="t1",
        prompt="bed",
        boxes=np.zeros((1, 4), np.float32),
        scores=np.array([0.9], np.float32),
        labels=["bed"],
        nodes=[NODE],
        frame_seq=2,
    ),
    s.Image(header=HEADER, encoding="jpeg", width=2, height=2, data=b"\xff\xd8"),
    s.ImageSet(
        images={"value_map": s.Image(header=HEADER, encoding="png", width=1, height=1, data=b"\x89PNG")}
    ),
    s.SearchRequest(prompt="a red chair", time_limit_s=120),
    s.SearchAccepted(task_id="t1"),
    s.TaskRef(task_id="t1"),
    s.SearchStatus(
        header=HEADER, task_id="t1", prompt="bed", phase="exploring", sources_alive={"memory": True}
    ),
    s.SearchResult(
        task_id="t1",
        prompt="bed",
        outcome="found",
        start_pose=s.Pose(),
        final_pose=s.Pose(),
        path_length_m=3.2,
        elapsed_s=40,
    ),
    s.MemoryQuery(prompt="toilet", top_k=5, with_points=True),
    s.MemoryReply(
        prompt="toilet",
        nodes=[NODE],
        points=np.zeros((5, 3), np.float32),
        point_scores=np.zeros(5, np.float32),
    ),
    s.MemorySnapshot(name="before-demo"),
    s.MemoryStats(
        keyframes_integrated=1,
        blocks_used=2,
        block_budget=3,
        budget_exhausted=False,
        regions=4,
        bytes_held=5,
        device="CPU:0",
    ),
    s.Empty(),
    s.Ack(message="ok"),
    s.NavGoal(x=1.0, y=2.0, yaw=0.5),
    s.NavSpin(angle_rad=0.52),
    s.NavCancel(request_id="q1-3"),
    s.NavResult(state="failed", reason="no path", final_pose=s.Pose()),
    s.ServiceHealth(
        service="sim",
        instance="a",
        state="active",
        uptime_s=1,
        loop_rates_hz={"render": 10.0},
        metrics_port=9100,
    ),
    s.ErrorReply(code=200, name="BAD_REQUEST", message="nope"),
    s.SimTruthMsg(instance_ids=np.zeros((2, 2), np.int32)),
    s.SearchMap(
        header=s.Header(stamp_s=2.0),
        task_id="t1",
        prompt="bed",
        resolution_m=0.05,
        origin_xy=(-1.0, -2.0),
        value=np.full((3, 4), 0.25, np.float32),
        confidence=np.ones((3, 4), np.float32),
    ),
    s.FleetClaim(
        header=s.Header(robot_id="r2", frame_id="fleet"),
        task_id="t1",
        prompt="bed",
        position=(1.0, 2.0, 0.0),
        since_s=3.0,
        ttl_s=3.0,
    ),
    s.FleetFound(
        header=s.Header(robot_id="r2", frame_id="fleet"), task_id="t1", prompt="bed", position=(1, 2, 0)
    ),
]


def test_every_registered_schema_has_a_sample() -> None:
    assert {m.SCHEMA for m in SAMPLES} == set(s.REGISTRY)


def _equal(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, s.Message):
        return type(a) is type(b) and all(_equal(getattr(a, f), getattr(b, f)) for f in type(a).model_fields)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))  # type: ignore[arg-type]
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)  # type: ignore[union-attr,index]
    return a == b


@pytest.mark.parametrize("message", SAMPLES, ids=lambda m: m.SCHEMA)
def test_round_trip(message: s.Message) -> None:
    decoded = codec.decode(codec.encode(message), type(message))
    assert _equal(message, decoded)


def test_arrays_are_views_not_copies() -> None:
    frame = codec.decode(codec.encode(_frame()), s.RGBDFrame)
    assert frame.depth.base is not None and not frame.depth.flags.owndata


def test_pose_matrix_round_trip() -> None:
    pose = s.Pose.from_xy_yaw(1.0, -2.0, 2.5, z=0.88)
    back = s.Pose.from_matrix(pose.to_matrix())
    assert np.allclose(back.to_matrix(), pose.to_matrix())
    assert math.isclose(back.yaw, 2.5, abs_tol=1e-9)


def _expect(payload: bytes, code: ErrorCode, fragment: str, schema: type[s.Message] = s.RGBDFrame) -> None:
    with pytest.raises(CodecError) as info:
        codec.decode(payload, schema)
    assert info.value.code == code, str(info.value)
    assert fragment in str(info.value)


def _envelope(body: dict, name: str = "sage.RGBDFrame", version: int = 1) -> bytes:
    return msgpack.packb({"s": name, "v": version, "b": body}, default=codec._default)


def _body(**changes: object) -> dict:
    body = _frame().model_dump(mode="python")
    body.update(changes)
    return body


def test_wrong_dtype_names_field() -> None:
    _expect(
        _envelope(_body(depth=np.zeros((48, 64), np.float64))),
        ErrorCode.INVALID,
        "depth: Value error, array must have dtype float32",
    )


def test_wrong_shape_names_field() -> None:
    _expect(_envelope(_body(rgb=np.zeros((48, 64, 4), np.uint8))), ErrorCode.INVALID, "rgb")


def test_mismatched_image_sizes() -> None:
    _expect(
        _envelope(_body(rgb=np.zeros((10, 64, 3), np.uint8))),
        ErrorCode.INVALID,
        "rgb is 64x10 but depth is 64x48",
    )


def test_non_finite_values_rejected_where_forbidden() -> None:
    header = _frame().header.model_dump()
    header["stamp_s"] = float("nan")
    _expect(_envelope(_body(header=header)), ErrorCode.INVALID, "header.stamp_s")
    points = np.zeros((3, 3), np.float32)
    points[1, 2] = np.inf
    payload = _envelope(
        {"prompt": "x", "nodes": [], "points": points, "point_scores": None, "latency_s": 0.0},
        "sage.MemoryReply",
    )
    _expect(payload, ErrorCode.INVALID, "must be finite", s.MemoryReply)


def test_depth_may_hold_nan() -> None:
    frame = _frame()
    frame.depth[0, 0] = np.nan
    assert np.isnan(codec.decode(codec.encode(frame), s.RGBDFrame).depth[0, 0])


def test_unknown_schema_and_version() -> None:
    _expect(_envelope({}, "sage.Nope"), ErrorCode.UNKNOWN_SCHEMA, "unknown schema 'sage.Nope'")
    _expect(_envelope(_body(), version=9), ErrorCode.VERSION_MISMATCH, "version 9")


def test_wrong_schema_for_endpoint() -> None:
    _expect(codec.encode(s.Empty()), ErrorCode.WRONG_SCHEMA, "expected sage.RGBDFrame, got sage.Empty")


def test_oversized_payload() -> None:
    payload = codec.encode(_frame())
    with pytest.raises(CodecError) as info:
        codec.decode(payload, s.RGBDFrame, max_bytes=1000)
    assert info.value.code == ErrorCode.OVERSIZED and "limit is 1000" in str(info.value)


def test_array_header_lies_about_size() -> None:
    ext = codec._pack_array(np.zeros((4, 4), np.float32))
    forged = msgpack.ExtType(1, ext.data[:-4])
    payload = msgpack.packb({"s": "sage.SimTruth", "v": 1, "b": {"instance_ids": forged}})
    _expect(payload, ErrorCode.MALFORMED, "needs 64 bytes, got 60", s.SimTruthMsg)


def test_forbidden_dtype_in_array() -> None:
    header = msgpack.packb(["|O", [1]])
    forged = msgpack.ExtType(1, len(header).to_bytes(2, "little") + header + b"\0" * 8)
    payload = msgpack.packb({"s": "sage.SimTruth", "v": 1, "b": {"instance_ids": forged}})
    _expect(payload, ErrorCode.MALFORMED, "dtype '|O' is not allowed", s.SimTruthMsg)


GOOD = codec.encode(_frame(8, 8))


@settings(max_examples=300, suppress_health_check=[HealthCheck.too_slow], deadline=None)
@given(st.binary(max_size=4096))
def test_random_bytes_never_crash(payload: bytes) -> None:
    try:
        codec.decode_any(payload)
    except CodecError as exc:
        assert exc.message
    # anything else propagates and fails the test


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=0, max_value=len(GOOD) - 1))
def test_truncated_payloads_are_rejected(cut: int) -> None:
    with pytest.raises(CodecError):
        codec.decode(GOOD[:cut], s.RGBDFrame)


@settings(max_examples=200, deadline=None)
@given(st.integers(min_value=0, max_value=len(GOOD) - 1), st.integers(min_value=0, max_value=255))
def test_corrupted_bytes_never_crash(index: int, value: int) -> None:
    corrupted = bytearray(GOOD)
    corrupted[index] = value
    try:
        codec.decode(bytes(corrupted), s.RGBDFrame)
    except CodecError as exc:
        assert exc.message


json_like = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**63), max_value=2**64 - 1)
    | st.floats()
    | st.text(max_size=20)
    | st.binary(max_size=20),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4)
    ),
    max_leaves=20,
)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(sorted(s.REGISTRY)), st.dictionaries(st.text(max_size=12), json_like, max_size=6))
def test_malformed_bodies_never_crash(name: str, body: dict) -> None:
    try:
        codec.decode_any(msgpack.packb({"s": name, "v": 1, "b": body}))
    except CodecError as exc:
        assert exc.message


@settings(max_examples=100, deadline=None)
@given(
    st.sampled_from(["uint8", "int16", "float32", "float64", "int32"]),
    st.lists(st.integers(min_value=0, max_value=5), min_size=0, max_size=4),
)
def test_wrong_array_shapes_and_dtypes_are_rejected(dtype: str, shape: list[int]) -> None:
    array = np.zeros(shape, dtype=dtype)
    payload = _envelope(_body(depth=array))
    if dtype == "float32" and len(shape) == 2 and tuple(shape) == (48, 64):
        return
    with pytest.raises(CodecError) as info:
        codec.decode(payload, s.RGBDFrame)
    assert "depth" in str(info.value)


@pytest.mark.parametrize(
    ("value", "confidence", "message"),
    [
        (np.full((2, 2), 1.5, np.float32), np.ones((2, 2), np.float32), "value must lie in"),
        (np.zeros((2, 2), np.float32), np.ones((2, 3), np.float32), "confidence is"),
        (np.zeros((2, 2), np.float32), np.full((2, 2), -0.1, np.float32), "confidence must lie in"),
    ],
)
def test_a_search_map_out_of_range_or_of_two_shapes_is_refused(
    value: np.ndarray, confidence: np.ndarray, message: str
) -> None:
    with pytest.raises(ValueError, match=message):
        s.SearchMap(
            header=s.Header(stamp_s=0.0),
            task_id="t",
            prompt="bed",
            resolution_m=0.05,
            origin_xy=(0.0, 0.0),
            value=value,
            confidence=confidence,
        )
