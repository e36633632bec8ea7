"""``sage up``: a Zenoh router and the chosen services as local processes, a dead one restarted with
backoff (:mod:`sage.launcher`); Ctrl-C stops them all."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sage.common.exit_codes import ExitCode

from .options import LOCAL_ROUTER, PASSWORD_FILE_VARIABLE, USER_VARIABLE

DEFAULT_SERVICES = ["sim", "scorer", "detector", "memory", "coordinator"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "services", nargs="*", default=DEFAULT_SERVICES, help="services to start (default: all five)"
    )
    parser.add_argument("--router", default=LOCAL_ROUTER, help="endpoint the router listens on")
    parser.add_argument("--robot", default=None, help="robot id in key expressions (default: robot0)")
    parser.add_argument(
        "--robots",
        type=int,
        default=None,
        metavar="N",
        help="a fleet: one memory and one sim shared by robot0..robotN-1 and, per robot, scorer, detector "
        "and coordinator (docs/operations.md, Running a fleet); not with SERVICES or --robot",
    )
    parser.add_argument(
        "--config-dir", help="folder with SERVICE.yaml config files (default: the built-in defaults)"
    )
    parser.add_argument(
        "--log-dir", help="write each process's log to DIR/SERVICE.log (default: this terminal)"
    )
    parser.add_argument(
        "--duration-s",
        type=float,
        default=None,
        help="stop after this many wall-clock seconds (default: run until Ctrl-C)",
    )
    parser.add_argument(
        "--run-dir",
        default="runs/up",
        help="the stack's folder: the memory keeps its snapshots in RUN_DIR/memory and reloads the newest "
        "on start (default: runs/up)",
    )
    parser.add_argument(
        "--access-control",
        action="store_true",
        help="the router asks every link for a password (RUN_DIR/secrets) and enforces the stack's ACL "
        "(sage.access_control); on whenever --router is not a loopback address",
    )
    parser.add_argument(
        "--no-snapshots",
        action="store_true",
        help="keep no memory snapshots (unless the memory's own config names a folder)",
    )


def is_loopback(endpoint: str) -> bool:
    """Whether a ``proto/host:port`` endpoint listens on loopback only."""
    host = endpoint.split("/", 1)[-1].rpartition(":")[0].strip("[]")
    return host in ("localhost", "::1") or host.startswith("127.")


def run(args: argparse.Namespace) -> int:
    from sage.launcher import (
        FLEET_IDENTITIES_SHARED,
        MAX_FLEET_ROBOTS,
        fleet_robot_ids,
        start_fleet,
        start_stack,
    )

    fleet = args.robots is not None
    if fleet and (args.robot is not None or args.services != DEFAULT_SERVICES):
        print("sage up: --robots starts the whole fleet; leave out SERVICES and --robot", file=sys.stderr)
        return ExitCode.USAGE
    if fleet and not 1 <= args.robots <= MAX_FLEET_ROBOTS:
        print(f"sage up: --robots must be 1 to {MAX_FLEET_ROBOTS}, got {args.robots}", file=sys.stderr)
        return ExitCode.USAGE

    log_dir = Path(args.log_dir) if args.log_dir else None
    if log_dir:
        log_dir.mkdir(parents=True, exist_ok=True)
    config_dir = Path(args.config_dir) if args.config_dir else None
    from sage.access_control import IDENTITIES, fleet_identities, write_credentials

    snapshot_dir = None if args.no_snapshots else Path(args.run_dir) / "memory"
    secured = args.access_control or not is_loopback(args.router)
    identities = (
        fleet_identities(fleet_robot_ids(args.robots), FLEET_IDENTITIES_SHARED) if fleet else IDENTITIES
    )
    credentials = write_credentials(Path(args.run_dir) / "secrets", identities) if secured else None
    if fleet:
        group = start_fleet(
            args.robots, args.router, config_dir, log_dir, snapshot_dir=snapshot_dir, credentials=credentials
        )
        last = f"robot{args.robots - 1}"
        started = (
            f"one memory and one sim shared by robot0..{last}, each robot's scorer, detector, coordinator"
        )
    else:
        group = start_stack(
            args.services,
            args.router,
            args.robot or "robot0",
            config_dir,
            log_dir,
            snapshot_dir=snapshot_dir,
            credentials=credentials,
        )
        started = ", ".join(args.services)
    print(f"started router ({args.router}) and {started}; Ctrl-C stops them all")
    if credentials is not None:
        print(
            "access control on; other sage commands log in with "
            f"{USER_VARIABLE}=operator {PASSWORD_FILE_VARIABLE}={credentials.password_file('operator')}"
        )
    if snapshot_dir is not None and "memory" in args.services:
        print(f"memory snapshots in {snapshot_dir}/ (--no-snapshots: none)")
    if log_dir:
        print(f"logs in {log_dir}/")
    try:
        deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.5)
            for event in group.supervise(time.monotonic()):  # a dead process is restarted, not fatal
                print(event, file=sys.stderr)
    except KeyboardInterrupt:
        print("\nstopping ...")
    finally:
        group.stop()
    return ExitCode.OK
