"""``sage check reliability``: a local stack under malformed input, kills, a kill mid-snapshot and a soak.

1. **Fuzz**: every payload of :mod:`.fuzz` to every subscribed key and every queryable. Each service that
   listens on a key must count every payload as rejected; every request must get an error reply.
2. **Kills**: during a search, the scorer, the detector and the memory are killed with SIGKILL in turn.
   Their liveliness must go within the Zenoh lease, ``sage up``'s supervision (:mod:`sage.launcher`)
   must bring each back, and the search must still end with a result.
3. **Kill mid-snapshot**: the memory is killed during a burst of snapshot saves; every snapshot file
   must still verify, and the restarted memory must restore the newest.
4. **Soak**: the rest of the time, with a search running, the resident memory of every service and the
   simulator's step overruns are sampled (first half against second half: a leak or a slowdown grows,
   load does not).

Any process that died without being killed is a crash, any service that stopped answering health a
hang; either, or a payload not counted, a request not answered, a kill not recovered from, a search
without result or a snapshot lost makes the check fail.
"""

from __future__ import annotations

import contextlib
import functools
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import zenoh

from sage.common import codec
from sage.common.config import ZenohConfig
from sage.common.errors import CodecError, ErrorCode, RpcError
from sage.common.scene import save_scene
from sage.common.schemas import (
    Ack,
    Empty,
    ErrorReply,
    MemorySnapshot,
    MemoryStats,
    SearchRequest,
    ServiceHealth,
)
from sage.common.transport import PresenceTracker, Transport, free_tcp_port, open_session
from sage.demo import pick_targets, time_scale_env
from sage.launcher import ProcessGroup, start_stack
from sage.reliability.fuzz import STACK, payloads, targets
from sage.reliability.probes import metric_samples, rss_mb
from sage.scenes.generator import generate_scene
from sage.search_client import SearchClient
from sage.services.memory.snapshot import read_snapshot

KILLED = ("scorer", "detector", "memory")
ROBOT = "robot0"
TIME_SCALE = 2.0


@dataclass
class Kill:
    service: str
    noticed_s: float | None = None
    """Seconds from SIGKILL until its liveliness token was gone."""
    back_s: float | None = None
    """Seconds from SIGKILL until the restarted service was alive again."""


@dataclass
class ReliabilityReport:
    minutes: float
    payloads_sent: int = 0
    payloads_rejected: int = 0
    requests_sent: int = 0
    requests_refused: int = 0
    uncounted: list[str] = field(default_factory=list)
    crashes: list[str] = field(default_factory=list)
    hangs: list[str] = field(default_factory=list)
    kills: list[Kill] = field(default_factory=list)
    searches: list[dict[str, Any]] = field(default_factory=list)
    snapshot_kill: dict[str, Any] = field(default_factory=dict)
    rss_mb: dict[str, dict[str, float]] = field(default_factory=dict)
    sim_overruns_pct: dict[str, float] = field(default_factory=dict)
    events: list[str] = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def failures(self) -> list[str]:
        """What went wrong, one line each; empty when the check passed."""
        out = [f"crash: {c}" for c in self.crashes] + [f"hang: {h}" for h in self.hangs]
        out += [f"rejections not counted: {u}" for u in self.uncounted]
        if self.requests_refused != self.requests_sent:
            out.append(f"{self.requests_sent - self.requests_refused} malformed requests got no error reply")
        out += [f"{k.service} not recovered after SIGKILL" for k in self.kills if k.back_s is None]
        out += [
            f"search {s['during']} ended without a result: {s['outcome']}"
            for s in self.searches
            if not s["ok"]
        ]
        if not self.snapshot_kill.get("intact", False):
            out.append(f"snapshots after a kill mid-save: {self.snapshot_kill}")
        return out

    @property
    def ok(self) -> bool:
        return not self.failures

    def as_json(self) -> dict[str, Any]:
        return {**asdict(self), "ok": self.ok, "failures": self.failures}

    def table(self) -> str:
        rows = [
            ("payloads sent (put / get)", f"{self.payloads_sent} / {self.requests_sent}"),
            ("rejections counted / error replies", f"{self.payloads_rejected} / {self.requests_refused}"),
            ("crashes, hangs", f"{len(self.crashes)}, {len(self.hangs)}"),
        ]
        for k in self.kills:
            noticed = "not noticed" if k.noticed_s is None else f"gone after {k.noticed_s:.2f} s"
            back = "not back" if k.back_s is None else f"back after {k.back_s:.1f} s"
            rows.append((f"kill -9 {k.service}", f"{noticed}, {back}"))
        for s in self.searches:
            rows.append(
                (f"search {s['during']}", f"{s['outcome']} ({s['prompt']!r}, {s['wall_s']:.0f} s wall)")
            )
        snap = self.snapshot_kill
        rows.append(
            (
                "snapshots after kill mid-save",
                f"{snap.get('verified', 0)}/{snap.get('files', 0)} verify, restored {snap.get('restored') or '-'}",
            )
        )
        for name, rss in self.rss_mb.items():
            rows.append((f"RSS {name}", f"{rss['start']:.0f} -> {rss['end']:.0f} MiB ({rss['growth']:+.1f})"))
        if self.sim_overruns_pct:
            o = self.sim_overruns_pct
            rows.append(
                ("sim step overruns", f"{o['first_half']:.1f} % then {o['second_half']:.1f} % of iterations")
            )
        rows.append(("result", "OK" if self.ok else "FAILED: " + "; ".join(self.failures)))
        width = max(len(r[0]) for r in rows)
        return "\n".join(f"{name.ljust(width)}  {value}" for name, value in rows)


