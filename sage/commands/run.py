"""``sage run SERVICE``: one service, its core behind a Zenoh adapter, in this process until Ctrl-C."""

from __future__ import annotations

import argparse
import logging

from sage.registry import SERVICES

from .options import add_service_config_arguments, add_zenoh_arguments, service_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("service", choices=list(SERVICES), help="which service")
    add_service_config_arguments(parser, set_help="override a config field, e.g. rate_hz=5")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    cls, config = service_config(args)
    logging.getLogger().setLevel(config.log_level)
    cls(config).run()
    return 0
