"""What any service answers besides its own ports: its health (``sage ping``) and a failed request."""

from __future__ import annotations

from typing import Any

from pydantic import Field

from sage.common.schemas.base import Message, register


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