class _Supervisor:
    """Runs ``group.supervise`` on a thread; deaths nobody announced with :meth:`expect` are crashes."""

    def __init__(self, group: ProcessGroup, report: ReliabilityReport) -> None:
        self.group = group
        self.report = report
        self.lock = threading.Lock()
        self._expected: set[str] = set()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def kill(self, name: str) -> None:
        with self.lock:
            self._expected.add(name)
            self.group.procs[name].send_signal(signal.SIGKILL)

    def _run(self) -> None:
        while not self._stop.wait(0.2):
            with self.lock:
                for event in self.group.supervise(time.monotonic()):
                    self.report.events.append(event)
                    name = event.split(" ", 1)[0]
                    if " exited " in event:
                        if name in self._expected:
                            self._expected.discard(name)
                        else:
                            self.report.crashes.append(event)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)


def _wait(predicate: Callable[[], bool], timeout_s: float, poll_s: float = 0.02) -> float | None:
    start = time.monotonic()
    while time.monotonic() - start < timeout_s:
        if predicate():
            return time.monotonic() - start
        time.sleep(poll_s)
    return None


def check_reliability(
    minutes: float,
    run_dir: Path,
    search_time_limit_s: float = 60.0,
    print_fn: Callable[[str], None] = print,
    kill: Sequence[str] = KILLED,
) -> ReliabilityReport:
    """Run the whole check in about ``minutes`` (at least the faults and a short soak) in ``run_dir``,
    killing the services ``kill`` in turn during the search (the test suite's bounded form kills one)."""
    began = time.monotonic()
    report = ReliabilityReport(minutes=minutes)
    scene = generate_scene(1)
    save_scene(scene, run_dir / "scene")
    prompt = pick_targets(scene, 1)[0]
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    env = {
        "SAGE_SIM__SCENE_DIR": str(run_dir / "scene"),
        "SAGE_MEMORY__SNAPSHOT__EVERY_KEYFRAMES": "5",
        **time_scale_env(TIME_SCALE),
    }
    group = start_stack(
        STACK, router, log_dir=run_dir / "logs", extra_env=env, snapshot_dir=run_dir / "memory"
    )
    supervisor = _Supervisor(group, report)
    session = open_session(ZenohConfig(mode="client", connect=[router]))
    transport = Transport(session, ROBOT)
    tracker = transport.presence()
    try:
        if _wait(lambda: all(tracker.is_alive(s) for s in STACK), 240.0, 0.25) is None:
            missing = [s for s in STACK if not tracker.is_alive(s)]
            report.hangs.append(f"never came up: {', '.join(missing)}")
            return report
        instances = {p.service: p.instance for p in tracker.alive()}
        ports = {s: _health(transport, s, instances[s]).metrics_port for s in STACK}
        print_fn(f"stack up after {time.monotonic() - began:.0f} s; fuzzing every key and queryable")
        _fuzz(session, ports, instances, report)
        _check_health(transport, tracker, report)
        print_fn(
            f"fuzz: {report.payloads_sent + report.requests_sent} payloads; searching {prompt!r} with kills"
        )
        client = SearchClient(transport, timeout_s=10.0)
        _search_with_kills(client, tracker, supervisor, prompt, search_time_limit_s, kill, report)
        print_fn("killing the memory during snapshot saves")
        _kill_mid_snapshot(transport, tracker, supervisor, run_dir / "memory", report)
        soak_s = max(15.0, minutes * 60.0 - (time.monotonic() - began))
        print_fn(f"soak for {soak_s:.0f} s")
        _soak(client, group, supervisor, ports["sim"], prompt, soak_s, report)
        _check_health(transport, tracker, report)
    finally:
        supervisor.stop()
        tracker.close()
        transport.close()
        session.close()
        group.stop()
        report.wall_s = time.monotonic() - began
    return report


