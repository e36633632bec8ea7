"""Wiring from the manifests: they agree with each other and with what every adapter declares.

Adapters take keys and message types from their manifest by port name (``sage.common.ports``), so a
manifest edit moves its adapter along. What can still drift is one manifest against another (a service
listening on a key that nothing publishes, or expecting another type than the one published) and an
adapter's own types against its manifest (handler annotations, ``latest`` schemas, client types). Both
fail here: the first by comparing the manifests, the second by configuring every service against a
real Zenoh session on loopback and comparing what it declared with its manifest.
"""

from __future__ import annotations

from typing import Any

import pytest

from sage.common.config import ConfigError, ZenohConfig
from sage.common.manifest import Manifest, Rpc, Stream, parse_manifest
from sage.common.schemas import Message
from sage.common.transport import free_tcp_port
from sage.registry import SERVICES, service_class

CONFIGS: dict[str, list[dict[str, Any]]] = {
    "memory": [{}, {"input": "compressed"}],
    "coordinator": [{"coordinator": {"fleet": {"enabled": True}}}],
}
"""Settings under which a service declares all its ports between them (default: the defaults)."""


def manifests() -> dict[str, Manifest]:
    return {name: service_class(name).manifest() for name in SERVICES}


def _types(port: Stream | Rpc) -> tuple[type[Message], ...]:
    return (port.message,) if isinstance(port, Stream) else (port.request, port.reply)


def test_every_input_is_published_by_a_service_with_its_type() -> None:
    found = manifests()
    outputs = [(name, port) for name, m in found.items() for port in m.outputs]
    problems = []
    for consumer, manifest in found.items():
        for wanted in manifest.inputs:
            producers = [(name, port) for name, port in outputs if port.key == wanted.key]
            if not producers:
                problems.append(f"{consumer} input {wanted.name!r}: no service publishes {wanted.key}")
            for producer, port in producers:
                if (port.message, port.latched) != (wanted.message, wanted.latched):
                    problems.append(
                        f"{consumer} input {wanted.name!r} takes {wanted.message.SCHEMA} (latched "
                        f"{wanted.latched}) on {wanted.key}; {producer} publishes {port.message.SCHEMA} "
                        f"(latched {port.latched})"
                    )
    assert not problems, "\n".join(problems)


def test_every_use_is_served_by_a_service_with_its_types() -> None:
    found = manifests()
    served = [(name, port) for name, m in found.items() for port in m.queryables]
    problems = []
    for caller, manifest in found.items():
        for wanted in manifest.uses:
            servers = [(name, port) for name, port in served if port.key == wanted.key]
            if not servers:
                problems.append(f"{caller} uses {wanted.name!r}: no service serves {wanted.key}")
            for server, port in servers:
                if _types(port) != _types(wanted):
                    problems.append(
                        f"{caller} uses {wanted.name!r} with {wanted.request.SCHEMA} -> {wanted.reply.SCHEMA} "
                        f"on {wanted.key}; {server} serves {port.request.SCHEMA} -> {port.reply.SCHEMA}"
                    )
    assert not problems, "\n".join(problems)


def test_a_manifest_names_registered_messages_only() -> None:
    text = """
service: x
description: d
inputs:
  - {name: a, key: sage/<robot>/a, message: sage.Nothing, description: d}
"""
    with pytest.raises(ConfigError, match=r"inputs\.0\.message: .*unknown message 'sage\.Nothing'"):
        parse_manifest(text, "x/manifest.yaml")


def test_health_and_liveliness_stay_out_of_manifests() -> None:
    text = """
service: x
description: d
queryables:
  - {name: h, key: sage/<robot>/health/x/y, request: sage.Empty, reply: sage.Ack, description: d}
"""
    with pytest.raises(ConfigError, match="declared by every service's runtime"):
        parse_manifest(text, "x/manifest.yaml")


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SERVICES))
def test_the_adapter_declares_its_manifest_with_its_types(name: str) -> None:
    """Configured for real, each service declares every port of its manifest with the manifest's types."""
    cls = service_class(name)
    manifest = cls.manifest()
    declared = []
    for settings in CONFIGS.get(name, [{}]):
        zenoh = ZenohConfig(listen=[f"tcp/127.0.0.1:{free_tcp_port()}"])
        service = cls(cls.config_model(instance="wiring", metrics_host="127.0.0.1", zenoh=zenoh, **settings))
        try:
            service.configure()
            declared += service.ports.declared
        finally:
            service.cleanup()
    sections = ("inputs", "outputs", "queryables", "uses")
    listed = {(section, port.name): port for section in sections for port in getattr(manifest, section)}
    assert {(d.section, d.name) for d in declared} == set(listed)
    for record in declared:
        port = listed[record.section, record.name]
        assert record.suffix == port.suffix
        assert all(issubclass(wire, code) for wire, code in zip(_types(port), record.types, strict=True)), (
            record
        )
