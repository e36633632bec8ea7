"""A running stack seen by a real Prometheus, as docker-compose.yml runs it, but as local processes.

`sage up` starts the router and the five services with fixed metrics ports (SAGE_<NAME>__METRICS_PORT),
a second detector replica joins, and a search runs so that every component has something to do.
Debian's Prometheus scrapes them all with deploy/prometheus/prometheus.yml (its DNS discovery swapped
for loopback targets). The module checks that every target is up, that every metric a dashboard names
is exported by some service and every exported one is on a dashboard (or deliberately not), that every
dashboard query runs, and that the two detector replicas share
the frames: each handles its own share, none handles a frame twice, and both appear in the metrics.
"""

from __future__ import annotations

import functools
import os
import signal
import subprocess
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import pytest
import zenoh
from deploy_support import (
    EXPORTED_ON_ONE_PATH,
    PYTHON,
    REPO,
    STACK_SERVICES,
    Processes,
    PrometheusServer,
    cross_check,
    dashboard_queries,
    exported_families,
    http_get,
    service_env,
    wait_until,
)

from sage.common.config import ZenohConfig
from sage.common.errors import RpcError, SageError
from sage.common.schemas import Empty, NodeArray, ServiceHealth
from sage.common.transport import PresenceTracker, Transport, free_tcp_port, open_session

pytestmark = [pytest.mark.slow, pytest.mark.timeout(1200)]

SEARCH_PROMPT = "bed"
SEARCH_TIME_LIMIT_S = 45.0
STARTUP_TIMEOUT_S = 300.0


@dataclass
class Stack:
    router: str
    metrics_ports: dict[str, list[int]]
    transport: Transport
    presence: PresenceTracker
    log_dir: Path
    processes: Processes
    detector_frames: list[int] = field(default_factory=list)
    detectors: list[str] = field(default_factory=list)
    """The two detector replicas, as they were once they saw each other (a stalled one's token goes)."""
    search: subprocess.CompletedProcess[str] | None = None

    def logs(self, lines: int = 25) -> str:
        tails = [self.processes.logs(lines)]
        for log in sorted(self.log_dir.glob("*.log")):
            text = log.read_text(errors="replace").splitlines()[-lines:]
            tails.append("\n".join(f"  {log.stem}| {line}" for line in text))
        return "\n".join(tails)

    def instances(self, service: str) -> list[str]:
        return sorted(p.instance for p in self.presence.alive() if p.service == service)

    def health(self, service: str, instance: str) -> ServiceHealth:
        return self.transport.call(f"health/{service}/{instance}", Empty(), ServiceHealth, 10.0)


