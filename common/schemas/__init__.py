"""Versioned message schemas: every payload that crosses a process boundary is one of these.

Each schema has a registered name and version (``SCHEMA``, ``VERSION``) that travel in the codec's
envelope, so a receiver can refuse a message it does not understand instead of misreading it. Floats
must be finite (``allow_inf_nan=False``) except where a field says otherwise (raw sensor depth).

One module per topic: :mod:`.base` (``Message``, the registry, header, pose, prompt),
:mod:`.sensors` (RGB-D frames, occupancy grid, base pose), :mod:`.perception` (task prompt,
similarity, graph nodes, detections), :mod:`.search` (the search API and its images),
:mod:`.memory`, :mod:`.replies` (``Empty``, ``Ack``), :mod:`.navigation`, :mod:`.health`
(service health, error replies) and :mod:`.fleet` (coordinated search). Import schemas from this
package, not from a topic module.
"""

# isort: off
# The topic modules register their schemas on import; importing them in this order keeps the
# registry in the order it had when the schemas were one module.
from sage.common.schemas.base import MAX_PROMPT_CHARS, REGISTRY, Header, Message, Pose
from sage.common.schemas.sensors import (
    CameraIntrinsics,
    CompressedRGBDFrame,
    OccupancyGrid,
    PoseStamped,
    RGBDFrame,
    SimTruthMsg,
)
from sage.common.schemas.perception import Detections, GraphNode, NodeArray, Similarity, TaskPrompt
from sage.common.schemas.search import (
    Image,
    ImageSet,
    SearchAccepted,
    SearchMap,
    SearchRequest,
    SearchResult,
    SearchStatus,
    TaskRef,
)
from sage.common.schemas.memory import MemoryQuery, MemoryReply, MemorySnapshot, MemoryStats
from sage.common.schemas.replies import Ack, Empty
from sage.common.schemas.navigation import NavCancel, NavGoal, NavResult, NavSpin
from sage.common.schemas.health import ErrorReply, ServiceHealth
from sage.common.schemas.fleet import FleetClaim, FleetFound
# isort: on

__all__ = [
    "MAX_PROMPT_CHARS",
    "REGISTRY",
    "Ack",
    "CameraIntrinsics",
    "CompressedRGBDFrame",
    "Detections",
    "Empty",
    "ErrorReply",
    "FleetClaim",
    "FleetFound",
    "GraphNode",
    "Header",
    "Image",
    "ImageSet",
    "MemoryQuery",
    "MemoryReply",
    "MemorySnapshot",
    "MemoryStats",
    "Message",
    "NavCancel",
    "NavGoal",
    "NavResult",
    "NavSpin",
    "NodeArray",
    "OccupancyGrid",
    "Pose",
    "PoseStamped",
    "RGBDFrame",
    "SearchAccepted",
    "SearchMap",
    "SearchRequest",
    "SearchResult",
    "SearchStatus",
    "ServiceHealth",
    "SimTruthMsg",
    "Similarity",
    "TaskPrompt",
    "TaskRef",
]
