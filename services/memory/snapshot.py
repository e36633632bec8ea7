"""Memory snapshots on disk: a versioned, checksummed file written atomically, never pickled.

File layout: the 8-byte magic ``SAGEMEM\\0``, a little-endian uint32 header length, a UTF-8 JSON header,
then the payload, an uncompressed ``.npz`` of plain arrays. The header carries the format version, the
payload's length and SHA-256, and what the payload holds. Reading verifies magic, version, length and
checksum before ``np.load(..., allow_pickle=False)`` touches the payload, then checks every array's
dtype and shape. Version 2 added ``region_log_odds`` (each region's belief, :mod:`.revision`); a
version 1 file is still read, its beliefs marked as not recorded (NaN), which the core starts at
``revision.initial_log_odds``. Version 3 added ``region_origins`` (each region's bitmask of the
robots that contributed to it, :mod:`.origins`) and the header's ``origin_robots`` (the robot id of
each bit); regions of older files have no recorded origin (mask 0).

Writing goes to a hidden temporary file in the same folder, is flushed and fsynced, then renamed over
the final name (``os.replace`` is atomic on POSIX) and the folder is fsynced. A process killed at any
point leaves either the previous snapshots untouched or a new complete one, plus at worst a temporary
file that readers ignore and the next start removes. In a snapshot folder, files are named
``memory-<sequence>.sagemem``; the newest valid one is restored and corrupt ones are skipped with a
warning. Rotation keeps the ``keep`` newest and, beyond them, the newest snapshot that verifies and
holds a map, so a clear followed by saves cannot rotate the last good memory away; a snapshot whose
content equals the newest one is not written twice.

Files are read with :func:`read_regular`: opened without following a link and without blocking (a
FIFO cannot stall the reader), refused unless regular, and refused beyond a size limit before a byte is
read.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import re
import secrets
import stat
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sage.common.bounded_text import echo
from sage.common.errors import ErrorCode

log = logging.getLogger(__name__)

MAGIC = b"SAGEMEM\0"
FORMAT_NAME = "sage-memory-snapshot"
FORMAT_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)
MAX_HEADER_BYTES = 1 << 20
SNAPSHOT_PATTERN = re.compile(r"^memory-(\d{8})\.sagemem$")
TEMP_PATTERN = re.compile(r"^\..+\.sagemem\.tmp-[0-9a-f]+$")
ARRAY_NAMES = (
    "block_keys",
    "tsdf",
    "weight",
    "slot_local",
    "slot_label",
    "slot_confidence",
    "region_embeddings",
    "region_weight",
    "region_support",
    "keyframe_poses",
    "region_log_odds",
    "region_origins",
)
ADDED_IN_VERSION = {"region_log_odds": 2, "region_origins": 3}


class SnapshotError(ValueError):
    """A snapshot file that cannot be used; the message says which file and what is wrong with it.

    ``reason`` is the same without the file's path (what a reply to a peer may say), ``code`` the
    :class:`~sage.common.errors.ErrorCode` it maps to.
    """

    def __init__(self, source: str, reason: str, code: ErrorCode = ErrorCode.FAILED) -> None:
        super().__init__(f"{source} {reason}")
        self.reason = reason
        self.code = code


@dataclass
class MemoryState:
    """Everything a memory holds, as plain arrays (``n`` blocks of ``V`` voxels and ``S`` slots, ``R``
    regions of dimension ``D``, ``K`` keyframes).

    The geometry settings travel with the data, because a state is only meaningful in a volume of the
    same voxel size, block resolution and slot count. ``region_log_odds`` left out (empty) means "not
    recorded": NaN for every region; ``region_origins`` left out means no recorded origin (0). Bit ``i``
    of an origin mask stands for ``origin_robots[i]``.
    """

    voxel_size_m: float
    block_resolution: int
    slots_per_block: int
    embedding_dim: int
    block_keys: np.ndarray  # (n, 3) int32
    tsdf: np.ndarray  # (n, V) float32
    weight: np.ndarray  # (n, V) float32
    slot_local: np.ndarray  # (n, S) uint16
    slot_label: np.ndarray  # (n, S) int32
    slot_confidence: np.ndarray  # (n, S) float16
    region_embeddings: np.ndarray  # (R, D) float32
    region_weight: np.ndarray  # (R,) float64
    region_support: np.ndarray  # (R,) int64
    keyframe_poses: np.ndarray  # (K, 4, 4) float64
    counters: dict[str, int] = field(default_factory=dict)
    stamp_s: float = 0.0
    region_log_odds: np.ndarray = field(
        default_factory=lambda: np.zeros(0, np.float32)
    )  # (R,); NaN: not recorded
    region_origins: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint64))  # (R,); 0: none
    origin_robots: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        if isinstance(self.region_log_odds, np.ndarray) and self.region_log_odds.size == 0:
            self.region_log_odds = np.full(len(self.region_weight), np.nan, np.float32)
        if isinstance(self.region_origins, np.ndarray) and self.region_origins.size == 0:
            self.region_origins = np.zeros(len(self.region_weight), np.uint64)

    def array_specs(self) -> dict[str, tuple[str, tuple[int | None, ...]]]:
        """Expected dtype and shape of each array (``None``: the length that array defines)."""
        v, s, d = self.block_resolution**3, self.slots_per_block, self.embedding_dim
        specs: dict[str, tuple[str, tuple[int | None, ...]]] = {
            "block_keys": ("int32", (None, 3)),
            "tsdf": ("float32", (None, v)),
            "weight": ("float32", (None, v)),
            "slot_local": ("uint16", (None, s)),
            "slot_label": ("int32", (None, s)),
            "slot_confidence": ("float16", (None, s)),
            "region_embeddings": ("float32", (None, d)),
            "region_weight": ("float64", (None,)),
            "region_support": ("int64", (None,)),
            "keyframe_poses": ("float64", (None, 4, 4)),
            "region_log_odds": ("float32", (None,)),
            "region_origins": ("uint64", (None,)),
        }
        return {name: specs[name] for name in ARRAY_NAMES}

    def validate(self) -> None:
        """Raise ValueError unless dtypes, shapes and lengths agree."""
        lengths = {"block": len(self.block_keys), "region": len(self.region_weight)}
        group = {"block_keys": "block", "tsdf": "block", "weight": "block", "slot_local": "block"}
        group |= {"slot_label": "block", "slot_confidence": "block"}
        group |= {"region_embeddings": "region", "region_weight": "region", "region_support": "region"}
        group |= {"region_log_odds": "region", "region_origins": "region"}
        for name, (dtype, shape) in self.array_specs().items():
            array = getattr(self, name)
            if not isinstance(array, np.ndarray) or array.dtype != np.dtype(dtype):
                raise ValueError(
                    f"{name} must be a {dtype} array, got {getattr(array, 'dtype', type(array))}"
                )
            if array.ndim != len(shape) or any(
                e is not None and e != a for e, a in zip(shape, array.shape, strict=True)
            ):
                raise ValueError(f"{name} has shape {array.shape}, expected {shape}")
            if name in group and len(array) != lengths[group[name]]:
                raise ValueError(f"{name} has {len(array)} rows, expected {lengths[group[name]]}")
        if self.slot_label.size and (self.slot_label.min() < 0 or self.slot_label.max() > lengths["region"]):
            raise ValueError(f"slot labels must lie in 0..{lengths['region']}")
        robots = self.origin_robots
        if len(robots) > 64 or len(set(robots)) != len(robots) or not all(isinstance(r, str) for r in robots):
            raise ValueError(f"origin_robots must be at most 64 distinct robot ids, got {echo(robots)}")
        if len(robots) < 64 and self.region_origins.size and int(self.region_origins.max()) >> len(robots):
            raise ValueError(f"region origins name robots beyond the {len(robots)} of origin_robots")


@dataclass(frozen=True)
class SnapshotInfo:
    """A snapshot written or read: where, how big, its checksum and what it holds."""

    path: Path
    bytes: int
    sha256: str
    blocks: int
    regions: int
    keyframes: int
    stamp_s: float


def encode_state(state: MemoryState) -> tuple[bytes, dict[str, Any]]:
    """The file's bytes and its header."""
    state.validate()
    buffer = io.BytesIO()
    np.savez(buffer, **{name: getattr(state, name) for name in ARRAY_NAMES})
    payload = buffer.getvalue()
    header: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "payload_bytes": len(payload),
        "sha256": hashlib.sha256(payload).hexdigest(),
        "voxel_size_m": state.voxel_size_m,
        "block_resolution": state.block_resolution,
        "slots_per_block": state.slots_per_block,
        "embedding_dim": state.embedding_dim,
        "blocks": len(state.block_keys),
        "regions": len(state.region_weight),
        "keyframes": len(state.keyframe_poses),
        "counters": {k: int(v) for k, v in state.counters.items()},
        "stamp_s": float(state.stamp_s),
        "origin_robots": list(state.origin_robots),
    }
    text = json.dumps(header, sort_keys=True).encode()
    return MAGIC + struct.pack("<I", len(text)) + text + payload, header


