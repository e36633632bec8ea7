"""Navigation actions, like Nav2's: go to a pose, spin, cancel by request id, and how an action ended."""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from sage.common.schemas.base import Message, Pose, register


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
