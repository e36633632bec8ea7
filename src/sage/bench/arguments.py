"""Argument types the benchmarks share (``sage bench NAME --help`` shows each bench's own options)."""

from __future__ import annotations

import argparse
from collections.abc import Callable


def count_in(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number from ``lo`` to ``hi``, refused with the range otherwise."""

    def parse(text: str) -> int:
        if not text.isdigit() or not lo <= int(text) <= hi:
            raise argparse.ArgumentTypeError(f"must be {lo} to {hi}, got {text!r}")
        return int(text)

    return parse
