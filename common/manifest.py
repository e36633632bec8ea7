"""A service's ``manifest.yaml``: its ports (key, message types) and its config fields, validated.

The manifest is the one place a port's key expression and message types are written (DESIGN.md rule
3): adapters declare ports by name through :class:`~sage.common.ports.Ports`, which takes both from
here, and ``tests/common/test_wiring.py`` checks the manifests against each other and against what
the adapters declare. Sections:

- ``inputs`` / ``outputs``: streams the service subscribes to / publishes (``message``); ``latched``
  marks a stream whose newest message is kept for late joiners (the publisher answers gets, the
  subscriber fetches it when it starts); ``fleet`` marks an input read from every robot's key
  (``sage/*/...``: coordinated search between robots);
- ``queryables`` / ``uses``: requests the service answers / sends (``request``, ``reply``);
- ``config``: every config field with its default and a description.

Message names are schema names of the codec's registry (``sage.PoseStamped``). What every service has
is left out: the health queryable ``sage/<robot>/health/<service>/<instance>`` (``sage.Empty`` to
``sage.ServiceHealth``, :class:`~sage.common.service.Service`) and the liveliness token
``sage/<robot>/alive/<service>/<instance>`` (presence, DESIGN.md rule 7).
"""

from __future__ import annotations

import functools
from importlib import resources
from typing import Annotated, Any, TypeVar

import pydantic
import yaml
from pydantic import BeforeValidator, Field, field_validator, model_validator

from sage.common.config import ConfigError, StrictModel, describe_errors
from sage.common.schemas import REGISTRY, Message

KEY_PREFIX = "sage/<robot>/"
COMMON_KEYS = ("health/", "alive/")
"""Key suffixes every service declares through the runtime; a manifest does not list them."""


def schema_class(name: object) -> type[Message]:
    """The registered schema called ``name``; a ValueError naming the known ones otherwise."""
    cls = REGISTRY.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValueError(f"unknown message {name!r}; registered schemas: {', '.join(sorted(REGISTRY))}")
    return cls


MessageType = Annotated[type[Message], BeforeValidator(schema_class)]
"""A schema class, written in YAML by its registered name."""


class Port(StrictModel):
    """One named port: a key expression under ``sage/<robot>/`` and what it is for."""

    name: str = Field(pattern=r"^[a-z][a-z0-9_]*$", description="what the adapter calls it")
    key: str = Field(pattern=r"^sage/<robot>/[a-z0-9_]+(/[a-z0-9_]+)*$")
    description: str = Field(min_length=1)

    @field_validator("key")
    @classmethod
    def _not_common(cls, key: str) -> str:
        if key[len(KEY_PREFIX) :].startswith(COMMON_KEYS):
            raise ValueError(f"{key} is declared by every service's runtime and is not listed in manifests")
        return key

    @property
    def suffix(self) -> str:
        """The key below ``sage/<robot>/``, as :class:`~sage.common.transport.Transport` takes it."""
        return self.key[len(KEY_PREFIX) :]


class Stream(Port):
    """A published stream of one message type."""

    message: MessageType
    latched: bool = False
    fleet: bool = False
    """An input read from every robot (``sage/*/<suffix>``); its messages' header must name the key's robot."""


class Rpc(Port):
    """A queryable: its request and reply types."""

    request: MessageType
    reply: MessageType


class ConfigEntry(StrictModel):
    default: Any
    description: str = Field(min_length=1)


class Manifest(StrictModel):
    """The parsed ``manifest.yaml`` of one service."""

    service: str
    description: str
    inputs: list[Stream] = Field(default_factory=list)
    outputs: list[Stream] = Field(default_factory=list)
    queryables: list[Rpc] = Field(default_factory=list)
    uses: list[Rpc] = Field(default_factory=list)
    config: dict[str, ConfigEntry] = Field(default_factory=dict)

    @model_validator(mode="after")
    def _unique(self) -> Manifest:
        """Names are unique within a section (an adapter looks them up there), keys too."""
        for section in ("inputs", "outputs", "queryables", "uses"):
            ports: list[Port] = getattr(self, section)
            for attr in ("name", "key"):
                values = [getattr(p, attr) for p in ports]
                twice = sorted({v for v in values if values.count(v) > 1})
                if twice:
                    raise ValueError(f"{section}: {attr} {', '.join(twice)} listed more than once")
        return self

    def input(self, name: str) -> Stream:
        return _named(self.inputs, "inputs", name, self.service)

    def output(self, name: str) -> Stream:
        return _named(self.outputs, "outputs", name, self.service)

    def queryable(self, name: str) -> Rpc:
        return _named(self.queryables, "queryables", name, self.service)

    def use(self, name: str) -> Rpc:
        return _named(self.uses, "uses", name, self.service)


P = TypeVar("P", bound=Port)


def _named(ports: list[P], section: str, name: str, service: str) -> P:
    """The port called ``name``; a KeyError listing the section's names otherwise."""
    for port in ports:
        if port.name == name:
            return port
    names = ", ".join(p.name for p in ports) or "none"
    raise KeyError(f"the {service} manifest has no {section} port {name!r} (it has: {names})")


def parse_manifest(text: str, origin: str) -> Manifest:
    """A manifest from its YAML text; a ConfigError naming ``origin`` and every problem otherwise."""
    try:
        return Manifest.model_validate(yaml.safe_load(text))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{origin} is not valid YAML: {exc}") from exc
    except pydantic.ValidationError as exc:
        raise ConfigError(f"invalid {origin}:\n{describe_errors(exc)}") from exc


@functools.cache
def load_manifest(package: str) -> Manifest:
    """The ``manifest.yaml`` shipped in ``package`` (package data), parsed once per process."""
    resource = resources.files(package).joinpath("manifest.yaml")
    if not resource.is_file():
        raise ConfigError(f"package {package} has no manifest.yaml")
    return parse_manifest(resource.read_text(encoding="utf-8"), f"{package}/manifest.yaml")