def _fuzz(
    session: zenoh.Session, ports: dict[str, int], instances: dict[str, str], report: ReliabilityReport
) -> None:
    names = ("sage_messages_rejected_total",)
    before = {s: metric_samples(p, names) for s, p in ports.items()}
    sent_per_key: dict[str, int] = {}
    for target in targets(ROBOT, instances):
        for payload in payloads(target.schema):
            if target.kind == "put":
                session.put(target.key, payload, congestion_control=zenoh.CongestionControl.BLOCK)
                report.payloads_sent += 1
                sent_per_key[target.key] = sent_per_key.get(target.key, 0) + 1
                continue
            report.requests_sent += 1
            for reply in session.get(target.key, payload=payload, timeout=10.0):
                if reply.err is not None and _is_error_reply(reply.err.payload.to_bytes()):
                    report.requests_refused += 1
                    break
    time.sleep(2.0)  # subscribers count what is still in flight
    after = {s: metric_samples(p, names) for s, p in ports.items()}
    for service in STACK:
        for (name, key), value in after[service].items():
            delta = value - before[service].get((name, key), 0.0)
            report.payloads_rejected += int(delta)
            if key in sent_per_key and 0 < delta < sent_per_key[key]:
                report.uncounted.append(f"{service} counted {delta:.0f} of {sent_per_key[key]} on {key}")


def _is_error_reply(raw: bytes) -> bool:
    try:
        codec.decode(raw, ErrorReply)
    except CodecError:
        return False
    return True


def _health(transport: Transport, service: str, instance: str) -> ServiceHealth:
    return transport.call(f"health/{service}/{instance}", Empty(), ServiceHealth, 10.0)


def _check_health(transport: Transport, tracker: PresenceTracker, report: ReliabilityReport) -> None:
    """Every service is alive and every live instance answers health."""
    alive = tracker.alive()
    for service in STACK:
        instances = [p.instance for p in alive if p.service == service]
        if not instances:
            report.hangs.append(f"{service}: no live instance")
        for instance in instances:
            try:
                _health(transport, service, instance)
            except RpcError as exc:
                report.hangs.append(f"{service}/{instance}: {exc.message}")


def _run_search(
    client: SearchClient,
    prompt: str,
    time_limit_s: float,
    during: str,
    report: ReliabilityReport,
    cancelled_by_us: bool = False,
) -> threading.Thread:
    """Run a search on a thread; it is ok when it ends with a result (``canceled`` too when we cancel it)."""
    ended = ("found", "not_found", "timeout", *(("canceled",) if cancelled_by_us else ()))

    def search() -> None:
        started = time.monotonic()
        try:
            result = client.run(
                SearchRequest(prompt=prompt, time_limit_s=time_limit_s), start_timeout_s=120.0
            )
            outcome: str = result.outcome
            ok = outcome in ended
        except (RpcError, RuntimeError) as exc:
            outcome, ok = f"error: {exc}", False
        report.searches.append(
            {
                "during": during,
                "prompt": prompt,
                "outcome": outcome,
                "ok": ok,
                "wall_s": time.monotonic() - started,
            }
        )

    thread = threading.Thread(target=search, daemon=True)
    thread.start()
    return thread


