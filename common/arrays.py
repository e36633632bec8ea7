"""Numpy arrays as typed pydantic fields.

Messages carry images, depth maps and grids. ``Annotated[np.ndarray, ArraySpec(...)]`` declares the
dtype, the shape pattern and whether non-finite values are allowed, so a message that validates is
safe to hand to a core: a wrong dtype, a wrong shape or a NaN is caught at the boundary with a message
that names the field.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import GetCoreSchemaHandler, GetJsonSchemaHandler
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import core_schema

Dim = int | None


def check_array(
    value: Any,
    dtype: str,
    shape: Sequence[Dim],
    finite: bool,
    what: str = "array",
) -> np.ndarray:
    """Return ``value`` as an ndarray of ``dtype`` and ``shape`` or raise ValueError saying what is wrong.

    ``shape`` entries of ``None`` match any length. Lists are accepted for convenience when building
    messages by hand; arrays of another dtype are rejected rather than cast, because a silent cast is
    how a float depth map in millimetres becomes a uint8 image.
    """
    expected = np.dtype(dtype)
    if isinstance(value, list | tuple):
        value = np.asarray(value, dtype=expected)
    if not isinstance(value, np.ndarray):
        raise ValueError(f"{what} must be a numpy array of {expected}, got {type(value).__name__}")
    if value.dtype != expected:
        raise ValueError(f"{what} must have dtype {expected}, got {value.dtype}")
    if value.ndim != len(shape) or any(
        e is not None and e != n for e, n in zip(shape, value.shape, strict=False)
    ):
        raise ValueError(
            f"{what} must have shape {_pattern(shape)}, got {'x'.join(map(str, value.shape)) or 'scalar'}"
        )
    if finite and expected.kind == "f" and value.size and not np.isfinite(value).all():
        bad = int(value.size - np.count_nonzero(np.isfinite(value)))
        raise ValueError(f"{what} must be finite, found {bad} NaN or infinite values")
    return value


def _pattern(shape: Sequence[Dim]) -> str:
    return "x".join("N" if e is None else str(e) for e in shape)


@dataclass(frozen=True)
class ArraySpec:
    """Pydantic metadata for an ndarray field: ``Annotated[np.ndarray, ArraySpec("uint8", (None, None, 3))]``."""

    dtype: str
    shape: tuple[Dim, ...]
    finite: bool = True

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        return core_schema.no_info_plain_validator_function(
            lambda value: check_array(value, self.dtype, self.shape, self.finite)
        )

    def __get_pydantic_json_schema__(
        self, schema: core_schema.CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        return {"type": "ndarray", "dtype": str(np.dtype(self.dtype)), "shape": _pattern(self.shape)}