def decode_state(data: bytes, source: str = "snapshot") -> tuple[MemoryState, dict[str, Any]]:
    """Verify and unpack a snapshot's bytes; raises :class:`SnapshotError` saying what is wrong."""
    prefix = len(MAGIC) + 4
    if data[: len(MAGIC)] != MAGIC[: len(data)]:
        raise SnapshotError(source, "is not a SAGE memory snapshot (bad magic)")
    if len(data) < prefix:
        raise SnapshotError(source, f"is truncated: {len(data)} bytes")
    (header_len,) = struct.unpack_from("<I", data, len(MAGIC))
    if header_len > MAX_HEADER_BYTES or prefix + header_len > len(data):
        raise SnapshotError(source, f"is truncated or its header length ({header_len}) is invalid")
    try:
        header = json.loads(data[prefix : prefix + header_len])
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SnapshotError(source, f"has an unreadable header: {exc}") from exc
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise SnapshotError(source, f"header does not name the format {FORMAT_NAME}")
    version = header.get("version")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        raise SnapshotError(
            source,
            f"has format version {echo(version)}; this build reads versions "
            f"{', '.join(map(str, READABLE_VERSIONS))}",
        )
    payload = data[prefix + header_len :]
    if len(payload) != header.get("payload_bytes"):
        raise SnapshotError(
            source, f"payload is {len(payload)} bytes, the header says {echo(header.get('payload_bytes'))}"
        )
    if hashlib.sha256(payload).hexdigest() != header.get("sha256"):
        raise SnapshotError(source, "payload does not match its SHA-256 checksum")
    try:
        with np.load(io.BytesIO(payload), allow_pickle=False) as arrays:
            loaded = {name: arrays[name] for name in arrays.files}
        state = MemoryState(
            voxel_size_m=float(header["voxel_size_m"]),
            block_resolution=int(header["block_resolution"]),
            slots_per_block=int(header["slots_per_block"]),
            embedding_dim=int(header["embedding_dim"]),
            counters={str(k): int(v) for k, v in dict(header.get("counters", {})).items()},
            stamp_s=float(header.get("stamp_s", 0.0)),
            origin_robots=list(header.get("origin_robots", [])),
            **{name: loaded[name] for name in ARRAY_NAMES if version >= ADDED_IN_VERSION.get(name, 1)},
        )
        state.validate()
    except (KeyError, TypeError, ValueError, OSError) as exc:
        raise SnapshotError(source, f"content is invalid: {exc}") from exc
    return state, header


