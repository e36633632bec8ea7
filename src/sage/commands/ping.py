"""``sage ping``: the live services, with their loop rates and metrics ports."""

from __future__ import annotations

import argparse
import json
import sys

from sage.common.exit_codes import ExitCode

from .options import add_zenoh_arguments, client_session, robot_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_zenoh_arguments(parser)
    parser.add_argument(
        "--timeout-s", type=float, default=2.0, help="how long to wait for answers, in seconds"
    )
    parser.add_argument("--json", action="store_true", help="print a JSON list, one object per instance")


def run(args: argparse.Namespace) -> int:
    from sage.ping import format_table, ping

    entries = ping(client_session(args), robot_id(args), args.timeout_s)
    if args.json:
        print(
            json.dumps(
                [
                    {
                        "service": e.service,
                        "instance": e.instance,
                        "health": e.health.model_dump(mode="json") if e.health else None,
                        "error": e.error,
                    }
                    for e in entries
                ],
                indent=2,
            )
        )
    else:
        print(format_table(entries))
    if not entries:
        print("sage: no service is up on this router; start them (`sage up`)", file=sys.stderr)
        return ExitCode.UNREACHABLE
    return ExitCode.OK
