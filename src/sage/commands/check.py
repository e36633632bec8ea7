"""``sage check reliability``: fuzz, kills, a kill mid-snapshot and a soak on a local stack (:mod:`sage.reliability`)."""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

from sage.common.exit_codes import ExitCode


def add_commands(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "reliability",
        help="start a local stack and attack it: malformed payloads, kill -9, a kill mid-snapshot, a soak",
        description=(
            "Start the router and the five services as processes (sage up's supervision), send malformed "
            "payloads to every key and queryable, kill the scorer, detector and memory during a search, "
            "kill the memory during snapshot saves, then soak with a search running while sampling each "
            "service's memory. Exit 0 when nothing crashed, hung or was lost, 1 otherwise."
        ),
    )
    parser.add_argument(
        "--minutes",
        type=float,
        default=10.0,
        help="total duration; what the faults leave is the soak (min 15 s)",
    )
    parser.add_argument(
        "--search-time-limit-s",
        type=float,
        default=60.0,
        help="sim-time limit of the search during the kills",
    )
    parser.add_argument(
        "--run-dir", help="keep the stack's logs, scene and snapshots here (default: a temporary folder)"
    )
    parser.add_argument(
        "--json", action="store_true", help="print the report as one JSON object instead of a table"
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from sage.reliability.check import check_reliability

    def log(line: str) -> None:
        print(line, file=sys.stderr if args.json else sys.stdout, flush=True)

    with tempfile.TemporaryDirectory(prefix="sage-reliability-") as scratch:
        run_dir = Path(args.run_dir) if args.run_dir else Path(scratch)
        run_dir.mkdir(parents=True, exist_ok=True)
        report = check_reliability(args.minutes, run_dir, args.search_time_limit_s, log)
    print(json.dumps(report.as_json(), default=str) if args.json else report.table())
    return ExitCode.OK if report.ok else ExitCode.NOT_FOUND
