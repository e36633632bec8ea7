"""Requests and replies with no data of their own, which many services' queryables share."""

from __future__ import annotations

from sage.common.schemas.base import Message, register


@register
class Empty(Message):
    """A request or reply with no content (clear, stats)."""

    SCHEMA = "sage.Empty"


@register
class Ack(Message):
    SCHEMA = "sage.Ack"
    ok: bool = True
    message: str = ""
