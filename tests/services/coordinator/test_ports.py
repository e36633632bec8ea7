"""One dispatch for both run modes: every command kind reaches its own port method, in order."""

from __future__ import annotations

from sage.services.coordinator.commands import (
    CancelCommand,
    CaptureCommand,
    Command,
    GotoCommand,
    MemoryQueryCommand,
    PublishPromptCommand,
    SpinCommand,
)
from sage.services.coordinator.ports import WorldPort, dispatch


class RecordingPort:
    """A port that writes down which method got which command."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Command]] = []

    def goto(self, command: GotoCommand) -> None:
        self.calls.append(("goto", command))

    def spin(self, command: SpinCommand) -> None:
        self.calls.append(("spin", command))

    def cancel(self, command: CancelCommand) -> None:
        self.calls.append(("cancel", command))

    def query_memory(self, command: MemoryQueryCommand) -> None:
        self.calls.append(("query_memory", command))

    def publish_prompt(self, command: PublishPromptCommand) -> None:
        self.calls.append(("publish_prompt", command))

    def capture(self, command: CaptureCommand) -> None:
        self.calls.append(("capture", command))


def test_dispatch_hands_each_command_to_its_method_in_order() -> None:
    commands: list[Command] = [
        CancelCommand("t/1"),
        GotoCommand("t/2", 1.0, 2.0, 0.5, 60.0),
        SpinCommand("t/3", 0.7, 20.0),
        MemoryQueryCommand("bed", 10),
        PublishPromptCommand("t", "bed", None),
        CaptureCommand("t", "bed", (1.0, 2.0, 0.4), 0.9),
    ]
    port = RecordingPort()
    checked: WorldPort = port  # the protocol is satisfied structurally
    dispatch(commands, checked)
    assert [name for name, _ in port.calls] == [
        "cancel",
        "goto",
        "spin",
        "query_memory",
        "publish_prompt",
        "capture",
    ]
    assert [c for _, c in port.calls] == commands
