"""Malformed payloads for every key a service subscribes to and every queryable it serves.

Each payload is one the codec or the schema must refuse: bytes that are not msgpack, msgpack that is
not an envelope, unknown schemas and versions, bodies of the wrong shape, values out of range, 16 MiB
strings where a name or prompt goes, and a header stamped ``1e300`` or ``inf``. Every service that
subscribes to the key must count each one in ``sage_messages_rejected_total``; every queryable must
answer each with an error reply.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from dataclasses import dataclass

import msgpack

from sage.common.manifest import KEY_PREFIX, Manifest, load_manifest

STACK = ("sim", "scorer", "detector", "memory", "coordinator")
HUGE = "x" * (16 << 20)


def payloads(schema: str, seed: int = 0) -> list[bytes]:
    """Malformed payloads aimed at ``schema`` (what the key carries)."""
    rng = random.Random(seed)
    pack = msgpack.packb
    noise = [bytes(rng.getrandbits(8) for _ in range(size)) for size in (1, 7, 64, 4096)]
    return [
        b"",
        b"\x00",
        *noise,
        pack([1, 2, 3]),
        pack({"s": schema, "v": 1}),
        pack({"s": "sage.NoSuchThing", "v": 1, "b": {}}),
        pack({"s": HUGE[: 1 << 20], "v": 1, "b": {}}),
        pack({"s": schema, "v": 999, "b": {}}),
        pack({"s": schema, "v": 1, "b": [1, 2]}),
        pack({"s": schema, "v": 1, "b": {"header": "not a header", "prompt": 7, "top_k": -1}}),
        pack({"s": schema, "v": 1, "b": {"header": {"stamp_s": float("inf")}}}),
        pack({"s": schema, "v": 1, "b": {"prompt": HUGE, "name": HUGE, "task_id": HUGE}}),
        pack({"s": schema, "v": 1, "b": {"unknown_field": 1}}),
        pack({"s": schema, "v": 1, "b": msgpack.ExtType(99, b"\x00" * 16)}),
        b"\x91" * 100_000,  # nested one-element lists, deeper than any decoder stack
    ]


@dataclass(frozen=True)
class Target:
    """One key to attack: how (``put`` to subscribers, ``get`` to a queryable), with what schema, and
    how many services should count each payload."""

    key: str
    kind: str
    schema: str
    receivers: int


def targets(robot_id: str, instances: dict[str, str]) -> Iterator[Target]:
    """Every subscribed key (once, with its number of subscribing services) and every queryable of the
    stack, health queryables included (``instances``: service to its instance name)."""
    manifests: dict[str, Manifest] = {name: load_manifest(f"sage.services.{name}") for name in STACK}
    subscribers: dict[str, tuple[str, int]] = {}
    for manifest in manifests.values():
        for port in manifest.inputs:
            _, count = subscribers.get(port.key, (port.message.SCHEMA, 0))
            subscribers[port.key] = (port.message.SCHEMA, count + 1)
    for key, (schema, count) in sorted(subscribers.items()):
        yield Target(_robot_key(key, robot_id), "put", schema, count)
    for manifest in manifests.values():
        for rpc in manifest.queryables:
            yield Target(_robot_key(rpc.key, robot_id), "get", rpc.request.SCHEMA, 1)
    for service, instance in sorted(instances.items()):
        yield Target(f"sage/{robot_id}/health/{service}/{instance}", "get", "sage.Empty", 1)


def _robot_key(key: str, robot_id: str) -> str:
    return f"sage/{robot_id}/" + key.removeprefix(KEY_PREFIX)
