"""Coordinated search between robots (docs/concepts.md, "Coordinated search"): goal claims and finds.

Both messages travel on each robot's own key (``sage/<robot>/fleet/claim``, ``sage/<robot>/fleet/found``)
and every coordinator of the fleet reads them all (``sage/*/fleet/...``); ``header.robot_id`` must name
the robot of the key (the transport refuses a message that says otherwise). Positions are in the fleet's
common frame, ``header.frame_id``: each coordinator maps its own map frame into it
(``coordinator.fleet.map_from_robot``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from sage.common.schemas.base import Header, Message, Prompt, Vec3, register

MAX_CLAIM_TTL_S = 600.0


@register
class FleetClaim(Message):
    """A robot's current exploration goal, renewed while it drives there; ``position`` None releases it.

    A receiver drops the claim ``ttl_s`` after it last heard it (on its own clock, so the robots' clocks
    need not agree) and at once when the sender's coordinator loses its liveliness. ``since_s`` is when
    the sender first claimed this goal (sender's clock): of two robots claiming the same place, the
    earlier claim keeps it.
    """

    SCHEMA = "sage.FleetClaim"
    header: Header
    task_id: str = Field(max_length=64)
    prompt: Prompt
    position: Vec3 | None = None
    source: Literal["frontier", "memory"] = "frontier"
    since_s: float = Field(default=0.0, ge=0.0)
    ttl_s: float = Field(gt=0.0, le=MAX_CLAIM_TTL_S)


@register
class FleetFound(Message):
    """A robot confirmed the target of ``prompt`` at ``position``: the fleet's searches for it end."""

    SCHEMA = "sage.FleetFound"
    header: Header
    task_id: str = Field(max_length=64)
    prompt: Prompt
    position: Vec3
