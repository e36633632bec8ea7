"""``sage cancel [TASK]``: cancel the coordinator's running search; the robot stops where it is."""

from __future__ import annotations

import argparse
import json

from .options import add_zenoh_arguments, client_session, robot_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "task", nargs="?", default="", help="task id (from `sage search --json`; default: whatever runs)"
    )
    parser.add_argument("--timeout-s", type=float, default=10.0, help="how long to wait for the answer (s)")
    parser.add_argument("--json", action="store_true", help="print the answer as one JSON object")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.schemas import Ack, TaskRef
    from sage.common.transport import Transport, open_session

    session = open_session(client_session(args))
    try:
        transport = Transport(session, robot_id(args))
        ack = transport.call("search/cancel", TaskRef(task_id=args.task), Ack, args.timeout_s)
    finally:
        session.close()
    print(json.dumps({"canceled": True, "message": ack.message}) if args.json else ack.message)
    return 0
