"""The base of every schema, the registry the codec finds schemas in by name, and shared parts.

Header, Pose, the prompt text type and the size limits are parts of many messages and never sent
alone, so they are not registered.
"""

from __future__ import annotations

import math
from typing import Annotated, ClassVar

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator

from sage.common.geometry.frames import check_rigid

MAX_PROMPT_CHARS = 256
MAX_NODES = 10_000

Vec3 = tuple[float, float, float]


class Message(BaseModel):
    """Base of all schemas: strict about unknown fields and non-finite floats."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=False)
    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1


REGISTRY: dict[str, type[Message]] = {}


def register(cls: type[Message]) -> type[Message]:
    """Add a schema to the codec's registry under its ``SCHEMA`` name."""
    if not cls.SCHEMA or cls.SCHEMA in REGISTRY:
        raise ValueError(f"schema name {cls.SCHEMA!r} of {cls.__name__} is empty or taken")
    REGISTRY[cls.SCHEMA] = cls
    return cls


def _prompt(value: str) -> str:
    text = value.strip()
    if not text:
        raise ValueError("a prompt must not be empty")
    if len(text) > MAX_PROMPT_CHARS:
        raise ValueError(f"a prompt is {len(text)} characters long; the limit is {MAX_PROMPT_CHARS}")
    return text


Prompt = Annotated[str, AfterValidator(_prompt)]


class Header(Message):
    """Who sent it, in which frame, when (sim or wall time in seconds) and which message of the stream."""

    SCHEMA = "sage.Header"
    robot_id: str = Field(default="robot0", min_length=1, max_length=64)
    frame_id: str = Field(default="map", max_length=64)
    stamp_s: float = Field(default=0.0, ge=0.0, allow_inf_nan=False)  # bounds: sage.common.stamps
    seq: int = Field(default=0, ge=0)


class Pose(Message):
    """Position (m) and unit quaternion (x, y, z, w) in the map frame."""

    SCHEMA = "sage.Pose"
    position: Vec3 = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @field_validator("orientation")
    @classmethod
    def _unit_quaternion(cls, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        norm = math.sqrt(sum(c * c for c in q))
        if abs(norm - 1.0) > 1e-3:
            raise ValueError(f"orientation must be a unit quaternion, its norm is {norm:.6f}")
        return q

    def to_matrix(self) -> np.ndarray:
        """4x4 homogeneous transform (the quaternion is renormalised: the schema allows a 1e-3 slack)."""
        n = math.sqrt(sum(c * c for c in self.orientation))
        x, y, z, w = (c / n for c in self.orientation)
        rot = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        out = np.eye(4)
        out[:3, :3] = rot
        out[:3, 3] = self.position
        return out

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> Pose:
        """From a 4x4 rigid transform (:func:`check_rigid`: a reflection has no quaternion)."""
        T = check_rigid(np.asarray(T, dtype=np.float64), "pose matrix")
        r = T[:3, :3]
        tr = np.trace(r)
        if tr > 0:
            s = math.sqrt(tr + 1.0) * 2
            w, x, y, z = 0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s
        elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
            s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
            w, x, y, z = (r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s
        elif r[1, 1] > r[2, 2]:
            s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
            w, x, y, z = (r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s
        else:
            s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
            w, x, y, z = (r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s
        n = math.sqrt(w * w + x * x + y * y + z * z)
        px, py, pz = (float(v) for v in T[:3, 3])
        return cls(position=(px, py, pz), orientation=(x / n, y / n, z / n, w / n))

    @classmethod
    def from_xy_yaw(cls, x: float, y: float, yaw: float, z: float = 0.0) -> Pose:
        return cls(position=(x, y, z), orientation=(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))

    @property
    def yaw(self) -> float:
        """Heading about +z (meaningful for base poses)."""
        x, y, z, w = self.orientation
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