def _search_with_kills(
    client: SearchClient,
    tracker: PresenceTracker,
    supervisor: _Supervisor,
    prompt: str,
    time_limit_s: float,
    services: Sequence[str],
    report: ReliabilityReport,
) -> None:
    search = _run_search(client, prompt, time_limit_s, "after fuzz, with kills", report)
    time.sleep(5.0)
    for service in services:
        kill = Kill(service)
        killed_at = time.monotonic()
        supervisor.kill(service)
        kill.noticed_s = _wait(functools.partial(_gone, tracker, service), 15.0)
        back = _wait(functools.partial(tracker.is_alive, service), 120.0, 0.1)
        kill.back_s = None if back is None else time.monotonic() - killed_at
        report.kills.append(kill)
    search.join(time_limit_s / TIME_SCALE * 4 + 180.0)


def _gone(tracker: PresenceTracker, service: str) -> bool:
    return not tracker.is_alive(service)


def _kill_mid_snapshot(
    transport: Transport,
    tracker: PresenceTracker,
    supervisor: _Supervisor,
    folder: Path,
    report: ReliabilityReport,
) -> None:
    stop = threading.Event()

    def save_burst() -> None:
        index = 0
        while not stop.is_set():
            try:
                transport.call("memory/save", MemorySnapshot(name=f"reliability-{index}"), Ack, 5.0)
                index += 1
            except RpcError as exc:
                if exc.code != ErrorCode.BUSY:  # an automatic snapshot is being written: try again
                    return

    burst = threading.Thread(target=save_burst, daemon=True)
    burst.start()
    time.sleep(1.0)
    killed_at = time.monotonic()
    supervisor.kill("memory")
    kill = Kill("memory (mid-save)", _wait(lambda: not tracker.is_alive("memory"), 15.0))
    stop.set()
    burst.join(10)
    back = _wait(lambda: tracker.is_alive("memory"), 120.0, 0.1)
    kill.back_s = None if back is None else time.monotonic() - killed_at
    report.kills.append(kill)
    files = sorted(folder.glob("*.sagemem"))
    verified = 0
    for path in files:
        try:
            read_snapshot(path)
            verified += 1
        except ValueError:
            pass
    restored = ""
    if back is not None:
        restored = transport.call("memory/stats", Empty(), MemoryStats, 10.0).last_snapshot
    leftovers = [p.name for p in folder.iterdir() if ".tmp-" in p.name]
    report.snapshot_kill = {
        "files": len(files),
        "verified": verified,
        "restored": Path(restored).name if restored else "",
        "leftover_temp_files": leftovers,
        "intact": bool(files) and verified == len(files) and bool(restored) and not leftovers,
    }


def _soak(
    client: SearchClient,
    group: ProcessGroup,
    supervisor: _Supervisor,
    sim_port: int,
    prompt: str,
    soak_s: float,
    report: ReliabilityReport,
) -> None:
    search = _run_search(client, prompt, soak_s * TIME_SCALE, "during the soak", report, cancelled_by_us=True)
    names = ("sage_loop_iterations_total", "sage_loop_overruns_total")
    marks = [metric_samples(sim_port, names)]
    rss: dict[str, list[float]] = {s: [] for s in STACK}
    start = time.monotonic()
    halfway_marked = False
    while time.monotonic() - start < soak_s:
        with supervisor.lock:
            pids = {s: group.procs[s].pid for s in STACK}
        for service, pid in pids.items():
            rss[service].append(rss_mb(pid))
        if not halfway_marked and time.monotonic() - start >= soak_s / 2:
            marks.append(metric_samples(sim_port, names))
            halfway_marked = True
        time.sleep(2.0)
    marks.append(metric_samples(sim_port, names))
    for service, values in rss.items():
        seen = [v for v in values if v > 0]
        if seen:
            report.rss_mb[service] = {"start": seen[0], "end": seen[-1], "growth": seen[-1] - seen[0]}
    if len(marks) == 3:
        report.sim_overruns_pct = {
            "first_half": _overrun_pct(marks[0], marks[1]),
            "second_half": _overrun_pct(marks[1], marks[2]),
        }
    with contextlib.suppress(RpcError):  # it may have ended already
        client.cancel()
    search.join(60.0)


def _overrun_pct(a: dict[tuple[str, str], float], b: dict[tuple[str, str], float]) -> float:
    key_i, key_o = ("sage_loop_iterations_total", "step"), ("sage_loop_overruns_total", "step")
    iterations = b.get(key_i, 0.0) - a.get(key_i, 0.0)
    return 100.0 * (b.get(key_o, 0.0) - a.get(key_o, 0.0)) / max(iterations, 1.0)
