"""Flags that several commands share: the Zenoh session and a service's config sources."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from sage.common.config import ZenohConfig

LOCAL_ROUTER = "tcp/127.0.0.1:7447"
"""The router `sage up` starts and the other commands connect to by default."""


def add_zenoh_arguments(parser: argparse.ArgumentParser) -> None:
    """The same Zenoh flags on every command that opens a session (as in Zenoh's own examples)."""
    group = parser.add_argument_group("zenoh")
    group.add_argument("--mode", choices=["peer", "client", "router"], help="Zenoh session mode")
    group.add_argument(
        "--connect", action="append", metavar="ENDPOINT", help="endpoint to connect to (repeatable)"
    )
    group.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="endpoint to listen on (repeatable)"
    )
    group.add_argument("--robot", default=None, help="robot id in key expressions (default robot0)")


def add_service_config_arguments(parser: argparse.ArgumentParser, set_help: str | None = None) -> None:
    """``--config FILE`` and repeatable ``--set KEY=VALUE`` for a service's config."""
    parser.add_argument("--config", help="YAML config file")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE", help=set_help)


def client_session(args: argparse.Namespace) -> ZenohConfig:
    """The session of a command that talks to a running stack: a client of the local router by default."""
    from sage.common.config import ZenohConfig

    return ZenohConfig(
        mode=args.mode or "client", connect=args.connect or [LOCAL_ROUTER], listen=args.listen or []
    )


def robot_id(args: argparse.Namespace) -> str:
    """The robot named with ``--robot``, else robot0."""
    return str(args.robot or "robot0")


def service_config(args: argparse.Namespace) -> tuple[Any, Any]:
    """The service class named by ``args.service`` and its effective config (defaults, file, flags, env)."""
    from sage.common.config import load_config
    from sage.registry import service_class

    cls = service_class(args.service)
    return cls, load_config(cls.config_model, args.service, args.config, _overrides(args))


def _overrides(args: argparse.Namespace) -> list[str]:
    """``--set`` items, then the Zenoh flags as the config fields they stand for."""
    out = list(args.set or [])
    if args.mode:
        out.append(f"zenoh.mode={args.mode}")
    if args.connect:
        out.append(f"zenoh.connect={json.dumps(args.connect)}")
    if args.listen:
        out.append(f"zenoh.listen={json.dumps(args.listen)}")
    if args.robot:
        out.append(f"robot_id={args.robot}")
    return out
