"""msgpack codec with an envelope naming schema and version; numpy arrays travel as raw buffers.

Wire format: a msgpack map ``{"s": schema name, "v": version, "b": body}``. Inside the body an ndarray
is a msgpack extension (type 1) whose payload is a 2-byte little-endian header length, a msgpack
header ``[dtype, shape]`` and the array's bytes in C order. Decoding wraps those bytes with
``np.frombuffer`` (no copy beyond msgpack's own). Decoding is strict: any problem raises
:class:`~sage.common.errors.CodecError` with a code and a message that says exactly what was wrong.
"""

from __future__ import annotations

import struct
from typing import Any, TypeVar

import msgpack
import numpy as np
import pydantic

from sage.common.errors import CodecError, ErrorCode
from sage.common.schemas import REGISTRY, Message

DEFAULT_MAX_BYTES = 64 * 1024 * 1024
ARRAY_EXT = 1
MAX_DIMS = 8
ALLOWED_DTYPES = frozenset(
    np.dtype(t).str
    for t in ("bool", "uint8", "int8", "uint16", "int16", "int32", "uint32", "int64", "float32", "float64")
)

M = TypeVar("M", bound=Message)


def _pack_array(array: np.ndarray) -> msgpack.ExtType:
    array = np.ascontiguousarray(array)
    if array.dtype.str not in ALLOWED_DTYPES:
        raise CodecError(ErrorCode.INVALID, f"arrays of dtype {array.dtype} cannot be encoded")
    header = msgpack.packb([array.dtype.str, list(array.shape)])
    return msgpack.ExtType(ARRAY_EXT, struct.pack("<H", len(header)) + header + array.tobytes())


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return _pack_array(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise CodecError(ErrorCode.INVALID, f"cannot encode a value of type {type(obj).__name__}")


def _ext_hook(code: int, data: bytes) -> np.ndarray:
    if code != ARRAY_EXT:
        raise CodecError(ErrorCode.MALFORMED, f"unknown msgpack extension type {code}")
    if len(data) < 2:
        raise CodecError(ErrorCode.MALFORMED, "array extension is shorter than its header")
    (header_len,) = struct.unpack_from("<H", data)
    try:
        dtype_str, shape = msgpack.unpackb(data[2 : 2 + header_len])
    except (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as exc:
        raise CodecError(ErrorCode.MALFORMED, f"array header is not valid msgpack: {exc}") from exc
    if not isinstance(dtype_str, str) or dtype_str not in ALLOWED_DTYPES:
        raise CodecError(ErrorCode.MALFORMED, f"array dtype {dtype_str!r} is not allowed")
    if (
        not isinstance(shape, list)
        or len(shape) > MAX_DIMS
        or not all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in shape)
    ):
        raise CodecError(ErrorCode.MALFORMED, f"array shape {shape!r} is not a list of non-negative integers")
    dtype = np.dtype(dtype_str)
    count = int(np.prod(shape, dtype=np.int64)) if shape else 1
    offset = 2 + header_len
    if len(data) - offset != count * dtype.itemsize:
        raise CodecError(
            ErrorCode.MALFORMED,
            f"array of shape {shape} and dtype {dtype} needs {count * dtype.itemsize} bytes, got {len(data) - offset}",
        )
    return np.frombuffer(data, dtype=dtype, count=count, offset=offset).reshape(shape)


def encode(message: Message) -> bytes:
    """Serialise a schema instance (arrays as raw buffers)."""
    body = message.model_dump(mode="python", exclude_none=False)
    return msgpack.packb({"s": message.SCHEMA, "v": message.VERSION, "b": body}, default=_default)


def decode_any(payload: bytes | bytearray | memoryview, max_bytes: int = DEFAULT_MAX_BYTES) -> Message:
    """Decode and validate a payload of any registered schema."""
    size = len(payload)
    if size > max_bytes:
        raise CodecError(ErrorCode.OVERSIZED, f"payload is {size} bytes; the limit is {max_bytes}")
    try:
        envelope = msgpack.unpackb(payload, ext_hook=_ext_hook, raw=False, strict_map_key=False)
    except CodecError:
        raise
    except (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError, msgpack.StackError) as exc:
        raise CodecError(ErrorCode.MALFORMED, f"payload is not valid msgpack: {exc}") from exc
    if not isinstance(envelope, dict) or set(envelope) != {"s", "v", "b"}:
        raise CodecError(ErrorCode.MALFORMED, "payload is not a SAGE envelope (a map of s, v and b)")
    name, version, body = envelope["s"], envelope["v"], envelope["b"]
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise CodecError(ErrorCode.UNKNOWN_SCHEMA, f"unknown schema {name!r}")
    if version != cls.VERSION:
        raise CodecError(
            ErrorCode.VERSION_MISMATCH,
            f"{name} version {version!r} received, this build speaks {cls.VERSION}",
        )
    if not isinstance(body, dict):
        raise CodecError(ErrorCode.MALFORMED, f"{name} body must be a map, got {type(body).__name__}")
    try:
        return cls.model_validate(body)
    except pydantic.ValidationError as exc:
        raise CodecError(ErrorCode.INVALID, f"invalid {name}: {_describe(exc)}") from exc
    except (ValueError, TypeError) as exc:
        raise CodecError(ErrorCode.INVALID, f"invalid {name}: {exc}") from exc


def decode(payload: bytes | bytearray | memoryview, schema: type[M], max_bytes: int = DEFAULT_MAX_BYTES) -> M:
    """Decode a payload that must be of ``schema``."""
    message = decode_any(payload, max_bytes)
    if not isinstance(message, schema):
        raise CodecError(ErrorCode.WRONG_SCHEMA, f"expected {schema.SCHEMA}, got {message.SCHEMA}")
    return message


def _describe(exc: pydantic.ValidationError) -> str:
    """One line per problem, each naming the field path, without echoing large inputs."""
    parts = []
    for err in exc.errors(include_url=False, include_input=False):
        where = ".".join(str(p) for p in err["loc"]) or "message"
        parts.append(f"{where}: {err['msg']}")
    return "; ".join(parts)
