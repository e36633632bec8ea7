"""The ``sage`` command line: run services, start a local stack, inspect it, benchmark it.

This module only mounts the commands; each lives in its own module (:mod:`sage.commands` and the
packages that contribute a group). Commands import their heavy modules only when they run, so
``sage --help`` answers at once.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import signal
import sys
import traceback
from collections.abc import Sequence
from dataclasses import dataclass

from sage.commands.failures import EPILOG, Failure, describe, one_line
from sage.commands.options import ArgumentParser
from sage.common.bounded_text import configure_logging
from sage.common.exit_codes import ExitCode

DESCRIPTION = """\
SAGE: zero-shot open-vocabulary object search for mobile robots, as Zenoh services.

A robot explores an unknown building, scores what it sees against a text prompt, keeps a persistent
3D semantic memory, and stops in front of each target: "bed", then "toilet", then "a red chair".
Start with `sage up` (a local stack on the built-in simulator) and `sage ping`.
"""


@dataclass(frozen=True)
class Command:
    """A top-level command: its help line, its modules and, optionally, a longer description.

    A module either adds the command's own arguments (``add_arguments(parser)`` and ``run(args)``) or
    sub-commands (``add_commands(subparsers)``; several modules may share one group, and a module with
    ``make_run_default(parser, subparsers)`` may let the group run without a sub-command).
    """

    help: str
    modules: tuple[str, ...]
    description: str | None = None


COMMANDS: dict[str, Command] = {
    "run": Command(
        "run one service in this process until Ctrl-C",
        ("sage.commands.run",),
        "Run one service (its core behind a Zenoh adapter) until SIGINT or SIGTERM.",
    ),
    "router": Command(
        "run a Zenoh router in this process until Ctrl-C (the hub `sage up` starts)",
        ("sage.commands.router",),
        "A Zenoh session in router mode that routes for every service and client connecting to it; "
        "for machines without the zenohd binary (containers use the eclipse/zenoh image instead).",
    ),
    "config": Command("show a service's effective configuration", ("sage.commands.config",)),
    "secrets": Command(
        "write a stack's passwords and its router's access-control config",
        ("sage.commands.secrets",),
        "Write one password per identity (services and operator), the router's dictionary and its "
        "config with the ACL derived from the manifests; docker-compose.yml runs it before the router.",
    ),
    "up": Command(
        "start a router and services as local processes",
        ("sage.commands.up",),
        "Start a Zenoh router and the chosen services as processes; Ctrl-C stops all.",
    ),
    "demo": Command(
        "the main job: a multi-object search over Zenoh on the built-in simulator",
        ("sage.commands.demo",),
        "Generate a home, start every service as its own process over Zenoh, search for several "
        "objects one after another (memory persists), and judge each query against ground truth. Writes a "
        "JSON report and a trajectory picture. Results are about the method with the simulator's sensor models.",
    ),
    "search": Command(
        "search for objects, one after another, on a running stack",
        ("sage.commands.search",),
        "Drive the coordinator's search API with a live progress line (on a terminal; a line every "
        "few seconds otherwise). Ctrl-C cancels the search on the coordinator. --json prints one JSON "
        "object per query (JSON lines); --follow adds the progress as JSON lines.",
    ),
    "cancel": Command(
        "cancel the running search on the coordinator",
        ("sage.commands.cancel",),
        "Cancel the coordinator's running search (or only the task named); the robot stops.",
    ),
    "view": Command(
        "write PNGs of the coordinator's maps, nodes and trajectory",
        ("sage.commands.view",),
        "Fetch the coordinator's value map, exploration map, relevance maps, graph "
        "nodes and trajectory as pictures.",
    ),
    "ping": Command("list live services and their loop rates", ("sage.commands.ping",)),
    "record": Command(
        "record the robot's ROS 2 topics into a bag (MCAP)",
        ("sage.commands.record",),
        "Subscribe to a ROS 2 robot's topics over Zenoh (rmw_zenoh or zenoh-bridge-ros2dds keys) and write "
        'them to a rosbag2 folder with MCAP storage and CDR messages; docs/robot.md, "Bags".',
    ),
    "replay": Command(
        "publish a ROS 2 bag onto Zenoh as the robot would",
        ("sage.commands.replay",),
        "Publish an MCAP bag's ROS 2 messages on their topics at their recorded pace, so that the bridge, "
        "the memory and the detector build the memory from a recording.",
    ),
    "memory": Command("ask the running memory: query", ("sage.commands.memory",)),
    "models": Command(
        "the real backends' models: list, check, YOLO-E prompt embeddings",
        ("sage.commands.models",),
        "What the real backends (BLIP-2 scorer, YOLO-E detector, FastSAM+CLIP memory) need, where they "
        "look, and whether it is there; nothing is downloaded.",
    ),
    "check": Command("check the stack: reliability under attack and faults", ("sage.commands.check",)),
    "bench": Command("run a benchmark", ("sage.commands.bench",), "Run a benchmark; medians and ratios."),
    "sim": Command(
        "the built-in simulator: generate, draw and import scenes",
        ("sage.scenes.cli", "sage.scenes.importers.cli"),
    ),
    "perception": Command("perception sensor models: calibration report", ("sage.calibrate",)),
    "eval": Command(
        "evaluation: episodes, baselines, the thesis experiments, reports", ("sage.evaluation.cli",)
    ),
}


def build_parser() -> argparse.ArgumentParser:
    """The whole command line, each command added by its own modules."""
    parser = ArgumentParser(prog="sage", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument(
        "-v", "--verbose", action="store_true", help="debug logging, and the traceback of an error"
    )
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, command in COMMANDS.items():
        command_parser = commands.add_parser(
            name, help=command.help, description=command.description, epilog=EPILOG
        )
        actions = None
        for module_path in command.modules:
            module = importlib.import_module(module_path)
            if not hasattr(module, "add_commands"):
                module.add_arguments(command_parser)
                command_parser.set_defaults(func=module.run)
                continue
            if actions is None:
                actions = command_parser.add_subparsers(
                    dest=f"{name}_command", required=True, metavar="ACTION"
                )
            module.add_commands(actions)
            if hasattr(module, "make_run_default"):  # `sage eval --config smoke` means `sage eval run ...`
                module.make_run_default(command_parser, actions)
    return parser


def _exit_on_sigterm() -> None:
    """SIGTERM unwinds like Ctrl-C, so commands that started processes stop them in their ``finally``."""

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, handler)


INTERRUPTED = 130
"""Exit status after Ctrl-C, as a shell reports a process killed by SIGINT (128 + 2)."""


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    configure_logging(logging.DEBUG if args.verbose else logging.INFO)
    if args.command not in ("run", "router"):  # services install their own handlers (clean shutdown)
        _exit_on_sigterm()
    try:
        return int(args.func(args))
    except KeyboardInterrupt as exc:
        print(f"sage: {exc or 'interrupted'}", file=sys.stderr)
        return INTERRUPTED
    except Exception as exc:
        if args.verbose:
            traceback.print_exc()
        failure = describe(exc) or Failure(
            ExitCode.NOT_FOUND,
            f"{type(exc).__name__}: {one_line(exc)}" + ("" if args.verbose else " (-v shows the traceback)"),
        )
        print(f"sage: error: {failure.message}", file=sys.stderr)
        return failure.code
