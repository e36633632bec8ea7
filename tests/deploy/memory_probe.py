"""Ask a running memory service over Zenoh and print JSON: the tests' client inside a network namespace.

    python tests/deploy/memory_probe.py --connect tcp/127.0.0.1:7447 stats
    python tests/deploy/memory_probe.py --connect tcp/127.0.0.1:7447 query bed --top-k 5
    python tests/deploy/memory_probe.py --connect tcp/127.0.0.1:7447 rtt --count 7

It logs in as $SAGE_ZENOH_USER with $SAGE_ZENOH_PASSWORD_FILE when they are set, like the sage commands.

``rtt`` times ``memory/stats`` round trips (the smallest request the memory answers) and prints their
median, so a test can see the latency of the link to a remote memory.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Sequence

from sage.commands.options import PASSWORD_FILE_VARIABLE, USER_VARIABLE
from sage.common.config import ZenohConfig
from sage.common.schemas import Empty, MemoryQuery, MemoryReply, MemoryStats
from sage.common.transport import Transport, open_session


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--connect", required=True, help="Zenoh endpoint of the stack's router")
    parser.add_argument("--robot", default="robot0")
    parser.add_argument("--timeout-s", type=float, default=10.0)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("stats", help="memory/stats")
    query = sub.add_parser("query", help="memory/query")
    query.add_argument("prompt")
    query.add_argument("--top-k", type=int, default=5)
    rtt = sub.add_parser("rtt", help="median round trip of memory/stats")
    rtt.add_argument("--count", type=int, default=7)
    args = parser.parse_args(argv)

    user, password_file = os.environ.get(USER_VARIABLE), os.environ.get(PASSWORD_FILE_VARIABLE)
    session = open_session(
        ZenohConfig(
            mode="client", connect=[args.connect], user=user or None, password_file=password_file or None
        )
    )
    try:
        transport = Transport(session, args.robot)
        if args.command == "stats":
            out = transport.call("memory/stats", Empty(), MemoryStats, args.timeout_s).model_dump(mode="json")
        elif args.command == "query":
            reply = transport.call(
                "memory/query", MemoryQuery(prompt=args.prompt, top_k=args.top_k), MemoryReply, args.timeout_s
            )
            out = {"nodes": [n.model_dump(mode="json") for n in reply.nodes], "latency_s": reply.latency_s}
        else:
            transport.call("memory/stats", Empty(), MemoryStats, args.timeout_s)  # routes are set up now
            times = []
            for _ in range(args.count):
                start = time.perf_counter()
                transport.call("memory/stats", Empty(), MemoryStats, args.timeout_s)
                times.append(time.perf_counter() - start)
            out = {"median_s": statistics.median(times), "all_s": times}
        transport.close()
    finally:
        session.close()
    json.dump(out, sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
