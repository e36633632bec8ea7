"""What the robot's sensors give: RGB-D frames (raw and compressed), the occupancy grid, the base pose.

The RGB-D frame is validated by the cores' own rule, so a frame that decodes is one every consumer
accepts.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from sage.common.arrays import ArraySpec
from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.geometry.grid import OCCUPIED, UNKNOWN
from sage.common.geometry.rgbd import check_rgbd
from sage.common.schemas.base import Header, Message, Pose, register
from sage.common.sim_truth import SimTruth


class CameraIntrinsics(Message):
    """Pinhole intrinsics in pixels (DESIGN.md: pixel centres at u + 0.5)."""

    SCHEMA = "sage.CameraIntrinsics"
    width: int = Field(gt=0, le=8192)
    height: int = Field(gt=0, le=8192)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_K(cls, K: np.ndarray, width: int, height: int) -> CameraIntrinsics:
        return cls(width=width, height=height, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2])

    @classmethod
    def from_hfov(cls, width: int, height: int, hfov_deg: float) -> CameraIntrinsics:
        """Square pixels, principal point at the image centre (:func:`pinhole_from_hfov`)."""
        return cls.from_K(pinhole_from_hfov(width, height, hfov_deg), width, height)


@register
class SimTruthMsg(Message):
    """The simulator's instance ids for a frame (see ``sage.common.sim_truth``)."""

    SCHEMA = "sage.SimTruth"
    instance_ids: Annotated[np.ndarray, ArraySpec("int32", (None, None))]
    categories: dict[int, str] = Field(default_factory=dict, max_length=4096)
    room_type: str = Field(default="", max_length=64)


@register
class RGBDFrame(Message):
    """One colour + depth frame with the camera pose in the map frame.

    Depth may hold NaN or infinity (real sensors do); consumers treat those, zero and values beyond
    their range as no return. Negative depth, a mismatched image or truth size are refused here, by the
    same rule the cores apply (:func:`check_rgbd`).
    """

    SCHEMA = "sage.RGBDFrame"
    header: Header
    intrinsics: CameraIntrinsics
    camera_pose: Pose
    rgb: Annotated[np.ndarray, ArraySpec("uint8", (None, None, 3))]
    depth: Annotated[np.ndarray, ArraySpec("float32", (None, None), finite=False)]
    truth: SimTruthMsg | None = None

    @model_validator(mode="after")
    def _consistent(self) -> RGBDFrame:
        """The cores' frame rule (:func:`check_rgbd`), so a frame that decodes is one they accept."""
        truth_ids = None if self.truth is None else self.truth.instance_ids
        check_rgbd(self.rgb, self.depth, self.intrinsics.K, self.camera_pose.to_matrix(), truth_ids)
        h, w = self.depth.shape
        if (self.intrinsics.width, self.intrinsics.height) != (w, h):
            raise ValueError(
                f"intrinsics are for {self.intrinsics.width}x{self.intrinsics.height} but the image is {w}x{h}"
            )
        return self

    def sim_truth(self) -> SimTruth | None:
        """The simulator's labels in the form the cores take, or None for a real camera's frame."""
        if self.truth is None:
            return None
        return SimTruth(self.truth.instance_ids, self.truth.categories, self.truth.room_type)

    @property
    def T_map_cam(self) -> np.ndarray:
        return self.camera_pose.to_matrix()


@register
class CompressedRGBDFrame(Message):
    """An RGB-D frame for a remote consumer (the memory on another machine): depth lossless at 1 mm.

    Built and read by :mod:`sage.common.frame_compression`; ``truth_ids`` are the simulator's instance
    ids as zlib-compressed little-endian int32 (empty for a real camera).
    """

    SCHEMA = "sage.CompressedRGBDFrame"
    header: Header
    intrinsics: CameraIntrinsics
    camera_pose: Pose
    rgb_codec: Literal["png", "jpeg", "raw"]
    rgb: bytes = Field(max_length=64 * 1024 * 1024)
    depth_codec: Literal["zlib", "png"]
    depth: bytes = Field(max_length=64 * 1024 * 1024)
    truth_ids: bytes = Field(default=b"", max_length=64 * 1024 * 1024)
    categories: dict[int, str] = Field(default_factory=dict, max_length=4096)
    room_type: str = Field(default="", max_length=64)


@register
class OccupancyGrid(Message):
    """2D grid (int8: -1 unknown, 0 free, 100 occupied), indexed [row=iy, col=ix] from ``origin_xy``."""

    SCHEMA = "sage.OccupancyGrid"
    header: Header
    resolution_m: float = Field(gt=0.0, le=10.0)
    origin_xy: tuple[float, float]
    data: Annotated[np.ndarray, ArraySpec("int8", (None, None))]

    @field_validator("data")
    @classmethod
    def _values(cls, data: np.ndarray) -> np.ndarray:
        if data.size and (data.min() < UNKNOWN or data.max() > OCCUPIED):  # ROS: -1 or a percentage
            raise ValueError(f"occupancy values must lie in [-1, 100], got [{data.min()}, {data.max()}]")
        return data


@register
class PoseStamped(Message):
    """The robot base pose in the map frame."""

    SCHEMA = "sage.PoseStamped"
    header: Header
    pose: Pose
