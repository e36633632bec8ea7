"""A simulator's ground truth sent as ROS messages: an instance-id image and its labels.

The simulator's perception sensor models (scorer and detector ``sim`` backends) need to know which
object each pixel shows. A simulated robot (our robot double, Isaac Sim) publishes that as an
instance-segmentation image (``32SC1``, one id per pixel, 0 none) and a ``std_msgs/String`` of JSON
labels: ``{"stamp": {"sec", "nanosec"}, "categories": {"<id>": "<category>"}, "room_type": "<room>"}``.
The bridge reads them only with ``truth: true``; a real robot sends neither.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from sage.services.ros2_bridge.images import pixels
from sage.services.ros2_bridge.rejection import RosInputError

MAX_CATEGORIES = 4096
"""Our SimTruth message's limit."""


@dataclass(frozen=True)
class Labels:
    """What an instance-label string says: its image's stamp, id to category, the camera's room."""

    stamp_s: float
    categories: dict[int, str]
    room_type: str


def image_to_instance_ids(msg: Any, what: str = "instance-id image") -> np.ndarray:
    """(H, W) int32 instance ids of a ``32SC1`` sensor_msgs/Image."""
    if str(msg.encoding).upper() != "32SC1":
        raise RosInputError("encoding", f"{what}: encoding {msg.encoding!r} is not 32SC1")
    dtype = np.dtype(">i4" if msg.is_bigendian else "<i4")
    return pixels(msg, what, 4, dtype)[:, :, 0].astype(np.int32)


def parse_labels(text: str) -> Labels:
    """The labels of one instance-id image; RosInputError (label ``truth``) for anything else."""
    try:
        data = json.loads(text)
        stamp = data["stamp"]
        stamp_s = float(stamp["sec"]) + float(stamp["nanosec"]) * 1e-9
        categories = {int(k): str(v) for k, v in dict(data.get("categories", {})).items()}
        room_type = str(data.get("room_type", ""))
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as exc:
        raise RosInputError(
            "truth", f"instance labels are not the expected JSON ({type(exc).__name__}: {exc})"
        ) from exc
    if len(categories) > MAX_CATEGORIES:
        raise RosInputError(
            "truth", f"instance labels name {len(categories)} ids, more than {MAX_CATEGORIES}"
        )
    return Labels(stamp_s, categories, room_type)
