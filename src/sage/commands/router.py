"""``sage router``: a Zenoh router in this process until Ctrl-C, the hub every service connects to."""

from __future__ import annotations

import argparse
import logging

from .options import add_service_config_arguments, add_zenoh_arguments, service_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_service_config_arguments(
        parser, set_help="override a config field, e.g. zenoh.listen='[\"tcp/0.0.0.0:7447\"]'"
    )
    add_zenoh_arguments(parser, service=True)
    parser.set_defaults(service="router")


def run(args: argparse.Namespace) -> int:
    cls, config = service_config(args)
    logging.getLogger().setLevel(config.log_level)
    cls(config).run()
    return 0
