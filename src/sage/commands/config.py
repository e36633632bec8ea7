"""``sage config show SERVICE``: a service's effective configuration (defaults, file, ``--set``, environment)."""

from __future__ import annotations

import argparse
import sys

from sage.registry import SERVICES

from .options import add_service_config_arguments, add_zenoh_arguments, service_config


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """Register ``show`` under the caller's ``config`` command."""
    show = subparsers.add_parser(
        "show", help="print the effective config (defaults, file, --set, environment)"
    )
    show.add_argument("service", choices=list(SERVICES), help="which service")
    show.add_argument("--json", action="store_true", help="print the config as one JSON object, not YAML")
    add_service_config_arguments(show)
    add_zenoh_arguments(show)
    show.set_defaults(func=show_config)


def show_config(args: argparse.Namespace) -> int:
    from sage.common.config import dump_config

    _, config = service_config(args)
    sys.stdout.write(config.model_dump_json() + "\n" if args.json else dump_config(config))
    return 0
