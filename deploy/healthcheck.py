#!/usr/bin/env python3
"""Container health check: is this container's SAGE service alive on Zenoh and active?

``sage-healthcheck SERVICE`` (installed so in the image; docker-compose.yml runs it) joins the Zenoh
network the way the service itself does: it reads the same ``SAGE_<SERVICE>__ZENOH__*`` and
``SAGE_<SERVICE>__ROBOT_ID`` environment (so it follows a router by name, a TLS config file and its
credentials alike), then asks what ``sage ping`` asks: the liveliness tokens and the health query. It
exits 0 when an instance of SERVICE that belongs to this container answers in state ``active``, and 1
otherwise, printing why. An instance belongs to this container when it is the configured
``SAGE_<SERVICE>__INSTANCE`` or, by default, when its name starts with this host's name (the default
instance name is ``<hostname>-<pid>``, and a container's hostname is its own), so replicas made with
``--scale`` check themselves and not each other.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
from collections.abc import Mapping, Sequence

from sage.common.config import ConfigError, ServiceSettings, ZenohConfig, env_prefix, load_config
from sage.common.errors import SageError
from sage.ping import PingEntry, ping


def probe_settings(service: str, environ: Mapping[str, str]) -> tuple[ZenohConfig, str, str | None]:
    """``(zenoh config, robot id, configured instance or None)`` of ``service`` from its environment.

    Only the zenoh, robot_id and instance variables are read: the service's other fields belong to its
    own config model, which the probe does not load (that would import the service's backends). The
    probe joins as a client that listens on nothing, even where the service itself is a router.
    """
    prefix = env_prefix(service)
    wanted = (prefix + "ZENOH__", prefix + "ROBOT_ID", prefix + "INSTANCE")
    settings = load_config(
        ServiceSettings, service, environ={k: v for k, v in environ.items() if k.startswith(wanted)}
    )
    zenoh = settings.zenoh.model_copy(
        update={"mode": "client" if settings.zenoh.mode == "router" else settings.zenoh.mode, "listen": []}
    )
    instance = settings.instance if "instance" in settings.model_fields_set else None
    return zenoh, settings.robot_id, instance


def is_ours(entry: PingEntry, instance: str | None, hostname: str) -> bool:
    return entry.instance == instance if instance else entry.instance.startswith(f"{hostname}-")


def check(service: str, environ: Mapping[str, str], hostname: str, timeout_s: float) -> tuple[bool, str]:
    """``(healthy, what was found)`` for ``service`` in this container."""
    zenoh, robot_id, instance = probe_settings(service, environ)
    entries = [e for e in ping(zenoh, robot_id, timeout_s) if e.service == service]
    ours = [e for e in entries if is_ours(e, instance, hostname)]
    if not ours:
        seen = ", ".join(e.instance for e in entries) or "none"
        return (
            False,
            f"no live {service} instance {instance or hostname + '-*'} on robot {robot_id} (live: {seen})",
        )
    for entry in ours:
        if entry.health is not None and entry.health.state == "active":
            rates = ", ".join(f"{k} {v:.1f} Hz" for k, v in entry.health.loop_rates_hz.items()) or "no loops"
            return True, f"{service}/{entry.instance} active ({rates})"
    states = ", ".join(f"{e.instance}: {e.health.state if e.health else e.error}" for e in ours)
    return False, f"{service} is alive but not active ({states})"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="sage-healthcheck", description=__doc__.splitlines()[0])
    parser.add_argument("service", help="the SAGE service this container runs (sim, scorer, ...)")
    parser.add_argument("--timeout-s", type=float, default=3.0, help="wait this long for answers")
    args = parser.parse_args(argv)
    try:
        healthy, detail = check(args.service, os.environ, socket.gethostname(), args.timeout_s)
    except (ConfigError, SageError) as exc:
        healthy, detail = False, str(exc)
    print(detail)
    return 0 if healthy else 1


if __name__ == "__main__":
    sys.exit(main())
