"""How the coordinator core reaches the world: one typed port, one dispatch (DESIGN.md rule 3.1).

The core never does I/O; each tick returns :mod:`.commands`. A run mode implements :class:`WorldPort`
(the Zenoh adapter with requests and publications, the synchronous runner with direct calls on the
simulator and memory cores) and passes the commands to :func:`dispatch`. Answers go back into the core
through ``on_action_result`` and ``on_memory_nodes``. Nothing else differs between the two modes.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Protocol

from .commands import (
    CancelCommand,
    CaptureCommand,
    Command,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)


class WorldPort(Protocol):
    """What a run mode provides to carry out the core's commands."""

    def goto(self, command: GotoCommand) -> None:
        """Start navigating; report the outcome with ``core.on_action_result`` (with the path driven)."""

    def spin(self, command: SpinCommand) -> None:
        """Start an in-place turn; report the outcome with ``core.on_action_result``."""

    def cancel(self, command: CancelCommand) -> None:
        """Stop a running goto or spin; its outcome ("canceled", path so far) is still reported."""

    def query_memory(self, command: MemoryQueryCommand) -> None:
        """Ask the memory; hand its nodes to ``core.on_memory_nodes`` (a failed query is just skipped)."""

    def publish_prompt(self, command: PublishPromptCommand) -> None:
        """Tell the scorer and detector what to look for."""

    def capture(self, command: CaptureCommand) -> None:
        """Keep the current camera evidence of a confirmed target."""


def dispatch(commands: Iterable[Command], port: WorldPort) -> None:
    """Hand each command, in order, to the port method for its kind."""
    for command in commands:
        if isinstance(command, GotoCommand):
            port.goto(command)
        elif isinstance(command, SpinCommand):
            port.spin(command)
        elif isinstance(command, CancelCommand):
            port.cancel(command)
        elif isinstance(command, MemoryQueryCommand):
            port.query_memory(command)
        elif isinstance(command, PublishPromptCommand):
            port.publish_prompt(command)
        else:
            port.capture(command)
