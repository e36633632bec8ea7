"""``sage memory query PROMPT``: ask the running memory what it holds that matches a prompt.

Prints the memory graph nodes best first (position in the map frame, score, points), or with
``--json`` one object: the reply without the point cloud. Exit 0 when the memory has a node for the
prompt, 1 when it has none.
"""

from __future__ import annotations

import argparse
import json

from sage.common.exit_codes import ExitCode

from .options import add_zenoh_arguments, client_session, robot_id


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    query = subparsers.add_parser(
        "query",
        help="memory graph nodes for a prompt, from the running memory",
        description="Top-k region retrieval in the running memory (memory/query): the nodes, best first.",
    )
    query.add_argument("prompt", help='what to look for, e.g. "bed"')
    query.add_argument("--top-k", type=int, default=10, help="regions retrieved (1 to 100)")
    query.add_argument("--timeout-s", type=float, default=10.0, help="how long to wait for the answer (s)")
    query.add_argument("--json", action="store_true", help="print the reply as one JSON object")
    add_zenoh_arguments(query)
    query.set_defaults(func=run_query)


def run_query(args: argparse.Namespace) -> int:
    from sage.common.schemas import MemoryQuery, MemoryReply
    from sage.common.transport import Transport, open_session

    request = MemoryQuery(prompt=args.prompt, top_k=args.top_k)  # a bad prompt or top_k fails here
    session = open_session(client_session(args))
    try:
        transport = Transport(session, robot_id(args))
        reply = transport.call("memory/query", request, MemoryReply, args.timeout_s)
    finally:
        session.close()
    if args.json:
        print(json.dumps(reply.model_dump(mode="json", exclude={"points", "point_scores"})))
    elif not reply.nodes:
        print(f"the memory holds nothing for {args.prompt!r} ({reply.latency_s * 1000:.0f} ms)")
    else:
        print(f"{len(reply.nodes)} nodes for {args.prompt!r} ({reply.latency_s * 1000:.0f} ms):")
        for node in reply.nodes:
            x, y, z = node.position
            belief = "" if node.confidence is None else f", confidence {node.confidence:.2f}"
            print(
                f"  #{node.id}: ({x:.2f}, {y:.2f}, {z:.2f}) m, score {node.score:.3f}, {node.n_points} points"
                + belief
            )
    return ExitCode.OK if reply.nodes else ExitCode.NOT_FOUND
