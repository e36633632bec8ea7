"""``sage bench NAME``: run one benchmark of :mod:`sage.bench` and print its medians and ratios."""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Sequence
from typing import Any

from sage.registry import BENCHMARKS


class _LoadBenchmarkArguments(argparse._SubParsersAction):
    """Sub-parsers that let a benchmark's module (and its heavy imports) add its arguments only when that
    benchmark is the one asked for, so ``sage --help`` and the other benchmarks stay fast."""

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[Any] | None,
        option_string: str | None = None,
    ) -> None:
        assert isinstance(values, list) and values, values  # argparse hands a sub-parser action [NAME, ...]
        name = values[0]
        importlib.import_module(BENCHMARKS[name][0]).add_arguments(self.choices[name])
        super().__call__(parser, namespace, values, option_string)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    benchmarks = parser.add_subparsers(
        dest="bench", required=True, metavar="NAME", action=_LoadBenchmarkArguments
    )
    for name, (_, help_text) in BENCHMARKS.items():
        benchmark = benchmarks.add_parser(name, help=help_text, description=help_text)
        benchmark.add_argument("--json", action="store_true", help="print JSON")


def run(args: argparse.Namespace) -> int:
    result = importlib.import_module(BENCHMARKS[args.bench][0]).run(args)
    print(json.dumps(result, indent=2) if args.json else format_result(result))
    return 0


def format_result(result: dict, indent: str = "") -> str:
    """A benchmark's nested result as indented ``key: value`` lines, floats to four significant digits."""
    lines = []
    for key, value in result.items():
        if isinstance(value, dict):
            lines.append(f"{indent}{key}:")
            lines.append(format_result(value, indent + "  "))
        elif isinstance(value, float):
            lines.append(f"{indent}{key}: {value:.4g}")
        else:
            lines.append(f"{indent}{key}: {value}")
    return "\n".join(lines)
