"""Snapshot files: round trip, verification, atomic writes, rotation, and survival of a killed writer."""

from __future__ import annotations

import hashlib
import io
import json
import os
import signal
import struct
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

import sage
from sage.services.memory.snapshot import (
    ADDED_IN_VERSION,
    MAGIC,
    MemoryState,
    SnapshotError,
    decode_state,
    encode_state,
    list_snapshots,
    newest_snapshots,
    read_snapshot,
    write_next_snapshot,
    write_snapshot,
)


def _state(blocks: int = 5, regions: int = 3, seed: int = 0) -> MemoryState:
    rng = np.random.default_rng(seed)
    return MemoryState(
        voxel_size_m=0.05,
        block_resolution=8,
        slots_per_block=64,
        embedding_dim=4,
        block_keys=np.stack([np.arange(blocks), np.zeros(blocks), np.zeros(blocks)], axis=1).astype(np.int32),
        tsdf=rng.uniform(-1, 1, (blocks, 512)).astype(np.float32),
        weight=rng.uniform(0, 5, (blocks, 512)).astype(np.float32),
        slot_local=rng.integers(0, 512, (blocks, 64)).astype(np.uint16),
        slot_label=rng.integers(0, regions + 1, (blocks, 64)).astype(np.int32),
        slot_confidence=rng.uniform(0, 1, (blocks, 64)).astype(np.float16),
        region_embeddings=rng.normal(size=(regions, 4)).astype(np.float32),
        region_weight=rng.uniform(size=regions),
        region_support=rng.integers(1, 9, regions).astype(np.int64),
        keyframe_poses=np.tile(np.eye(4), (2, 1, 1)),
        counters={"keyframes_integrated": 2},
        stamp_s=12.5,
        region_log_odds=rng.uniform(-2, 4, regions).astype(np.float32),
    )


def _assert_same(a: MemoryState, b: MemoryState) -> None:
    for name in a.array_specs():
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.counters, a.stamp_s, a.voxel_size_m) == (b.counters, b.stamp_s, b.voxel_size_m)


def test_round_trip(tmp_path: Path) -> None:
    state = _state()
    info = write_snapshot(tmp_path / "a.sagemem", state)
    loaded, read_info = read_snapshot(info.path)
    _assert_same(state, loaded)
    assert info == read_info
    assert (info.blocks, info.regions, info.keyframes) == (5, 3, 2)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_the_payload_is_a_plain_npz_without_pickles() -> None:
    data, header = encode_state(_state())
    assert data.startswith(MAGIC)
    payload = data[-int(header["payload_bytes"]) :]
    with np.load(io.BytesIO(payload), allow_pickle=False) as arrays:
        assert sorted(arrays.files) == sorted(_state().array_specs())
        assert all(arrays[name].dtype.kind != "O" for name in arrays.files)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda d: d[:-100], "payload is"),
        (lambda d: d[:-1] + bytes([d[-1] ^ 1]), "SHA-256"),
        (lambda d: b"NOTSAGE!" + d[8:], "bad magic"),
        (lambda d: d[:10], "truncated"),
        (lambda d: d.replace(b'"version": 3', b'"version": 9'), "format version 9"),
        (lambda d: d[:12] + b"[" + d[13:], "unreadable header"),
        (lambda d: d[:6], "truncated"),
    ],
)
def test_corrupt_snapshots_are_refused(damage: object, message: str) -> None:
    data, _ = encode_state(_state())
    with pytest.raises(SnapshotError, match=message):
        decode_state(damage(data))  # type: ignore[operator]


