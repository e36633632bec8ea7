"""``sage ping``: who is up (liveliness tokens) and how fast their loops run (health queries)."""

from __future__ import annotations

from dataclasses import dataclass

from sage.common.config import ZenohConfig
from sage.common.errors import RpcError
from sage.common.schemas import Empty, ServiceHealth
from sage.common.transport import Transport, open_session


@dataclass(frozen=True)
class PingEntry:
    service: str
    instance: str
    health: ServiceHealth | None
    error: str = ""


def ping(zenoh_cfg: ZenohConfig, robot_id: str, timeout_s: float = 2.0) -> list[PingEntry]:
    """List the live services of ``robot_id`` with their health replies."""
    session = open_session(zenoh_cfg)
    try:
        transport = Transport(session, robot_id)
        prefix = f"sage/{robot_id}/alive/"
        found: list[tuple[str, str]] = []
        for reply in session.liveliness().get(prefix + "**", timeout=timeout_s):
            if reply.ok is not None:
                parts = str(reply.ok.key_expr)[len(prefix) :].split("/")
                if len(parts) == 2:
                    found.append((parts[0], parts[1]))
        entries = []
        for service, instance in sorted(set(found)):
            try:
                health = transport.call(f"health/{service}/{instance}", Empty(), ServiceHealth, timeout_s)
                entries.append(PingEntry(service, instance, health))
            except RpcError as exc:
                entries.append(PingEntry(service, instance, None, str(exc)))
        transport.close()
        return entries
    finally:
        session.close()


def format_table(entries: list[PingEntry]) -> str:
    if not entries:
        return "no live services (is the stack running, and are you connected to its router?)"
    rows = [("SERVICE", "INSTANCE", "STATE", "UPTIME", "METRICS", "LOOP RATES")]
    for e in entries:
        if e.health is None:
            rows.append((e.service, e.instance, "no reply", "", "", e.error))
            continue
        rates = ", ".join(f"{k} {v:.1f} Hz" for k, v in e.health.loop_rates_hz.items()) or "-"
        rows.append(
            (
                e.service,
                e.instance,
                e.health.state,
                f"{e.health.uptime_s:.0f} s",
                f":{e.health.metrics_port}",
                rates,
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows)
