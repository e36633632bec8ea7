"""``sage secrets DIR``: the credentials and router config of a stack with access control.

docker-compose.yml runs it once, in the ``secrets`` container, before the router starts: it writes a
password per identity into the secrets volume (kept when already there), the router's dictionary and
its config with the ACL of :mod:`sage.access_control`, and, for the remote-memory gateway, its config
with the credentials of its link to the router. ``sage up`` writes the same files itself.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from sage.access_control import IDENTITIES, gateway_config, router_config, write_credentials


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("folder", help="where to write (made mode 700; existing passwords are kept)")
    parser.add_argument(
        "--listen",
        nargs="+",
        default=["tcp/0.0.0.0:7447"],
        help="the router's listen endpoints (default: tcp/0.0.0.0:7447)",
    )
    parser.add_argument(
        "--router-sees",
        help="where the router process finds FOLDER/router/, when elsewhere (the compose router mounts "
        "it at /etc/sage/secrets; default: FOLDER/router itself)",
    )
    parser.add_argument(
        "--gateway-template",
        help="also write FOLDER/gateway/zenoh-gateway.json5 from this make-certs.sh output "
        "(deploy/remote-memory/secrets/robot/zenoh-gateway.json5)",
    )
    parser.add_argument("--json", action="store_true", help="print the files written as JSON")


def run(args: argparse.Namespace) -> int:
    credentials = write_credentials(Path(args.folder))
    seen_at = Path(args.router_sees) if args.router_sees else None
    written = {"router_config": str(router_config(args.listen, credentials, seen_at))}
    written["dictionary"] = str(credentials.dictionary)
    written.update({f"password.{i}": str(credentials.password_file(i)) for i in IDENTITIES})
    if args.gateway_template:
        written["gateway_config"] = str(gateway_config(Path(args.gateway_template), credentials))
    if args.json:
        print(json.dumps(written, indent=2))
    else:
        print(f"wrote credentials for {', '.join(IDENTITIES)} and the router's config in {args.folder}/")
    return 0
