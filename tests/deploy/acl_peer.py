"""The peers of the access-control test, one process per role, each in its own network namespace.

    python tests/deploy/acl_peer.py owners  --connect E --credentials DIR --report FILE --until FILE
    python tests/deploy/acl_peer.py attempt --connect E [--user NAME --credentials DIR]

``owners`` logs in as the sim, the memory and the coordinator (their own credentials), serves what
each owns (``nav/goto``, ``memory/{clear,save,load,query}``, ``search/cancel``), watches ``task/prompt``,
``scorer/similarity`` and the liveliness tokens, and when the ``--until`` file appears writes what
reached it as JSON to ``--report``. ``attempt`` tries each guarded action once and prints JSON: whether
it could connect at all, and each call's replies.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import zenoh

from sage.common.config import ZenohConfig
from sage.common.transport import zenoh_config

ROBOT = "robot0"
CALLS = ("nav/goto", "memory/clear", "memory/save", "memory/load", "search/cancel")


def key(suffix: str) -> str:
    return f"sage/{ROBOT}/{suffix}"


def session(endpoint: str, user: str | None, credentials: Path | None) -> zenoh.Session:
    password_file = str(credentials / user / "password") if user and credentials else None
    config = zenoh_config(
        ZenohConfig(mode="client", connect=[endpoint], user=user, password_file=password_file)
    )
    config.insert_json5("connect/timeout_ms", "3000")
    return zenoh.open(config)


def owners(args: argparse.Namespace) -> int:
    served: Counter[str] = Counter()
    seen: dict[str, list[str]] = {"prompts": [], "similarity": [], "tokens": []}
    sim = session(args.connect, "sim", args.credentials)
    memory = session(args.connect, "memory", args.credentials)
    coordinator = session(args.connect, "coordinator", args.credentials)

    def serve(s: zenoh.Session, suffix: str) -> None:
        def handle(query: zenoh.Query) -> None:
            served[suffix] += 1
            query.reply(key(suffix), b"done")

        s.declare_queryable(key(suffix), handle)

    serve(sim, "nav/goto")
    for suffix in ("memory/clear", "memory/save", "memory/load", "memory/query"):
        serve(memory, suffix)
    serve(coordinator, "search/cancel")
    coordinator.declare_subscriber(
        key("task/prompt"), lambda s: seen["prompts"].append(s.payload.to_string())
    )
    coordinator.declare_subscriber(
        key("scorer/similarity"), lambda s: seen["similarity"].append(s.payload.to_string())
    )
    coordinator.liveliness().declare_subscriber(
        key("alive/**"), lambda s: seen["tokens"].append(str(s.key_expr)), history=True
    )
    token = memory.liveliness().declare_token(key("alive/memory/real"))

    def current_tokens() -> list[str]:
        """The tokens alive now, asked of the router (a late subscriber's history can miss one)."""
        replies = coordinator.liveliness().get(key("alive/**"), timeout=3.0)
        return [str(r.ok.key_expr) for r in replies if r.ok is not None]

    # The owners' own token must have gone round the router. One declared in the first moments of a
    # session is sometimes lost on the way (seen about one run in three here), so it is declared again
    # every 2 s until the coordinator's session sees it.
    deadline = time.monotonic() + 30.0
    redeclare_at = time.monotonic() + 2.0
    while key("alive/memory/real") not in seen["tokens"] + current_tokens() and time.monotonic() < deadline:
        if time.monotonic() > redeclare_at:
            token.undeclare()
            token = memory.liveliness().declare_token(key("alive/memory/real"))
            redeclare_at = time.monotonic() + 2.0
        time.sleep(0.05)
    print("ready", flush=True)
    while not args.until.exists():
        time.sleep(0.1)
    # the coordinator's own call to nav/goto and the memory's query repliers, seen from the owners' side
    served_before = served["nav/goto"]
    own_nav = [r.ok is not None for r in coordinator.get(key("nav/goto"), timeout=3.0)]
    repliers = [r.ok.payload.to_string() for r in coordinator.get(key("memory/query"), timeout=3.0) if r.ok]
    report = {
        "served": dict(served),
        "own_nav_call_served": served["nav/goto"] - served_before == 1 and own_nav == [True],
        "memory_query_replies": repliers,
        **seen,
        "tokens": sorted(set(seen["tokens"]) | set(current_tokens())),
    }
    args.report.write_text(json.dumps(report))
    for s in (sim, memory, coordinator):
        s.close()
    return 0


def attempt(args: argparse.Namespace) -> int:
    try:
        s = session(args.connect, args.user, args.credentials)
    except zenoh.ZError as exc:
        print(json.dumps({"connected": False, "error": str(exc)[:200]}))
        return 0
    s.liveliness().declare_token(key("alive/memory/forged"))
    s.liveliness().declare_token(key("alive/detector/forged"))
    s.declare_queryable(key("memory/query"), lambda q: q.reply(key("memory/query"), b"forged"))
    s.put(key("task/prompt"), f"forged by {args.user}")
    s.put(key("scorer/similarity"), f"from {args.user}")  # the scorer's own output
    time.sleep(1.0)
    calls = {
        call: sum(r.ok is not None for r in s.get(key(call), payload=b"x", timeout=3.0)) for call in CALLS
    }
    print(json.dumps({"connected": True, "answered": calls}), flush=True)
    time.sleep(float(args.linger_s))  # keep the forged token and queryable declared while the owners look
    s.close()
    return 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=["owners", "attempt"])
    parser.add_argument("--connect", required=True)
    parser.add_argument("--credentials", type=Path)
    parser.add_argument("--user")
    parser.add_argument("--report", type=Path)
    parser.add_argument("--until", type=Path)
    parser.add_argument("--linger-s", default="0")
    args = parser.parse_args()
    return owners(args) if args.role == "owners" else attempt(args)


if __name__ == "__main__":
    sys.exit(main())