def write_snapshot(path: str | Path, state: MemoryState) -> SnapshotInfo:
    """Write ``state`` to ``path`` atomically (temporary file, fsync, rename, fsync of the folder)."""
    data, header = encode_state(state)
    return _write_encoded(Path(path), data, header)


def _write_encoded(target: Path, data: bytes, header: dict[str, Any]) -> SnapshotInfo:
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = target.with_name(f".{target.name}.tmp-{secrets.token_hex(8)}")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC
    try:
        with open(os.open(temp, flags, 0o600), "wb") as file:
            file.write(data)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temp, target)
    finally:
        temp.unlink(missing_ok=True)
    _fsync_folder(target.parent)
    return _info(target, len(data), header)


def read_regular(path: Path, max_bytes: int | None = None) -> bytes:
    """The bytes of ``path`` if it is a regular file of at most ``max_bytes``; never follows a final
    symbolic link and never blocks on a FIFO or device (``FileNotFoundError`` when there is no file)."""
    flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        if isinstance(exc, FileNotFoundError):
            raise
        raise SnapshotError(str(path), "is not a regular file", ErrorCode.BAD_REQUEST) from exc
    with open(fd, "rb", closefd=True) as file:
        info = os.fstat(file.fileno())
        if not stat.S_ISREG(info.st_mode):
            raise SnapshotError(str(path), "is not a regular file", ErrorCode.BAD_REQUEST)
        if max_bytes is not None and info.st_size > max_bytes:
            raise SnapshotError(
                str(path), f"is {info.st_size} bytes; the limit is {max_bytes}", ErrorCode.OVERSIZED
            )
        data = file.read(info.st_size + 1 if max_bytes is None else max_bytes + 1)
    if max_bytes is not None and len(data) > max_bytes:  # grew while being read
        raise SnapshotError(str(path), f"is over the limit of {max_bytes} bytes", ErrorCode.OVERSIZED)
    return data


