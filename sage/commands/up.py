"""``sage up``: a Zenoh router and the chosen services as local processes; Ctrl-C stops them all."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .options import LOCAL_ROUTER

DEFAULT_SERVICES = ["sim", "scorer", "detector", "memory", "coordinator"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "services", nargs="*", default=DEFAULT_SERVICES, help="services to start (default: all)"
    )
    parser.add_argument("--router", default=LOCAL_ROUTER, help="router endpoint")
    parser.add_argument("--robot", default=None, help="robot id")
    parser.add_argument("--config-dir", help="folder with SERVICE.yaml config files")
    parser.add_argument("--log-dir", help="write each process's log to DIR/SERVICE.log")
    parser.add_argument("--duration-s", type=float, default=None, help="stop after this many seconds")


def run(args: argparse.Namespace) -> int:
    from sage.launcher import start_stack

    log_dir = Path(args.log_dir) if args.log_dir else None
    if log_dir:
        log_dir.mkdir(parents=True, exist_ok=True)
    config_dir = Path(args.config_dir) if args.config_dir else None
    group = start_stack(args.services, args.router, args.robot or "robot0", config_dir, log_dir)
    print(f"started router ({args.router}) and {', '.join(args.services)}; Ctrl-C stops them all")
    if log_dir:
        print(f"logs in {log_dir}/")
    try:
        deadline = None if args.duration_s is None else time.monotonic() + args.duration_s
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.5)
            failed = group.failed()
            if failed:
                for name, code in failed:
                    print(f"{name} exited with code {code}; stopping the stack", file=sys.stderr)
                return 1
    except KeyboardInterrupt:
        print("\nstopping ...")
    finally:
        group.stop()
    return 0
