"""A service's ports by the names its manifest gives them: keys and message types come from the manifest.

An adapter says ``self.ports.subscribe("pose", self._on_pose)``, ``self.ports.publisher("status")``,
``self.ports.serve("start", self._start)`` or ``self.ports.client("nav_goto", NavGoal, NavResult)``;
the key expression and the message types are those of its ``manifest.yaml``
(:mod:`sage.common.manifest`). Where the code names a type as well (a handler's annotations, the schema
of :meth:`Ports.latest`, the request and reply of :meth:`Ports.client`), it must be the manifest's, or
the declaration raises TypeError while the service configures; a publisher refuses a message of another
type. So a manifest and its adapter cannot drift apart without failing. Every declaration is recorded
in :attr:`Ports.declared` for the wiring test.

What every service has (health queryable, liveliness token, presence) is declared by the runtime
through :class:`~sage.common.transport.Transport` directly and is not in any manifest.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from sage.common.manifest import Manifest
from sage.common.schemas import Message
from sage.common.transport import LatestSubscriber, Transport

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)


@dataclass(frozen=True)
class Declared:
    """One port an adapter declared: its manifest section and name, its key, and the types in the code."""

    section: str
    name: str
    suffix: str
    types: tuple[type[Message], ...]


class Client(Generic[M, R]):
    """Sends requests to a queryable another service serves (a ``uses`` port)."""

    def __init__(self, transport: Transport, suffix: str, reply: type[R]) -> None:
        self._transport = transport
        self._suffix = suffix
        self._reply = reply

    def __call__(self, request: M, timeout_s: float = 5.0) -> R:
        """The first reply; RpcError on an error reply, a timeout or no server."""
        return self._transport.call(self._suffix, request, self._reply, timeout_s=timeout_s)


class Ports:
    """One service's ports, declared by name on its transport."""

    def __init__(self, transport: Transport, manifest: Manifest) -> None:
        self.transport = transport
        self.manifest = manifest
        self.declared: list[Declared] = []

    def for_robot(self, robot_id: str) -> Ports:
        """The same ports under ``sage/<robot_id>/`` keys (:meth:`Transport.for_robot`): a service that
        serves a fleet declares its manifest once per robot; every declaration lands in this
        :attr:`declared`."""
        view = Ports(self.transport.for_robot(robot_id), self.manifest)
        view.declared = self.declared
        return view

    # -- lookups ---------------------------------------------------------------------------------------
    def input_key(self, name: str) -> str:
        """The full key of input ``name`` (the label of frames a core refused)."""
        return self.transport.key(self.manifest.input(name).suffix)

    def _check(self, section: str, name: str, what: str, expected: type[Message], found: object) -> None:
        if found is not expected:
            if found is inspect.Parameter.empty:
                shown: object = "not annotated"
            elif isinstance(found, type) and issubclass(found, Message):
                shown = found.SCHEMA
            else:
                shown = found
            raise TypeError(
                f"{self.manifest.service} manifest: {section} port {name!r} carries {expected.SCHEMA} as its "
                f"{what}, but the adapter's {what} is {shown}"
            )

    def _record(self, section: str, name: str, suffix: str, *types: type[Message]) -> None:
        self.declared.append(Declared(section, name, suffix, types))

    # -- streams ---------------------------------------------------------------------------------------
    def subscribe(self, name: str, callback: Callable[[M], None]) -> None:
        """Call ``callback`` with each message of input ``name`` (typed by its first parameter)."""
        port = self.manifest.input(name)
        (schema,), _ = _annotations(callback, self.manifest.service)
        self._check("inputs", name, "message", port.message, schema)
        self._record("inputs", name, port.suffix, schema)
        robot = "*" if port.fleet else None
        self.transport.subscribe(port.suffix, schema, callback, fetch_latched=port.latched, robot=robot)

    def latest(self, name: str, schema: type[M]) -> LatestSubscriber[M]:
        """Input ``name`` kept in a ring of one (heavy streams, DESIGN.md rule 6)."""
        port = self.manifest.input(name)
        self._check("inputs", name, "message", port.message, schema)
        self._record("inputs", name, port.suffix, schema)
        return self.transport.latest(port.suffix, schema, fetch_latched=port.latched)

    def subscribe_configured(self, suffix: str, callback: Callable[[Message], None]) -> None:
        """Subscribe to a key the config chooses (the sim's ``pacing.follow``), taking any message.

        The default keys are inputs of the manifest; a key the config adds beyond them is recorded with
        no port name.
        """
        listed = next((p for p in self.manifest.inputs if p.suffix == suffix), None)
        self._record("inputs", listed.name if listed else "", suffix, Message)
        self.transport.subscribe(suffix, Message, callback)

    def publisher(self, name: str) -> Callable[[Message], None]:
        """A function that publishes on output ``name``; a message of another type raises TypeError."""
        port = self.manifest.output(name)
        self._record("outputs", name, port.suffix, port.message)
        publish = self.transport.publisher(port.suffix, latched=port.latched)
        service, schema = self.manifest.service, port.message

        def put(message: Message) -> None:
            if not isinstance(message, schema):
                raise TypeError(f"{service} output {name!r} carries {schema.SCHEMA}, not {message.SCHEMA}")
            publish(message)

        return put

    # -- requests --------------------------------------------------------------------------------------
    def serve(self, name: str, handler: Callable[[M], Message]) -> None:
        """Answer queryable ``name`` with ``handler`` (typed by its parameter and return annotations)."""
        port = self.manifest.queryable(name)
        (request,), reply = _annotations(handler, self.manifest.service)
        self._check("queryables", name, "request", port.request, request)
        self._check("queryables", name, "reply", port.reply, reply)
        self._record("queryables", name, port.suffix, request, reply)
        self.transport.serve(port.suffix, request, handler)

    def client(self, name: str, request: type[M], reply: type[R]) -> Client[M, R]:
        """A caller of the queryable ``name`` of the ``uses`` section."""
        port = self.manifest.use(name)
        self._check("uses", name, "request", port.request, request)
        self._check("uses", name, "reply", port.reply, reply)
        self._record("uses", name, port.suffix, request, reply)
        return Client(self.transport, port.suffix, reply)


def _annotations(fn: Callable[..., Any], service: str) -> tuple[tuple[Any], Any]:
    """The annotated type of a handler's one parameter and of its return value (Any: checked by the caller).

    Handlers must be annotated (no lambdas), so that their types can be checked against the manifest.
    """
    signature = inspect.signature(fn, eval_str=True)
    params = list(signature.parameters.values())
    if len(params) != 1 or params[0].annotation is inspect.Parameter.empty:
        raise TypeError(
            f"{service}: handler {getattr(fn, '__qualname__', fn)!r} must take one annotated parameter, so "
            "that its type can be checked against the manifest"
        )
    return (params[0].annotation,), signature.return_annotation
