"""How a failed command ends: one line that says what went wrong and what to do, and its exit code.

Every ``sage`` command ends through :func:`describe`, so the exit codes of
:class:`sage.common.exit_codes.ExitCode` mean the same everywhere: 2 for what the user typed or
configured, 3 when the stack (or a service it needs) is not there, 4 when a service answered with an
error. The traceback is for ``-v`` only; a user reads the line, a script reads the code.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from pydantic import ValidationError

from sage.common.config import ConfigError
from sage.common.errors import ErrorCode, RpcError, SageError
from sage.common.exit_codes import ExitCode

EPILOG = """\
exit codes (every command):
  0  done; for `sage search`: every target found
  1  ran to the end without success (a target not found, a check that failed), or an unexpected error
  2  bad command line or config: fix the arguments (see COMMAND --help)
  3  no stack reachable, or a service it needs is missing: start it (`sage up`) or pass --connect
  4  a service refused the request or failed at it (its reason is printed)
  5  a model or weight file is missing: get it, then start again
  130 interrupted (Ctrl-C); `sage search` cancels its search on the coordinator first

add -v to any command for debug logging and the traceback of an error.
"""

_RUST_SOURCE = re.compile(r"\s+at\s+\S+\.rs:\d+(?::\d+)?\.?")
"""Zenoh appends the Rust source line that raised (``at /root/.cargo/.../orchestrator.rs:447.``)."""

_NOT_THERE = (ErrorCode.UNAVAILABLE, ErrorCode.TIMEOUT, ErrorCode.NOT_READY)
"""Reply codes that mean a service is not there (yet): nobody answered, not in time, or not ready."""


@dataclass(frozen=True)
class Failure:
    """What the user sees: the exit code and one line (without the ``sage: error:`` prefix)."""

    code: ExitCode
    message: str


def describe(exc: BaseException) -> Failure | None:
    """The exit code and one-line message for an exception a command let through; None if unexpected.

    An exception may carry its own ``exit_code`` (an :class:`ExitCode`), as a backend's model-missing
    error does, and keeps it.
    """
    own = getattr(exc, "exit_code", None)
    if isinstance(own, ExitCode):
        return Failure(own, one_line(exc))
    if isinstance(exc, RpcError):
        if exc.code in _NOT_THERE:
            return Failure(
                ExitCode.UNREACHABLE,
                f"{one_line(exc)}; start the service (`sage up`, `sage ping` shows who is up)",
            )
        return Failure(ExitCode.REFUSED, f"the service refused: {one_line(exc)}")
    if isinstance(exc, SageError):
        if exc.code in _NOT_THERE:
            return Failure(
                ExitCode.UNREACHABLE,
                f"{one_line(exc)}; start a stack (`sage up`) or pass --connect tcp/HOST:7447",
            )
        return Failure(ExitCode.USAGE, f"{one_line(exc)}; check the arguments (see --help)")
    if isinstance(exc, (ConfigError, KeyError, ValueError)):
        return Failure(ExitCode.USAGE, f"{one_line(exc)}; check the arguments (see --help)")
    if isinstance(exc, FileNotFoundError):
        return Failure(ExitCode.USAGE, f"{one_line(exc)}; check the path")
    return None


def one_line(exc: BaseException) -> str:
    """The exception's message on one line, without Zenoh's Rust source locations."""
    text = exc.message if isinstance(exc, SageError) else str(exc)
    if isinstance(exc, KeyError) and exc.args:
        text = str(exc.args[0])
    if isinstance(exc, ValidationError):  # pydantic's own text spans lines and links its docs
        text = "; ".join(
            f"{'.'.join(str(p) for p in error['loc']) or exc.title}: {error['msg']}" for error in exc.errors()
        )
    text = _RUST_SOURCE.sub("", text)
    text = " ".join(text.split())
    return text or type(exc).__name__
