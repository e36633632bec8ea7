"""``sage view``: PNGs of the coordinator's value map, exploration map, relevance maps, nodes and trajectory."""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_zenoh_arguments, client_session, robot_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="views", help="folder for the PNG files")
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.schemas import Empty, ImageSet
    from sage.common.transport import Transport, open_session

    session = open_session(client_session(args))
    try:
        reply = Transport(session, robot_id(args)).call("search/view", Empty(), ImageSet, timeout_s=30.0)
    finally:
        session.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name, image in reply.images.items():
        path = out / f"{name}.{image.encoding}"
        path.write_bytes(image.data)
        print(path)
    return 0
