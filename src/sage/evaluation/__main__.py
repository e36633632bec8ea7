"""``python -m sage.evaluation`` is ``sage eval`` (until and besides its mount in the top-level CLI)."""

import argparse
import logging

from sage.evaluation.cli import add_commands, make_run_default


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m sage.evaluation", description=__doc__)
    sub = parser.add_subparsers(dest="eval_command", metavar="ACTION")
    add_commands(sub)
    make_run_default(parser, sub)
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    return int(args.func(args))


raise SystemExit(main())
