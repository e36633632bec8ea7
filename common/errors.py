"""Error codes shared by every service (like Nav2's result codes: a documented range plus a message).

| range | meaning |
|---|---|
| 1xx | the bytes could not be turned into a valid message (codec) |
| 2xx | the message is valid but the request makes no sense here |
| 3xx | the service cannot do it now (not ready, busy, nothing to act on) |
| 4xx | the service tried and failed |
| 5xx | transport: nobody answered, or not in time |
"""

from __future__ import annotations

from enum import IntEnum

from sage.common.bounded_text import truncate


class ErrorCode(IntEnum):
    MALFORMED = 100
    OVERSIZED = 101
    UNKNOWN_SCHEMA = 102
    VERSION_MISMATCH = 103
    INVALID = 104
    WRONG_SCHEMA = 105
    BAD_REQUEST = 200
    NOT_READY = 300
    BUSY = 301
    NOT_FOUND = 302
    FAILED = 400
    TIMEOUT = 500
    UNAVAILABLE = 501


class SageError(Exception):
    """An error with a code from :class:`ErrorCode`; the message tells the user what was wrong.

    The message is cut to :data:`~sage.common.bounded_text.MAX_MESSAGE_CHARS`, so one that quotes a
    peer's text still fits an error reply.
    """

    def __init__(self, code: ErrorCode, message: str) -> None:
        message = truncate(message)
        super().__init__(message)
        self.code = code
        self.message = message

    @property
    def reason(self) -> str:
        """Lower-case code name, used as the ``reason`` label of rejection metrics."""
        return self.code.name.lower()

    def __str__(self) -> str:
        return f"{self.code.name} ({int(self.code)}): {self.message}"


class CodecError(SageError, ValueError):
    """Raised by the codec for any payload it refuses."""


class RpcError(SageError):
    """A request that came back as an error reply, or did not come back at all."""