def read_snapshot(path: str | Path, max_bytes: int | None = None) -> tuple[MemoryState, SnapshotInfo]:
    """Read and verify a snapshot file (see :func:`read_regular`)."""
    source = Path(path)
    try:
        data = read_regular(source, max_bytes)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise SnapshotError(str(source), f"cannot be read: {exc.strerror}") from exc
    state, header = decode_state(data, str(source))
    return state, _info(source, len(data), header)


def list_snapshots(directory: str | Path) -> list[tuple[int, Path]]:
    """(sequence, path) of the numbered snapshot files in ``directory`` (links not followed), oldest first."""
    folder = Path(directory)
    if not folder.is_dir():
        return []
    found = []
    with os.scandir(folder) as entries:
        for entry in entries:
            match = SNAPSHOT_PATTERN.match(entry.name)
            if match and entry.is_file(follow_symlinks=False):
                found.append((int(match.group(1)), Path(entry.path)))
    return sorted(found)


def write_next_snapshot(
    directory: str | Path, state: MemoryState, keep: int, max_bytes: int | None = None
) -> SnapshotInfo:
    """Write the next numbered snapshot in ``directory`` and rotate (see the module docstring).

    When ``state`` encodes to the same file as the newest snapshot (payload, counters and stamp),
    nothing is written and that snapshot's info is returned.
    """
    existing = list_snapshots(directory)
    data, header = encode_state(state)
    if existing:
        newest = _header_of(existing[-1][1])
        if newest is not None and newest == json.loads(json.dumps(header)):  # same payload, counters, stamp
            return _info(existing[-1][1], existing[-1][1].stat().st_size, newest)
    sequence = existing[-1][0] + 1 if existing else 1
    info = _write_encoded(Path(directory) / f"memory-{sequence:08d}.sagemem", data, header)
    snapshots = list_snapshots(directory)
    kept = {path for _, path in snapshots[-keep:]}
    kept |= _newest_good(snapshots, max_bytes)
    for _, old in snapshots:
        if old not in kept:
            old.unlink(missing_ok=True)
    return info


def _newest_good(snapshots: list[tuple[int, Path]], max_bytes: int | None) -> set[Path]:
    """The newest snapshot that verifies and holds at least one block (empty set when none does)."""
    for _, path in reversed(snapshots):
        header = _header_of(path)
        if header is None or not header.get("blocks"):
            continue
        try:
            read_snapshot(path, max_bytes)
        except (SnapshotError, OSError):
            continue
        return {path}
    return set()


def _header_of(path: Path) -> dict[str, Any] | None:
    """The JSON header of snapshot ``path`` (reads only the header); None when it has none."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC)
        with open(fd, "rb") as file:
            if not stat.S_ISREG(os.fstat(file.fileno()).st_mode):
                return None
            prefix = file.read(len(MAGIC) + 4)
            if len(prefix) < len(MAGIC) + 4 or prefix[: len(MAGIC)] != MAGIC:
                return None
            (length,) = struct.unpack_from("<I", prefix, len(MAGIC))
            header = json.loads(file.read(min(length, MAX_HEADER_BYTES)))
    except (OSError, ValueError):
        return None
    return header if isinstance(header, dict) else None


def newest_snapshots(
    directory: str | Path, max_bytes: int | None = None
) -> Iterator[tuple[MemoryState, SnapshotInfo]]:
    """Valid numbered snapshots in ``directory``, newest first; unusable ones are skipped with a warning.

    Temporary files left by a writer that was killed are removed first.
    """
    folder = Path(directory)
    if not folder.is_dir():
        return
    for entry in folder.iterdir():
        if TEMP_PATTERN.match(entry.name):
            log.warning("removing %s, left by a snapshot write that did not finish", entry)
            entry.unlink(missing_ok=True)
    for _, path in reversed(list_snapshots(folder)):
        try:
            yield read_snapshot(path, max_bytes)
        except (SnapshotError, OSError) as exc:
            log.warning("skipping snapshot %s: %s", path, exc)


def _info(path: Path, size: int, header: dict[str, Any]) -> SnapshotInfo:
    return SnapshotInfo(
        path=path,
        bytes=size,
        sha256=str(header["sha256"]),
        blocks=int(header["blocks"]),
        regions=int(header["regions"]),
        keyframes=int(header["keyframes"]),
        stamp_s=float(header["stamp_s"]),
    )


def _fsync_folder(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
