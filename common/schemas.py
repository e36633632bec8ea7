"""Versioned message schemas: every payload that crosses a process boundary is one of these.

Each schema has a registered name and version (``SCHEMA``, ``VERSION``) that travel in the codec's
envelope, so a receiver can refuse a message it does not understand instead of misreading it. Floats
must be finite (``allow_inf_nan=False``) except where a field says otherwise (raw sensor depth).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, ClassVar, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, field_validator, model_validator

from sage.common.arrays import ArraySpec
from sage.common.geometry.camera import pinhole_from_hfov
from sage.common.geometry.frames import check_rigid
from sage.common.geometry.rgbd import check_rgbd
from sage.common.sim_truth import SimTruth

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
    stamp_s: float = Field(default=0.0, ge=0.0)
    seq: int = Field(default=0, ge=0)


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
        if data.size and (data.min() < -1 or data.max() > 100):
            raise ValueError(f"occupancy values must lie in [-1, 100], got [{data.min()}, {data.max()}]")
        return data


@register
class PoseStamped(Message):
    """The robot base pose in the map frame."""

    SCHEMA = "sage.PoseStamped"
    header: Header
    pose: Pose


@register
class TaskPrompt(Message):
    """The current search target, latched for late joiners (scorer, detector follow it)."""

    SCHEMA = "sage.TaskPrompt"
    header: Header
    task_id: str = Field(min_length=1, max_length=64)
    prompt: Prompt
    zero_shot_prompt: Prompt | None = None

    @property
    def prompts(self) -> list[str]:
        """Prompts the scorer scores: the target, then the value-map prompt when given."""
        return [self.prompt] if self.zero_shot_prompt is None else [self.prompt, self.zero_shot_prompt]


@register
class Similarity(Message):
    """Image-text cosine similarity of one frame per prompt (scorer output)."""

    SCHEMA = "sage.Similarity"
    header: Header
    task_id: str
    prompts: list[str] = Field(min_length=1, max_length=8)
    values: list[float] = Field(min_length=1, max_length=8)
    camera_pose: Pose
    frame_seq: int = Field(ge=0)

    @model_validator(mode="after")
    def _paired(self) -> Similarity:
        if len(self.prompts) != len(self.values):
            raise ValueError(f"{len(self.prompts)} prompts but {len(self.values)} values")
        if any(not -1.0 <= v <= 1.0 for v in self.values):
            raise ValueError(f"cosine similarities must lie in [-1, 1], got {self.values}")
        return self


NodeSource = Literal["frontier", "memory", "detection"]


class GraphNode(Message):
    """A semantic hypothesis ``(id, position, score, source, observed)``; detections add eq. 38's terms."""

    SCHEMA = "sage.GraphNode"
    id: int = Field(ge=0)
    position: Vec3
    score: float = Field(ge=0.0, le=1.0)
    source: NodeSource
    observed: bool = True
    instance_id: int | None = None
    n_points: int = Field(default=0, ge=0)
    s_det: float | None = Field(default=None, ge=0.0, le=1.0)
    s_map: float | None = Field(default=None, ge=0.0, le=1.0)
    s_mem: float | None = Field(default=None, ge=0.0, le=1.0)
    s_fused: float | None = Field(default=None, ge=0.0, le=1.0)


@register
class NodeArray(Message):
    """Graph nodes of one source for one prompt (detector output, memory reply, coordinator view)."""

    SCHEMA = "sage.NodeArray"
    header: Header
    task_id: str = ""
    prompt: str = ""
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    frame_seq: int = Field(default=0, ge=0)


@register
class Detections(Message):
    """2D detections of one frame (boxes xyxy in pixels), with their lifted 3D nodes."""

    SCHEMA = "sage.Detections"
    header: Header
    task_id: str
    prompt: str
    boxes: Annotated[np.ndarray, ArraySpec("float32", (None, 4))]
    scores: Annotated[np.ndarray, ArraySpec("float32", (None,))]
    labels: list[str]
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    frame_seq: int = Field(ge=0)

    @model_validator(mode="after")
    def _paired(self) -> Detections:
        n = self.boxes.shape[0]
        if self.scores.shape[0] != n or len(self.labels) != n:
            raise ValueError(f"{n} boxes, {self.scores.shape[0]} scores and {len(self.labels)} labels differ")
        return self


@register
class Image(Message):
    """An encoded picture (JPEG or PNG): detector overlays, search captures."""

    SCHEMA = "sage.Image"
    header: Header
    encoding: Literal["jpeg", "png"]
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    data: bytes = Field(max_length=32 * 1024 * 1024)


@register
class ImageSet(Message):
    """Named pictures (``sage view``: value map, exploration map, nodes, trajectory)."""

    SCHEMA = "sage.ImageSet"
    images: dict[str, Image] = Field(default_factory=dict, max_length=64)


@register
class SearchRequest(Message):
    """Start a search (thesis section 3.6: prompt, optional zero-shot prompt, time limit, thresholds)."""

    SCHEMA = "sage.SearchRequest"
    prompt: Prompt
    zero_shot_prompt: Prompt | None = None
    time_limit_s: float = Field(default=300.0, gt=0.0, le=24 * 3600.0)
    soft_threshold: float = Field(default=0.6, ge=0.0, le=1.0)
    hard_threshold: float = Field(default=0.8, ge=0.0, le=1.0)

    @model_validator(mode="after")
    def _ordered(self) -> SearchRequest:
        if self.hard_threshold < self.soft_threshold:
            raise ValueError(
                f"hard_threshold {self.hard_threshold} is below soft_threshold {self.soft_threshold}"
            )
        return self