@pytest.fixture(scope="module")
def stack(module_processes: Processes, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    ports = {name: [free_tcp_port()] for name in STACK_SERVICES}
    ports["detector"].append(free_tcp_port())
    log_dir = tmp_path_factory.mktemp("stack-logs")
    env = dict(os.environ)
    for name in ("router", *STACK_SERVICES):
        env[f"SAGE_{name.upper()}__METRICS_HOST"] = "127.0.0.1"
    for name in STACK_SERVICES:
        env[f"SAGE_{name.upper()}__METRICS_PORT"] = str(ports[name][0])
    module_processes.start(
        "sage-up",
        [
            PYTHON,
            "-m",
            "sage",
            "up",
            *STACK_SERVICES,
            "--router",
            router,
            "--log-dir",
            str(log_dir),
            "--run-dir",
            str(log_dir.parent / "run"),
        ],  # snapshots and secrets outside the repository
        env,
        stop_signal=signal.SIGINT,  # `sage up` stops its services on Ctrl-C
    )
    session = wait_until(
        lambda: joined(router, module_processes), 120, f"the router on {router}", module_processes.logs
    )
    module_processes.start(  # a second replica, as `docker compose up --scale detector=2` would add
        "detector-2",
        [PYTHON, "-m", "sage", "run", "detector"],
        service_env("detector", router, ports["detector"][1]),
    )
    transport = Transport(session, "robot0")
    presence = transport.presence()
    stack = Stack(router, ports, transport, presence, log_dir, module_processes)
    try:

        def all_up() -> bool:
            if module_processes.exited():
                pytest.fail(f"a process of the stack exited:\n{stack.logs()}")
            return all(stack.instances(s) for s in STACK_SERVICES) and len(stack.instances("detector")) == 2

        wait_until(all_up, STARTUP_TIMEOUT_S, "every service and two detectors to be alive", stack.logs)
        yield stack
    finally:
        presence.close()
        transport.close()
        session.close()


def joined(router: str, processes: Processes) -> zenoh.Session | None:
    """A client session of the stack's router, or None while nothing listens there yet."""
    if processes.exited():
        pytest.fail(f"a process of the stack exited:\n{processes.logs()}")
    try:
        return open_session(ZenohConfig(mode="client", connect=[router]))
    except SageError:
        return None


def replica_shares(stack: Stack) -> dict[str, str]:
    shares = {}
    for instance in stack.instances("detector"):
        try:
            shares[instance] = str(stack.health("detector", instance).detail["replica"])
        except RpcError:
            shares[instance] = "no reply"
    return shares


@pytest.fixture(scope="module")
def searched(stack: Stack) -> Stack:
    """The stack after `sage search`, with the frame numbers of every detection message published meanwhile."""
    wait_until(
        lambda: sorted(replica_shares(stack).values()) == ["0/2", "1/2"],
        60,
        "both detector replicas to see each other",
        lambda: str(replica_shares(stack)),
    )
    stack.detectors = sorted(replica_shares(stack))
    lock = threading.Lock()

    def on_nodes(message: NodeArray) -> None:
        with lock:
            stack.detector_frames.append(message.frame_seq)

    stack.transport.subscribe("detector/nodes", NodeArray, on_nodes)
    argv = [PYTHON, "-m", "sage", "search", SEARCH_PROMPT, "--time-limit-s", str(SEARCH_TIME_LIMIT_S)]
    stack.search = subprocess.run(
        [*argv, "--connect", stack.router], capture_output=True, text=True, timeout=600, cwd=REPO, check=False
    )
    assert stack.search.returncode in (0, 1), f"sage search failed:\n{stack.search.stderr}\n{stack.logs()}"
    return stack


@pytest.fixture(scope="module")
def prometheus(
    searched: Stack, start_prometheus: Callable[[Mapping[str, Sequence[int]]], PrometheusServer]
) -> PrometheusServer:
    return start_prometheus(searched.metrics_ports)


def test_prometheus_scrapes_every_service(prometheus: PrometheusServer, searched: Stack) -> None:
    expected = sum(len(ports) for ports in searched.metrics_ports.values())

    def all_up() -> list[dict]:
        targets = prometheus.active_targets()
        return targets if len(targets) == expected and all(t["health"] == "up" for t in targets) else []

    targets = wait_until(all_up, 60, f"{expected} targets up", lambda: str(prometheus.active_targets()))
    assert {t["labels"]["service"] for t in targets} == set(STACK_SERVICES)


def test_every_dashboard_metric_is_exported_and_every_exported_one_shown(searched: Stack) -> None:
    """The dashboards against the pages the services really serve, both ways (deploy_support.cross_check)."""
    exported: set[str] = set()
    for ports in searched.metrics_ports.values():
        for port in ports:
            exported |= exported_families(http_get(f"http://127.0.0.1:{port}/metrics"))
    not_exported, not_shown = cross_check(exported)
    not_exported = {k: v for k, v in not_exported.items() if k not in EXPORTED_ON_ONE_PATH}
    assert not not_exported, f"named in a dashboard but exported by no service: {not_exported}"
    assert not not_shown, f"exported but on no dashboard and not in NOT_ON_DASHBOARDS: {not_shown}"


def test_every_dashboard_query_runs(prometheus: PrometheusServer) -> None:
    rejected = {}
    for panel, expr in dashboard_queries():
        try:
            prometheus.query(expr)
        except (AssertionError, OSError) as exc:  # Prometheus answers 400 (an HTTPError) to a bad query
            rejected[panel] = f"{expr}: {exc}"
    assert not rejected, rejected
    for expr in (
        'rate(sage_loop_iterations_total{service=~".*"}[1m])',
        'histogram_quantile(0.5, sum by (service, stage, le) (rate(sage_stage_latency_seconds_bucket{service=~".*"}[1m])))',
        "sum by (instance) (sage_memory_blocks_used)",
        "sum by (instance) (sage_memory_block_budget)",
        'process_resident_memory_bytes{service=~".*"}',
        "sum by (outcome) (increase(sage_search_outcomes_total[1h]))",
    ):
        wait_until(functools.partial(prometheus.query, expr), 60, f"data for {expr}")


def test_detector_replicas_share_frames(searched: Stack, prometheus: PrometheusServer) -> None:
    instances = searched.detectors
    handled, changing = {}, set()
    for instance in instances:
        health = searched.health("detector", instance)
        entries = [tuple(int(v) for v in e) for e in cast(list[list[int]], health.detail["recent_frames"])]
        # each frame was its owner's under the share it was received at. While one replica's token is
        # withdrawn (its loop stalled for stall_after_s, as on a loaded machine) the other owns every frame,
        # so frames owned under another count than 2 may be handled twice by design (sage.common.replicas)
        wrong = [e for e in entries if e[0] % e[2] != e[1]]
        assert not wrong, f"{instance} handled frames it did not own when they arrived: {wrong}"
        steady = {f for f, _, n in entries if n == 2}
        assert steady, f"{instance} handled no frame while both replicas saw each other: {entries}"
        handled[instance] = steady
        changing |= {f for f, _, n in entries if n != 2}
    first, second = handled.values()
    assert not first & second, f"frames handled twice in steady state: {sorted(first & second)}"
    published = searched.detector_frames
    twice = sorted({f for f in published if published.count(f) > 1} - changing)
    assert published and not twice, f"detections of frames {twice} were published twice in steady state"

    def labelled(expr: str) -> set[str]:
        return {r["metric"]["instance"] for r in prometheus.query(expr)}

    loops = 'sage_loop_iterations_total{service="detector", loop="detect"}'
    received = 'sage_messages_received_total{service="detector", key="sage/robot0/sensors/rgbd"}'
    wait_until(lambda: labelled(loops) == set(instances), 60, "both replicas in the loop metrics")
    wait_until(lambda: labelled(received) == set(instances), 60, "both replicas in the message metrics")


def test_search_ran_through_the_stack(searched: Stack) -> None:
    """`sage search` reached the coordinator and got a result (found or not within its time limit)."""
    assert searched.search is not None
    assert f"{SEARCH_PROMPT!r}:" in searched.search.stdout, searched.search.stdout + searched.search.stderr
