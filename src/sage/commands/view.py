"""``sage view``: PNGs of the coordinator's value map, exploration map, relevance maps, nodes and trajectory."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from .options import add_zenoh_arguments, client_session, robot_id


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", default="views", help="folder for the PNG files")
    parser.add_argument("--timeout-s", type=float, default=30.0, help="how long to wait for the maps (s)")
    parser.add_argument(
        "--json", action="store_true", help="print the files written as one JSON object (name: file)"
    )
    add_zenoh_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from sage.common.schemas import Empty, ImageSet
    from sage.common.transport import Transport, open_session

    session = open_session(client_session(args))
    try:
        reply = Transport(session, robot_id(args)).call(
            "search/view", Empty(), ImageSet, timeout_s=args.timeout_s
        )
    finally:
        session.close()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    written = {}
    for name, image in reply.images.items():
        path = out / f"{name}.{image.encoding}"
        path.write_bytes(image.data)
        written[name] = str(path)
    print(json.dumps({"files": written}) if args.json else "\n".join(written.values()))
    return 0
