"""The ``sage`` command line: run services, start a local stack, inspect it, benchmark it.

Sub-commands import their heavy modules only when they run, so ``sage --help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sage.registry import BENCHMARKS, SERVICES

log = logging.getLogger("sage")

DESCRIPTION = """\
SAGE: zero-shot open-vocabulary object search for mobile robots, as Zenoh services.

A robot explores an unknown building, scores what it sees against a text prompt, keeps a persistent
3D semantic memory, and stops in front of each target: "bed", then "toilet", then "a red chair".
Start with `sage up` (a local stack on the built-in simulator) and `sage ping`.
"""

#: packages that contribute sub-commands: module path -> the top-level command they live under
COMMAND_MODULES: dict[str, tuple[str, str]] = {
    "sim": ("sage.services.sim.cli", "the built-in simulator: generate scenes, draw them"),
    "perception": ("sage.calibrate", "perception sensor models: calibration report"),
}


def _zenoh_args(parser: argparse.ArgumentParser) -> None:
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


def _overrides(args: argparse.Namespace) -> list[str]:
    out = list(getattr(args, "set", None) or [])
    if getattr(args, "mode", None):
        out.append(f"zenoh.mode={args.mode}")
    if getattr(args, "connect", None):
        out.append(f"zenoh.connect={json.dumps(args.connect)}")
    if getattr(args, "listen", None):
        out.append(f"zenoh.listen={json.dumps(args.listen)}")
    if getattr(args, "robot", None):
        out.append(f"robot_id={args.robot}")
    return out


def _load_service_config(args: argparse.Namespace) -> tuple[Any, Any]:
    from sage.common.config import load_config
    from sage.registry import service_class

    cls = service_class(args.service)
    return cls, load_config(cls.config_model, args.service, args.config, _overrides(args))


def cmd_run(args: argparse.Namespace) -> int:
    cls, config = _load_service_config(args)
    logging.getLogger().setLevel(config.log_level)
    cls(config).run()
    return 0


def cmd_config_show(args: argparse.Namespace) -> int:
    from sage.common.config import dump_config

    _, config = _load_service_config(args)
    sys.stdout.write(dump_config(config))
    return 0


def cmd_up(args: argparse.Namespace) -> int:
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


def cmd_demo(args: argparse.Namespace) -> int:
    """Start every available service over Zenoh, show who is up, stop them."""
    from sage.common.config import ZenohConfig
    from sage.launcher import start_stack
    from sage.ping import format_table, ping
    from sage.registry import available_services

    services = [name for name in available_services() if name != "router"]
    group = start_stack(services, args.router)
    try:
        time.sleep(args.warmup_s)
        entries = ping(ZenohConfig(mode="client", connect=[args.router]), "robot0")
        print(format_table(entries))
        return 0 if entries else 1
    finally:
        group.stop()


def cmd_ping(args: argparse.Namespace) -> int:
    from sage.common.config import ZenohConfig
    from sage.ping import format_table, ping

    zc = ZenohConfig(
        mode=args.mode or "client", connect=args.connect or ["tcp/127.0.0.1:7447"], listen=args.listen or []
    )
    entries = ping(zc, args.robot or "robot0", args.timeout_s)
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
    return 0 if entries else 1


def cmd_bench(args: argparse.Namespace) -> int:
    module = importlib.import_module(BENCHMARKS[args.bench])
    result = module.run(args)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(_format_result(result))
    return 0


def _format_result(result: dict, indent: str = "") -> str:
    lines = []
    for key, value in result.items():
        if isinstance(value, dict):
            lines.append(f"{indent}{key}:")
            lines.append(_format_result(value, indent + "  "))
        elif isinstance(value, float):
            lines.append(f"{indent}{key}: {value:.4g}")
        else:
            lines.append(f"{indent}{key}: {value}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sage", description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    p = sub.add_parser(
        "run",
        help="run one service in this process until Ctrl-C",
        description="Run one service (its core behind a Zenoh adapter) until SIGINT or SIGTERM.",
    )
    p.add_argument("service", choices=list(SERVICES), help="which service")
    p.add_argument("--config", help="YAML config file")
    p.add_argument(
        "--set", action="append", metavar="KEY=VALUE", help="override a config field, e.g. rate_hz=5"
    )
    _zenoh_args(p)
    p.set_defaults(func=cmd_run)

    p = sub.add_parser("config", help="show a service's effective configuration")
    csub = p.add_subparsers(dest="config_command", required=True, metavar="ACTION")
    show = csub.add_parser("show", help="print the effective config (defaults, file, --set, environment)")
    show.add_argument("service", choices=list(SERVICES))
    show.add_argument("--config", help="YAML config file")
    show.add_argument("--set", action="append", metavar="KEY=VALUE")
    _zenoh_args(show)
    show.set_defaults(func=cmd_config_show)

    p = sub.add_parser(
        "up",
        help="start a router and services as local processes",
        description="Start a Zenoh router and the chosen services as processes; Ctrl-C stops all.",
    )
    p.add_argument(
        "services",
        nargs="*",
        default=["sim", "scorer", "detector", "memory", "coordinator"],
        help="services to start (default: all)",
    )
    p.add_argument("--router", default="tcp/127.0.0.1:7447", help="router endpoint")
    p.add_argument("--robot", default=None, help="robot id")
    p.add_argument("--config-dir", help="folder with SERVICE.yaml config files")
    p.add_argument("--log-dir", help="write each process's log to DIR/SERVICE.log")
    p.add_argument("--duration-s", type=float, default=None, help="stop after this many seconds")
    p.set_defaults(func=cmd_up)

    p = sub.add_parser("demo", help="the main job: a local stack on the built-in simulator")
    p.add_argument("--router", default="tcp/127.0.0.1:7447", help="router endpoint")
    p.add_argument("--warmup-s", type=float, default=8.0, help="seconds to let services start")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser("ping", help="list live services and their loop rates")
    _zenoh_args(p)
    p.add_argument("--timeout-s", type=float, default=2.0, help="how long to wait for answers")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_ping)

    p = sub.add_parser("bench", help="run a benchmark", description="Run a benchmark; medians and ratios.")
    bsub = p.add_subparsers(dest="bench", required=True, metavar="NAME")
    for name, module_path in BENCHMARKS.items():
        try:
            module = importlib.import_module(module_path)
        except ModuleNotFoundError:
            continue
        bp = bsub.add_parser(name, help=(module.__doc__ or "").strip().splitlines()[0])
        bp.add_argument("--json", action="store_true", help="print JSON")
        module.add_arguments(bp)
        bp.set_defaults(func=cmd_bench)

    for command, (module_path, help_text) in COMMAND_MODULES.items():
        try:
            module = importlib.import_module(module_path)
        except ModuleNotFoundError:
            continue
        cp = sub.add_parser(command, help=help_text)
        module.add_commands(cp.add_subparsers(dest=f"{command}_command", required=True, metavar="ACTION"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    from sage.common.config import ConfigError
    from sage.common.errors import SageError

    try:
        return int(args.func(args))
    except (ConfigError, SageError, KeyError) as exc:
        print(f"sage: error: {exc}", file=sys.stderr)
        return 2