@register
class SearchAccepted(Message):
    SCHEMA = "sage.SearchAccepted"
    task_id: str


@register
class TaskRef(Message):
    """Names a task (cancel, status and result requests)."""

    SCHEMA = "sage.TaskRef"
    task_id: str = Field(default="", max_length=64)


SearchPhase = Literal["idle", "starting", "exploring", "observing", "approaching", "verifying", "done"]
SearchOutcome = Literal["running", "found", "not_found", "timeout", "canceled"]


@register
class SearchStatus(Message):
    """Progress of a search, streamed while it runs."""

    SCHEMA = "sage.SearchStatus"
    header: Header
    task_id: str
    prompt: str
    phase: SearchPhase
    outcome: SearchOutcome = "running"
    goal: Vec3 | None = None
    best_detection: float = Field(default=0.0, ge=0.0, le=1.0)
    best_frontier: float = Field(default=0.0, ge=0.0, le=1.0)
    best_memory: float = Field(default=0.0, ge=0.0, le=1.0)
    elapsed_s: float = Field(default=0.0, ge=0.0)
    sources_alive: dict[str, bool] = Field(default_factory=dict)
    message: str = ""


@register
class SearchResult(Message):
    """How a search ended, where the robot stopped, how far it drove, and what it saw."""

    SCHEMA = "sage.SearchResult"
    task_id: str
    prompt: str
    outcome: SearchOutcome
    reason: str = ""
    start_pose: Pose
    final_pose: Pose
    target_position: Vec3 | None = None
    path_length_m: float = Field(ge=0.0)
    elapsed_s: float = Field(ge=0.0)
    image: Image | None = None


@register
class MemoryQuery(Message):
    """Text query against the semantic memory (DESIGN.md: top-k region retrieval)."""

    SCHEMA = "sage.MemoryQuery"
    prompt: Prompt
    top_k: int = Field(default=10, ge=1, le=100)
    with_points: bool = False


@register
class MemoryReply(Message):
    """Memory graph nodes for a query, optionally with the semantic point cloud behind them."""

    SCHEMA = "sage.MemoryReply"
    prompt: str
    nodes: list[GraphNode] = Field(default_factory=list, max_length=MAX_NODES)
    points: Annotated[np.ndarray, ArraySpec("float32", (None, 3))] | None = None
    point_scores: Annotated[np.ndarray, ArraySpec("float32", (None,))] | None = None
    latency_s: float = Field(default=0.0, ge=0.0)


@register
class MemoryPath(Message):
    """Save or load a snapshot; an empty path means the configured snapshot directory."""

    SCHEMA = "sage.MemoryPath"
    path: str = Field(default="", max_length=4096)


@register
class MemoryStats(Message):
    """What the memory holds, and whether its block budget is exhausted."""

    SCHEMA = "sage.MemoryStats"
    keyframes_integrated: int = Field(ge=0)
    frames_received: int = Field(default=0, ge=0)
    blocks_used: int = Field(ge=0)
    block_budget: int = Field(ge=0)
    budget_exhausted: bool
    regions: int = Field(ge=0)
    bytes_held: int = Field(ge=0)
    device: str
    last_snapshot: str = ""


@register
class Empty(Message):
    """A request or reply with no content (clear, stats)."""

    SCHEMA = "sage.Empty"


@register
class Ack(Message):
    SCHEMA = "sage.Ack"
    ok: bool = True
    message: str = ""


@register
class NavGoal(Message):
    """navigate_to_pose: a base goal; ``yaw`` None keeps the arrival heading."""

    SCHEMA = "sage.NavGoal"
    request_id: str = Field(default="", max_length=128, description="names the action for nav/cancel")
    x: float
    y: float
    yaw: float | None = None
    timeout_s: float = Field(default=60.0, gt=0.0, le=3600.0)


@register
class NavSpin(Message):
    """spin: rotate in place by ``angle_rad`` (positive counter-clockwise)."""

    SCHEMA = "sage.NavSpin"
    request_id: str = Field(default="", max_length=128, description="names the action for nav/cancel")
    angle_rad: float = Field(ge=-4 * math.pi, le=4 * math.pi)
    timeout_s: float = Field(default=20.0, gt=0.0, le=3600.0)


@register
class NavCancel(Message):
    """Cancel the navigation action started by the request with this id (no effect once it ended)."""

    SCHEMA = "sage.NavCancel"
    request_id: str = Field(min_length=1, max_length=128)


NavState = Literal["succeeded", "failed", "timeout", "canceled"]


@register
class NavResult(Message):
    """How a navigation action ended, like Nav2's result codes."""

    SCHEMA = "sage.NavResult"
    state: NavState
    reason: str = ""
    path_length_m: float = Field(default=0.0, ge=0.0)
    final_pose: Pose


@register
class ServiceHealth(Message):
    """What ``sage ping`` shows for a service instance."""

    SCHEMA = "sage.ServiceHealth"
    service: str
    instance: str
    state: str
    uptime_s: float = Field(ge=0.0)
    loop_rates_hz: dict[str, float] = Field(default_factory=dict)
    metrics_port: int = Field(ge=0)
    detail: dict[str, Any] = Field(default_factory=dict)


@register
class ErrorReply(Message):
    """A failed request: a code from ``sage.common.errors`` and a message for the user."""

    SCHEMA = "sage.ErrorReply"
    code: int = Field(ge=100, le=999)
    name: str
    message: str = Field(max_length=8192)
