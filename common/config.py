"""Service configuration: pydantic models loaded from YAML with environment overrides.

Wiring lives here, not in code (DESIGN.md rule 3). A service's effective config is, in order: the
model's defaults, then the YAML file given with ``--config``, then ``--set key.path=value`` options,
then environment variables ``SAGE_<SERVICE>__<PATH>`` with ``__`` between nested names (for example
``SAGE_SIM__ZENOH__CONNECT='["tcp/router:7447"]'``). Values are parsed as YAML, so numbers, lists and
booleans work. Validation errors name the field and say what is wrong.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import pydantic
import yaml
from pydantic import BaseModel, ConfigDict, Field, StringConstraints

C = TypeVar("C", bound="ServiceSettings")


class ConfigError(ValueError):
    """A configuration that cannot be loaded or does not validate."""


class StrictModel(BaseModel):
    """Base of every config model: unknown keys are typos, and typos must fail loudly."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


class ZenohConfig(StrictModel):
    """How a process joins the Zenoh network."""

    mode: Literal["peer", "client", "router"] = "peer"
    connect: list[str] = Field(
        default_factory=list, description="endpoints to connect to, e.g. tcp/10.0.0.2:7447"
    )
    listen: list[str] = Field(
        default_factory=list, description="endpoints to listen on, e.g. tcp/0.0.0.0:7447"
    )
    multicast_scouting: bool = Field(default=False, description="discover peers by UDP multicast")
    shared_memory: bool = Field(default=True, description="large payloads between local processes via SHM")
    timestamping: bool | None = Field(
        default=None,
        description="stamp every publication with Zenoh's HLC (transient-local ROS 2 publishers need it); "
        "None: Zenoh's default, on for routers, off for peers and clients",
    )
    config_file: str | None = Field(
        default=None, description="a zenoh JSON5 file; the fields above override it only where set explicitly"
    )
    lease_s: float = Field(
        default=3.0,
        gt=0.0,
        le=60.0,
        description="a peer silent this long (a frozen process) is dropped and its liveliness tokens with it",
    )
    user: str | None = Field(default=None, description="user name for Zenoh user/password authentication")
    password_file: str | None = Field(
        default=None, description="file holding the password (kept out of configs)"
    )


class StampLimits(StrictModel):
    """How far a received stamp may lead the receiving service's clock (:mod:`sage.common.stamps`)."""

    max_skew_s: float = Field(
        default=2.0,
        gt=0.0,
        le=3600.0,
        description="seconds a stamp may lead the clock beyond its expected run",
    )
    max_rate: float = Field(
        default=10.0,
        gt=0.0,
        le=1000.0,
        description="clock seconds per wall second a sender may run (above any sim time_scale in use)",
    )


ROBOT_ID_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"
"""A robot id: one key chunk of ``sage/<robot>/...``, so no ``/``, ``*``, ``$`` or ``@``."""
RobotId = Annotated[str, StringConstraints(pattern=ROBOT_ID_PATTERN)]


class ServiceSettings(StrictModel):
    """What every service has: its robot, its instance name, its Zenoh session and its metrics port."""

    robot_id: RobotId = "robot0"
    instance: str = Field(
        default_factory=lambda: f"{socket.gethostname()}-{os.getpid()}",
        pattern=r"^[A-Za-z0-9_.-]{1,128}$",
        description="replica name: liveliness token and metrics label",
    )
    zenoh: ZenohConfig = Field(default_factory=ZenohConfig)
    metrics_port: int = Field(default=0, ge=0, le=65535, description="Prometheus port; 0 picks a free one")
    metrics_host: str = Field(
        default="127.0.0.1", description="address the metrics endpoint binds; 0.0.0.0 to let others scrape"
    )
    stamps: StampLimits = Field(default_factory=StampLimits)
    stall_after_s: float = Field(
        default=5.0,
        gt=0.0,
        le=600.0,
        description="a loop or the request workers making no progress this long withdraw the liveliness token",
    )
    max_message_bytes: int = Field(default=64 * 1024 * 1024, gt=0)
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"


def _set_path(tree: dict[str, Any], path: list[str], value: Any) -> None:
    node = tree
    for part in path[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(f"cannot set {'.'.join(path)}: {part} is not a section")
        node = child
    node[path[-1]] = value


def _parse_value(text: str) -> Any:
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError:
        return text


def read_yaml_mapping(file: Path, what: str) -> dict[str, Any]:
    """The YAML mapping in ``file`` (empty: ``{}``); ``what`` names the file in the error."""
    try:
        loaded = yaml.safe_load(file.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ConfigError(f"{what} is not valid YAML: {exc}") from exc
    if not isinstance(loaded, dict):
        raise ConfigError(f"{what} must hold a mapping at the top level")
    return loaded


def describe_errors(exc: pydantic.ValidationError) -> str:
    """One indented line per validation error, naming the field by its dotted path."""
    return "\n".join(
        f"  {'.'.join(str(p) for p in err['loc']) or '(top level)'}: {err['msg']}"
        for err in exc.errors(include_url=False)
    )


def env_prefix(service: str) -> str:
    """``SAGE_<SERVICE>__``: the environment prefix of a service's config (``robot-double``: ``SAGE_ROBOT_DOUBLE__``,
    as a shell can set it)."""
    return f"SAGE_{service.upper().replace('-', '_')}__"


def load_config(
    model: type[C],
    service: str,
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    environ: dict[str, str] | None = None,
) -> C:
    """Build ``model`` from defaults, a YAML file, ``key.path=value`` overrides and the environment."""
    data: dict[str, Any] = {}
    if path is not None:
        file = Path(path)
        if not file.is_file():
            raise ConfigError(f"config file {file} does not exist")
        data = read_yaml_mapping(file, f"config file {file}")
    for item in overrides or []:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ConfigError(f"override {item!r} must look like key.path=value")
        _set_path(data, key.split("."), _parse_value(value))
    prefix = env_prefix(service)
    for name, value in sorted((environ if environ is not None else os.environ).items()):
        if name.startswith(prefix):
            _set_path(data, [p.lower() for p in name[len(prefix) :].split("__")], _parse_value(value))
    try:
        return model.model_validate(data)
    except pydantic.ValidationError as exc:
        raise ConfigError(f"invalid {service} config:\n{describe_errors(exc)}") from exc


def dump_config(config: BaseModel) -> str:
    """The effective config as YAML (what ``sage config show`` prints)."""
    return yaml.safe_dump(config.model_dump(mode="json"), sort_keys=False)
