"""The ``sage`` command line: run services, start a local stack, inspect it, benchmark it.

Sub-commands import their heavy modules only when they run, so ``sage --help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import signal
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

#: top-level commands contributed by packages: command -> (help, modules with ``add_commands(subparsers)``)
COMMAND_MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "sim": (
        "the built-in simulator: generate, draw and import scenes",
        ("sage.scenes.cli", "sage.scenes.importers.cli"),
    ),
    "perception": ("perception sensor models: calibration report", ("sage.calibrate",)),
    "eval": ("evaluation: episodes, baselines, the thesis experiments, reports", ("sage.evaluation.cli",)),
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
    from sage.demo import run_demo

    out = Path(args.out) if args.out else Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
    run_demo(
        out,
        scene_seed=args.scene_seed,
        scene_dir=Path(args.scene) if args.scene else None,
        targets=args.targets or None,
        num_queries=args.queries,
        time_limit_s=args.time_limit_s,
        seed=args.seed,
        time_scale=args.time_scale,
    )
    return 0


def cmd_search(args: argparse.Namespace) -> int:
    from sage.common.config import ZenohConfig
    from sage.common.schemas import SearchRequest, SearchStatus
    from sage.common.transport import Transport, open_session
    from sage.search_client import SearchClient, progress_line

    zc = ZenohConfig(
        mode=args.mode or "client", connect=args.connect or ["tcp/127.0.0.1:7447"], listen=args.listen or []
    )
    session = open_session(zc)
    try:
        client = SearchClient(Transport(session, args.robot or "robot0"))
        tty = sys.stdout.isatty()
        failures = 0
        for prompt in args.prompts:
            request = SearchRequest(
                prompt=prompt,
                zero_shot_prompt=args.zero_shot,
                time_limit_s=args.time_limit_s,
                soft_threshold=args.soft_threshold,
                hard_threshold=args.hard_threshold,
            )

            def show(status: SearchStatus, tty: bool = tty) -> None:
                if tty:
                    print("\r" + progress_line(status)[:150].ljust(150), end="", flush=True)

            result = client.run(request, on_status=show)
            if tty:
                print()
            x, y, _ = result.final_pose.position
            print(
                f"{prompt!r}: {result.outcome} ({result.reason}); stopped at ({x:.2f}, {y:.2f}) after "
                f"{result.path_length_m:.1f} m and {result.elapsed_s:.0f} s"
            )
            if result.image is not None and args.save_images:
                Path(args.save_images).mkdir(parents=True, exist_ok=True)
                image_path = Path(args.save_images) / f"{result.task_id}.{result.image.encoding}"
                image_path.write_bytes(result.image.data)
                print(f"  evidence image: {image_path}")
            failures += result.outcome != "found"
        return 0 if failures == 0 else 1
    finally:
        session.close()


def cmd_view(args: argparse.Namespace) -> int:
    from sage.common.config import ZenohConfig
    from sage.common.schemas import Empty, ImageSet
    from sage.common.transport import Transport, open_session

    zc = ZenohConfig(
        mode=args.mode or "client", connect=args.connect or ["tcp/127.0.0.1:7447"], listen=args.listen or []
    )
    session = open_session(zc)
    try:
        reply = Transport(session, args.robot or "robot0").call(
            "search/view", Empty(), ImageSet, timeout_s=30.0
        )
    finally:
        session.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, image in reply.images.items():
        path = out / f"{name}.{image.encoding}"
        path.write_bytes(image.data)
        print(path)
    return 0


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
    module = importlib.import_module(BENCHMARKS[args.bench][0])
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


def build_parser(argv: Sequence[str] = ()) -> argparse.ArgumentParser:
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

    p = sub.add_parser(
        "demo",
        help="the main job: a multi-object search over Zenoh on the built-in simulator",
        description="Generate a home, start every service as its own process over Zenoh, search for several "
        "objects one after another (memory persists), and judge each query against ground truth. Writes a "
        "JSON report and a trajectory picture. Results are about the method with the simulator's sensor models.",
    )
    p.add_argument("--scene-seed", type=int, default=1, help="seed of the generated home")
    p.add_argument("--scene", help="use this scene directory instead of generating one")
    p.add_argument("--targets", nargs="*", help="categories to search for (default: picked from the scene)")
    p.add_argument("--queries", type=int, default=3, help="how many targets to pick")
    p.add_argument("--time-limit-s", type=float, default=300.0, help="time limit per query (sim seconds)")
    p.add_argument("--seed", type=int, default=0, help="seed of the start pose and sensor noise")
    p.add_argument(
        "--time-scale",
        type=float,
        default=2.0,
        help="sim seconds per wall second (default 2: the demo takes about 4 minutes); every service's rate scales with it",
    )
    p.add_argument("--out", help="output folder (default runs/demo-TIME)")
    p.set_defaults(func=cmd_demo)

    p = sub.add_parser(
        "search",
        help="search for objects, one after another, on a running stack",
        description="Drive the coordinator's search API with a live progress line.",
    )
    p.add_argument("prompts", nargs="+", help='what to find, e.g. "bed" "toilet" "a red chair"')
    p.add_argument("--zero-shot", default=None, help='value-map prompt, e.g. "a door leading to a bed"')
    p.add_argument("--time-limit-s", type=float, default=300.0)
    p.add_argument("--soft-threshold", type=float, default=0.6)
    p.add_argument("--hard-threshold", type=float, default=0.8)
    p.add_argument("--save-images", metavar="DIR", help="write each confirmed target's image here")
    _zenoh_args(p)
    p.set_defaults(func=cmd_search)

    p = sub.add_parser(
        "view",
        help="write PNGs of the coordinator's maps, nodes and trajectory",
        description="Fetch the coordinator's value map, exploration map, relevance maps, graph "
        "nodes and trajectory as pictures.",
    )
    p.add_argument("--out", default="views", help="folder for the PNG files")
    _zenoh_args(p)
    p.set_defaults(func=cmd_view)

    p = sub.add_parser("ping", help="list live services and their loop rates")
    _zenoh_args(p)
    p.add_argument("--timeout-s", type=float, default=2.0, help="how long to wait for answers")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=cmd_ping)

    p = sub.add_parser("bench", help="run a benchmark", description="Run a benchmark; medians and ratios.")
    bsub = p.add_subparsers(dest="bench", required=True, metavar="NAME")
    # a benchmark's module (and its heavy imports) loads only when that benchmark is asked for
    asked = argv[argv.index("bench") + 1] if "bench" in argv[:-1] else None
    for name, (module_path, help_text) in BENCHMARKS.items():
        bp = bsub.add_parser(name, help=help_text, description=help_text)
        bp.add_argument("--json", action="store_true", help="print JSON")
        if name == asked:
            importlib.import_module(module_path).add_arguments(bp)
        bp.set_defaults(func=cmd_bench)

    for command, (help_text, module_paths) in COMMAND_MODULES.items():
        cp = sub.add_parser(command, help=help_text)
        actions = cp.add_subparsers(dest=f"{command}_command", required=True, metavar="ACTION")
        for module_path in module_paths:
            module = importlib.import_module(module_path)
            module.add_commands(actions)
            if hasattr(module, "make_run_default"):  # `sage eval --config smoke` means `sage eval run ...`
                module.make_run_default(cp, actions)
    return parser


def _exit_on_sigterm() -> None:
    """SIGTERM unwinds like Ctrl-C, so commands that started processes stop them in their ``finally``."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    from sage.common.config import ConfigError
    from sage.common.errors import SageError

    if args.command != "run":  # services install their own handlers (clean lifecycle shutdown)
        _exit_on_sigterm()
    try:
        return int(args.func(args))
    except (ConfigError, SageError, KeyError, ValueError) as exc:
        print(f"sage: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sage: interrupted", file=sys.stderr)
        return 130
