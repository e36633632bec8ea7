"""Ports: keys and types from the manifest; the adapter's own types must be the manifest's."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from sage.common import schemas as s
from sage.common.manifest import parse_manifest
from sage.common.ports import Ports

MANIFEST = parse_manifest(
    """
service: demo
description: a service for these tests
inputs:
  - {name: pose, key: sage/<robot>/state/pose, message: sage.PoseStamped, description: d}
  - {name: prompt, key: sage/<robot>/task/prompt, message: sage.TaskPrompt, latched: true, description: d}
outputs:
  - {name: status, key: sage/<robot>/demo/status, message: sage.Ack, latched: true, description: d}
queryables:
  - {name: stats, key: sage/<robot>/demo/stats, request: sage.Empty, reply: sage.MemoryStats, description: d}
uses:
  - {name: goto, key: sage/<robot>/nav/goto, request: sage.NavGoal, reply: sage.NavResult, description: d}
""",
    "demo/manifest.yaml",
)


class RecordingTransport:
    """Stands in for :class:`~sage.common.transport.Transport`: records what the ports declare."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.published: list[s.Message] = []

    def key(self, suffix: str) -> str:
        return f"sage/r1/{suffix}"

    def subscribe(
        self,
        suffix: str,
        schema: type,
        callback: Callable[..., None],
        fetch_latched: bool = False,
        robot: str | None = None,
    ) -> None:
        self.calls.append(("subscribe", suffix, schema, fetch_latched))

    def publisher(self, suffix: str, latched: bool) -> Callable[[s.Message], None]:
        self.calls.append(("publisher", suffix, latched))
        return self.published.append

    def serve(self, suffix: str, schema: type, handler: Callable[..., s.Message]) -> None:
        self.calls.append(("serve", suffix, schema))

    def call(self, suffix: str, request: s.Message, reply: type, timeout_s: float) -> Any:
        self.calls.append(("call", suffix, request, reply, timeout_s))
        return s.NavResult(state="succeeded", final_pose=s.Pose())


@pytest.fixture
def wire() -> tuple[Ports, RecordingTransport]:
    transport = RecordingTransport()
    return Ports(transport, MANIFEST), transport  # type: ignore[arg-type]


def on_pose(msg: s.PoseStamped) -> None: ...


def on_wrong(msg: s.Similarity) -> None: ...


def stats(_: s.Empty) -> s.MemoryStats: ...


def stats_of_task(_: s.TaskRef) -> s.MemoryStats: ...


def test_keys_types_and_latching_come_from_the_manifest(wire: tuple[Ports, RecordingTransport]) -> None:
    ports, transport = wire
    ports.subscribe("pose", on_pose)
    ports.publisher("status")(s.Ack())
    ports.serve("stats", stats)
    reply = ports.client("goto", s.NavGoal, s.NavResult)(s.NavGoal(x=1.0, y=2.0), timeout_s=3.0)
    assert reply.state == "succeeded"
    assert transport.calls[:3] == [
        ("subscribe", "state/pose", s.PoseStamped, False),
        ("publisher", "demo/status", True),
        ("serve", "demo/stats", s.Empty),
    ]
    assert transport.calls[3][1] == "nav/goto" and transport.calls[3][3:] == (s.NavResult, 3.0)
    assert [(d.section, d.name, d.suffix) for d in ports.declared] == [
        ("inputs", "pose", "state/pose"),
        ("outputs", "status", "demo/status"),
        ("queryables", "stats", "demo/stats"),
        ("uses", "goto", "nav/goto"),
    ]
    assert ports.input_key("prompt") == "sage/r1/task/prompt"


def test_a_type_other_than_the_manifests_fails_at_declaration(wire: tuple[Ports, RecordingTransport]) -> None:
    ports, transport = wire
    with pytest.raises(TypeError, match=r"'pose' carries sage\.PoseStamped .* is sage\.Similarity"):
        ports.subscribe("pose", on_wrong)
    with pytest.raises(TypeError, match=r"'stats' carries sage\.Empty as its request, .* is sage\.TaskRef"):
        ports.serve("stats", stats_of_task)
    with pytest.raises(TypeError, match=r"'goto' carries sage\.NavResult as its reply, .* is sage\.Ack"):
        ports.client("goto", s.NavGoal, s.Ack)
    with pytest.raises(TypeError, match="one annotated parameter"):
        ports.subscribe("pose", lambda msg: None)
    with pytest.raises(KeyError, match=r"no inputs port 'poses' \(it has: pose, prompt\)"):
        ports.subscribe("poses", on_pose)
    assert transport.calls == [] and ports.declared == []


def test_a_publisher_refuses_another_message_type(wire: tuple[Ports, RecordingTransport]) -> None:
    ports, transport = wire
    publish = ports.publisher("status")
    with pytest.raises(TypeError, match=r"carries sage\.Ack, not sage\.Empty"):
        publish(s.Empty())
    assert transport.published == []


def test_a_config_chosen_key_takes_any_message(wire: tuple[Ports, RecordingTransport]) -> None:
    ports, transport = wire
    ports.subscribe_configured("state/pose", lambda msg: None)
    ports.subscribe_configured("other/stream", lambda msg: None)
    assert [(d.name, d.suffix, d.types) for d in ports.declared] == [
        ("pose", "state/pose", (s.Message,)),
        ("", "other/stream", (s.Message,)),
    ]
    assert transport.calls[1] == ("subscribe", "other/stream", s.Message, False)
