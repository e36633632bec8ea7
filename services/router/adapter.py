"""A Zenoh router as a SAGE service (``sage router``).

The Python Zenoh session in ``router`` mode routes for every client and peer that connects to it, so a
machine without the ``zenohd`` binary can still host the hub of the stack. In containers the official
``eclipse/zenoh`` image plays this role instead.
"""

from __future__ import annotations

from typing import ClassVar

from pydantic import Field

from sage.common.config import ServiceSettings, ZenohConfig
from sage.common.service import Service


def _router_zenoh() -> ZenohConfig:
    return ZenohConfig(mode="router", listen=["tcp/127.0.0.1:7447"])


class RouterConfig(ServiceSettings):
    zenoh: ZenohConfig = Field(default_factory=_router_zenoh)


class RouterService(Service[RouterConfig]):
    name: ClassVar[str] = "router"
    config_model: ClassVar[type[ServiceSettings]] = RouterConfig