def _older_file(state: MemoryState, version: int) -> bytes:
    """The file an older build wrote: the arrays of its version only, its version in the header."""
    buffer = io.BytesIO()
    np.savez(
        buffer,
        **{
            name: getattr(state, name)
            for name in state.array_specs()
            if ADDED_IN_VERSION.get(name, 1) <= version
        },
    )
    payload = buffer.getvalue()
    _, header = encode_state(state)
    header |= {
        "version": version,
        "payload_bytes": len(payload),
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    header.pop("origin_robots")
    text = json.dumps(header, sort_keys=True).encode()
    return MAGIC + struct.pack("<I", len(text)) + text + payload


def test_a_version_1_snapshot_loads_with_its_beliefs_not_recorded() -> None:
    state = _state()
    loaded, header = decode_state(_older_file(state, 1))
    assert header["version"] == 1
    assert np.isnan(loaded.region_log_odds).all()
    assert len(loaded.region_log_odds) == len(state.region_weight)
    np.testing.assert_array_equal(loaded.region_embeddings, state.region_embeddings)
    assert not loaded.region_origins.any() and loaded.origin_robots == []


def test_a_version_2_snapshot_loads_its_beliefs_with_no_recorded_origins() -> None:
    state = _state()
    loaded, header = decode_state(_older_file(state, 2))
    assert header["version"] == 2
    np.testing.assert_array_equal(loaded.region_log_odds, state.region_log_odds)
    assert loaded.region_origins.dtype == np.uint64 and len(loaded.region_origins) == len(state.region_weight)
    assert not loaded.region_origins.any() and loaded.origin_robots == []


def test_origins_round_trip_and_must_name_their_robots() -> None:
    state = _state()
    state.origin_robots = ["robot0", "robot1"]
    state.region_origins = (np.arange(len(state.region_weight)) % 4).astype(np.uint64)
    loaded, _ = decode_state(encode_state(state)[0])
    np.testing.assert_array_equal(loaded.region_origins, state.region_origins)
    assert loaded.origin_robots == ["robot0", "robot1"]
    state.origin_robots = ["robot0"]
    with pytest.raises(ValueError, match="beyond the 1 of origin_robots"):
        encode_state(state)


def test_inconsistent_states_are_not_written() -> None:
    state = _state()
    state.tsdf = state.tsdf[:2]
    with pytest.raises(ValueError, match="tsdf has 2 rows"):
        encode_state(state)


def test_rotation_keeps_the_newest(tmp_path: Path) -> None:
    for seed in range(5):
        write_next_snapshot(tmp_path, _state(seed=seed), keep=2)
    assert [seq for seq, _ in list_snapshots(tmp_path)] == [4, 5]


def test_clearing_then_saving_cannot_rotate_the_last_good_snapshot_away(tmp_path: Path) -> None:
    good = write_next_snapshot(tmp_path, _state(seed=1), keep=2)
    for stamp in (1.0, 2.0, 3.0):  # what memory/clear and three saves once did
        empty = _state(blocks=0, regions=0)
        empty.stamp_s = stamp
        write_next_snapshot(tmp_path, empty, keep=2)
    assert [seq for seq, _ in list_snapshots(tmp_path)] == [1, 3, 4]
    _assert_same(read_snapshot(good.path)[0], _state(seed=1))


def test_rotation_protects_the_newest_snapshot_that_loads_not_one_that_is_corrupt(tmp_path: Path) -> None:
    write_next_snapshot(tmp_path, _state(seed=1), keep=1)
    second = write_next_snapshot(tmp_path, _state(seed=2), keep=5)
    second.path.write_bytes(second.path.read_bytes()[:-10])  # corrupted on disk later
    write_next_snapshot(tmp_path, _state(blocks=0, regions=0), keep=1)
    assert [seq for seq, _ in list_snapshots(tmp_path)] == [1, 3]


def test_an_unchanged_memory_is_not_written_twice(tmp_path: Path) -> None:
    first = write_next_snapshot(tmp_path, _state(seed=1), keep=3)
    again = write_next_snapshot(tmp_path, _state(seed=1), keep=3)
    assert again.path == first.path and len(list_snapshots(tmp_path)) == 1


def test_reads_refuse_fifos_links_and_oversized_files_without_blocking(tmp_path: Path) -> None:
    good = write_snapshot(tmp_path / "good.sagemem", _state())
    os.mkfifo(tmp_path / "pipe.sagemem")
    os.symlink(good.path, tmp_path / "link.sagemem")
    start = time.monotonic()
    for name in ("pipe", "link"):
        with pytest.raises(SnapshotError, match="is not a regular file"):
            read_snapshot(tmp_path / f"{name}.sagemem")
    with pytest.raises(SnapshotError, match=f"is {good.bytes} bytes; the limit is {good.bytes - 1}"):
        read_snapshot(good.path, max_bytes=good.bytes - 1)
    assert time.monotonic() - start < 1.0
    assert read_snapshot(good.path, max_bytes=good.bytes)[1].sha256 == good.sha256


def test_newest_valid_snapshot_wins_and_leftovers_are_removed(tmp_path: Path) -> None:
    write_next_snapshot(tmp_path, _state(seed=1), keep=5)
    good = write_next_snapshot(tmp_path, _state(seed=2), keep=5)
    # a writer killed mid-way: a partial temporary file, and a newest snapshot cut short
    (tmp_path / ".memory-00000003.sagemem.tmp-4242").write_bytes(b"SAGEMEM\0partial")
    data, _ = encode_state(_state(seed=3))
    (tmp_path / "memory-00000003.sagemem").write_bytes(data[: len(data) // 2])
    state, info = next(newest_snapshots(tmp_path))
    assert info.path == good.path
    _assert_same(state, _state(seed=2))
    assert not (tmp_path / ".memory-00000003.sagemem.tmp-4242").exists()


_WRITER = """
import sys
import numpy as np
from sage.services.memory.snapshot import MemoryState, write_next_snapshot

blocks = 4000
rng = np.random.default_rng(0)
state = MemoryState(
    voxel_size_m=0.05, block_resolution=8, slots_per_block=64, embedding_dim=4,
    block_keys=np.stack([np.arange(blocks), np.zeros(blocks), np.zeros(blocks)], axis=1).astype(np.int32),
    tsdf=rng.uniform(-1, 1, (blocks, 512)).astype(np.float32),
    weight=np.ones((blocks, 512), np.float32),
    slot_local=np.zeros((blocks, 64), np.uint16), slot_label=np.zeros((blocks, 64), np.int32),
    slot_confidence=np.zeros((blocks, 64), np.float16),
    region_embeddings=np.zeros((0, 4), np.float32), region_weight=np.zeros(0), region_support=np.zeros(0, np.int64),
    keyframe_poses=np.zeros((0, 4, 4)),
)
while True:
    state.stamp_s += 1.0
    write_next_snapshot(sys.argv[1], state, keep=1000)
"""


@pytest.mark.slow
def test_a_writer_killed_mid_snapshot_leaves_the_previous_one_loadable(tmp_path: Path) -> None:
    root = Path(sage.__file__).resolve().parent.parent
    env = dict(os.environ, PYTHONPATH=str(root))
    writer = subprocess.Popen([sys.executable, "-c", textwrap.dedent(_WRITER), str(tmp_path)], env=env)
    try:
        deadline = time.monotonic() + 60.0
        while len(list_snapshots(tmp_path)) < 2 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert len(list_snapshots(tmp_path)) >= 2, "the writer produced no snapshots"
        # kill while the next snapshot is being written: wait for its temporary file when possible
        while (
            not any(p.name.startswith(".memory-") for p in tmp_path.iterdir()) and time.monotonic() < deadline
        ):
            time.sleep(0.001)
    finally:
        writer.send_signal(signal.SIGKILL)
        writer.wait()
    snapshots = list_snapshots(tmp_path)
    for _, path in snapshots:  # every file under a final name is complete: rename is atomic
        read_snapshot(path)
    state, info = next(newest_snapshots(tmp_path))
    assert info.path == snapshots[-1][1]
    assert state.tsdf.shape == (4000, 512)
    assert not any(p.name.startswith(".memory-") for p in tmp_path.iterdir())
