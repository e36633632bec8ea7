"""Bounds on text that echoes what a peer sent: error messages, error replies and log lines.

A request can carry megabytes of text (a prompt, a key, a schema name). Copying it whole into an
error message made the :class:`~sage.common.schemas.ErrorReply` too long to build, so the caller got
no answer at all, and one such request grew a log by its own size. Everything that echoes peer text
goes through :func:`truncate` (or :func:`echo` for a quoted value), and every log record a ``sage``
process writes is cut by :class:`BoundedFormatter`.
"""

from __future__ import annotations

import logging

ECHO_CHARS = 120
"""How much of a peer's value an error message quotes."""
MAX_MESSAGE_CHARS = 2048
"""The longest error message (well inside ``ErrorReply.message``'s 8,192 characters)."""
MAX_LOG_RECORD_CHARS = 8192
"""The longest log record, traceback included."""


def truncate(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """``text`` cut to at most about ``limit`` characters, saying how much was left out."""
    if len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters)"


def echo(value: object, limit: int = ECHO_CHARS) -> str:
    """``repr(value)`` for quoting in a message, cut to ``limit`` characters.

    Strings and bytes are cut before ``repr`` so a 16 MiB value costs no 16 MiB copy.
    """
    if isinstance(value, str | bytes | bytearray) and len(value) > limit:
        return f"{value[:limit]!r}... ({len(value) - limit} more)"
    return truncate(repr(value), limit)


class BoundedFormatter(logging.Formatter):
    """A formatter whose records, tracebacks included, are at most :data:`MAX_LOG_RECORD_CHARS` long."""

    def format(self, record: logging.LogRecord) -> str:
        return truncate(super().format(record), MAX_LOG_RECORD_CHARS)


def configure_logging(level: int, fmt: str = "%(asctime)s %(levelname)s %(name)s: %(message)s") -> None:
    """``logging.basicConfig`` with a :class:`BoundedFormatter` on the root handlers."""
    logging.basicConfig(level=level, format=fmt)
    for handler in logging.getLogger().handlers:
        handler.setFormatter(BoundedFormatter(fmt))
