"""``sage run SERVICE``: one service, its core behind a Zenoh adapter, in this process until Ctrl-C."""

from __future__ import annotations

import argparse
import logging
from collections.abc import Iterator

from sage.registry import SERVICES

from .options import add_service_config_arguments, add_zenoh_arguments, service_config, warn_deprecated


class _ServiceChoices:
    """The services ``sage run`` lists, and accepts; ``router`` is accepted but not listed.

    The router is no SAGE service (it has its own command, ``sage router``); ``sage run router`` still
    works for one release, with a warning.
    """

    def __contains__(self, name: object) -> bool:
        return name in SERVICES

    def __iter__(self) -> Iterator[str]:
        return (name for name in SERVICES if name != "router")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("service", choices=_ServiceChoices(), help="which service")
    add_service_config_arguments(parser, set_help="override a config field, e.g. rate_hz=5")
    add_zenoh_arguments(parser, service=True)


def run(args: argparse.Namespace) -> int:
    if args.service == "router":
        warn_deprecated("`sage run router`", "`sage router`")
    cls, config = service_config(args)
    logging.getLogger().setLevel(config.log_level)
    cls(config).run()
    return 0
