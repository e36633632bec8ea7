"""Helpers of the deployment tests: tools, processes, bounded waits, metrics, Prometheus, namespaces.

The fixtures in conftest.py wrap these so that every process, namespace and temporary file a test makes
is removed even when the test fails; every wait here has a deadline. A missing tool skips the test with
a reason that says how to install it (scripts/install-test-tools.sh installs all of them).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import urllib.parse
import urllib.request
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml
from prometheus_client.parser import text_string_to_metric_families

from sage.common.transport import free_tcp_port

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
PYTHON = sys.executable
INSTALL_HINT = "run scripts/install-test-tools.sh"
STACK_SERVICES = ("sim", "scorer", "detector", "memory", "coordinator")


def require_tool(name: str) -> str:
    """The tool's path, or a skip that names it."""
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed ({INSTALL_HINT})")
    return path


def wait_until(
    predicate: Callable[[], Any], timeout_s: float, what: str, detail: Callable[[], str] = lambda: ""
) -> Any:
    """Poll ``predicate`` until it returns something truthy; fail with ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout_s:.0f} s waiting for {what}\n{detail()}")
        time.sleep(0.5)


# -- processes ---------------------------------------------------------------------------------------


@dataclass
class Proc:
    name: str
    popen: subprocess.Popen[bytes]
    log: Path
    stop_signal: int

    def tail(self, lines: int = 30) -> str:
        text = self.log.read_text(errors="replace").splitlines() if self.log.exists() else []
        return "\n".join(f"  {self.name}| {line}" for line in text[-lines:])


@dataclass
class Processes:
    """Processes started by a test; each leads its own process group, killed whole at the end.

    ``stop_signal`` is what asks a process to stop cleanly: SIGTERM for ``sage run``, SIGINT for
    ``sage up`` (which stops its children on Ctrl-C). Whatever is still running after the grace period,
    children included, gets SIGKILL through the process group.
    """

    log_dir: Path
    procs: list[Proc] = field(default_factory=list)

    def start(
        self,
        name: str,
        argv: Sequence[str],
        env: Mapping[str, str] | None = None,
        stop_signal: int = signal.SIGTERM,
        netns: str | None = None,
    ) -> Proc:
        """Start ``argv`` (inside network namespace ``netns`` when given), output to ``log_dir/name.log``."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        log = self.log_dir / f"{name}.log"
        command = [*(["ip", "netns", "exec", netns] if netns else []), *argv]
        with log.open("wb") as out:
            popen = subprocess.Popen(
                command,
                env=dict(env if env is not None else os.environ),
                stdout=out,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                cwd=REPO,
                start_new_session=True,
            )
        proc = Proc(name, popen, log, stop_signal)
        self.procs.append(proc)
        return proc

    def exited(self) -> list[Proc]:
        return [p for p in self.procs if p.popen.poll() is not None]

    def logs(self, lines: int = 30) -> str:
        return "\n".join(p.tail(lines) for p in self.procs)

    def stop(self, proc: Proc, grace_s: float = 15.0) -> None:
        if proc.popen.poll() is None:
            os.killpg(proc.popen.pid, proc.stop_signal)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.popen.wait(grace_s)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.popen.pid, signal.SIGKILL)
        proc.popen.wait(10)

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            self.stop(proc)


def service_env(
    name: str, router: str, metrics_port: int = 0, extra: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Environment of one service pointed at ``router``, serving metrics on loopback only."""
    prefix = f"SAGE_{name.upper()}__"
    env = dict(os.environ)
    env.update(
        {
            prefix + "ZENOH__MODE": "client",
            prefix + "ZENOH__CONNECT": json.dumps([router]),
            prefix + "METRICS_PORT": str(metrics_port),
            prefix + "METRICS_HOST": "127.0.0.1",
        }
    )
    env.update(extra or {})
    return env


# -- metrics -----------------------------------------------------------------------------------------


def http_get(url: str, timeout_s: float = 5.0) -> str:
    with urllib.request.urlopen(url, timeout=timeout_s) as reply:
        return str(reply.read().decode())


def exported_names(metrics_text: str) -> set[str]:
    """Every name a metrics page declares (families, even those with no sample yet) or samples."""
    names: set[str] = set()
    for family in text_string_to_metric_families(metrics_text):
        names.add(family.name)
        if family.type == "counter":
            names.add(family.name + "_total")
        names.update(sample.name for sample in family.samples)
    return names


@dataclass
class PrometheusServer:
    url: str

    def api(self, path: str, **params: str) -> Any:
        query = urllib.parse.urlencode(params)
        reply = json.loads(http_get(f"{self.url}/api/v1/{path}" + (f"?{query}" if query else "")))
        if reply.get("status") != "success":
            raise AssertionError(f"Prometheus {path} {params}: {reply}")
        return reply["data"]

    def query(self, expr: str) -> list[dict[str, Any]]:
        return list(self.api("query", query=expr)["result"])

    def active_targets(self) -> list[dict[str, Any]]:
        return list(self.api("targets")["activeTargets"])


def local_prometheus_config(targets: Mapping[str, Sequence[int]], interval_s: float = 1.0) -> dict[str, Any]:
    """deploy/prometheus/prometheus.yml with its DNS discovery swapped for loopback targets.

    The job keeps its honor_labels and relabelling; the `service` label the DNS name would give comes
    from the static target's labels instead.
    """
    config = yaml.safe_load((DEPLOY / "prometheus" / "prometheus.yml").read_text())
    config["global"]["scrape_interval"] = f"{interval_s:g}s"
    config["global"]["scrape_timeout"] = f"{interval_s:g}s"
    (job,) = [j for j in config["scrape_configs"] if j["job_name"] == "sage"]
    del job["dns_sd_configs"]
    job["relabel_configs"] = [r for r in job["relabel_configs"] if r["source_labels"] != ["__meta_dns_name"]]
    job["static_configs"] = [
        {"targets": [f"127.0.0.1:{port}" for port in ports], "labels": {"service": name}}
        for name, ports in targets.items()
    ]
    config["scrape_configs"] = [job]
    return config


def start_prometheus_server(
    workdir: Path, targets: Mapping[str, Sequence[int]], group: Processes
) -> PrometheusServer:
    """Debian's Prometheus on loopback, scraping ``{service: [ports]}`` every second, ready to query."""
    binary = require_tool("prometheus")
    config_file = workdir / "prometheus.yml"
    config_file.write_text(yaml.safe_dump(local_prometheus_config(targets)))
    port = free_tcp_port()
    group.start(
        "prometheus",
        [
            binary,
            f"--config.file={config_file}",
            f"--storage.tsdb.path={workdir / 'data'}",
            f"--web.listen-address=127.0.0.1:{port}",
            "--log.level=warn",
        ],
    )
    server = PrometheusServer(f"http://127.0.0.1:{port}")

    def ready() -> bool:
        if group.exited():
            pytest.fail(f"Prometheus exited:\n{group.logs()}")
        try:
            http_get(server.url + "/-/ready", 2.0)
        except OSError:
            return False
        return True

    wait_until(ready, 60, "Prometheus to be ready", group.logs)
    return server


# -- network namespaces -----------------------------------------------------------------------------


def run(argv: Sequence[str], timeout_s: float = 30.0, check: bool = True) -> subprocess.CompletedProcess[str]:
    result = subprocess.run(list(argv), capture_output=True, text=True, timeout=timeout_s)
    if check and result.returncode != 0:
        raise AssertionError(f"{' '.join(argv)} exited {result.returncode}: {result.stderr.strip()}")
    return result


@dataclass(frozen=True)
class Host:
    """One side of the veth pair: a network namespace, its interface and its address."""

    netns: str
    device: str
    address: str

    def exec(
        self, argv: Sequence[str], timeout_s: float = 60.0, check: bool = True
    ) -> subprocess.CompletedProcess[str]:
        return run(["ip", "netns", "exec", self.netns, *argv], timeout_s, check)

    def rx_bytes(self) -> int:
        (link,) = json.loads(
            run(["ip", "-n", self.netns, "-j", "-s", "link", "show", "dev", self.device]).stdout
        )
        return int(link["stats64"]["rx"]["bytes"])


# Addresses from 198.18.0.0/15, the range RFC 2544 reserves for benchmarking network devices: never
# routed on the internet or a LAN, and here only ever configured inside this test's own namespaces.
ROBOT_ADDRESS = "198.18.0.1"
MEMORY_HOST_ADDRESS = "198.18.0.2"


@contextlib.contextmanager
def two_namespaces(tag: str) -> Iterator[tuple[Host, Host]]:
    """Two network namespaces, "robot" and "memory host", joined only by a veth pair.

    Each has its own loopback (so its ports collide with nothing on this machine) and one address on the
    link. On exit, whatever still runs inside them is killed and they are deleted (the veth pair with them).
    """
    require_tool("ip")
    if os.geteuid() != 0:
        pytest.skip("network namespaces need root (ip netns add)")
    robot = Host(f"{tag}-robot", f"{tag}r", ROBOT_ADDRESS)
    memory = Host(f"{tag}-mem", f"{tag}m", MEMORY_HOST_ADDRESS)
    made: list[str] = []
    try:
        for host in (robot, memory):
            created = run(["ip", "netns", "add", host.netns], check=False)
            if created.returncode != 0:
                pytest.skip(f"cannot create a network namespace here: {created.stderr.strip()}")
            made.append(host.netns)
        run(["ip", "link", "add", robot.device, "type", "veth", "peer", "name", memory.device])
        for host in (robot, memory):
            run(["ip", "link", "set", host.device, "netns", host.netns])
            run(["ip", "-n", host.netns, "addr", "add", f"{host.address}/30", "dev", host.device])
            run(["ip", "-n", host.netns, "link", "set", host.device, "up"])
            run(["ip", "-n", host.netns, "link", "set", "lo", "up"])
        yield robot, memory
    finally:
        for netns in made:
            for pid in run(["ip", "netns", "pids", netns], check=False).stdout.split():
                with contextlib.suppress(ProcessLookupError):
                    os.kill(int(pid), signal.SIGKILL)
            run(["ip", "netns", "del", netns], check=False)


# -- dashboards ----------------------------------------------------------------------------------------

GRAFANA = DEPLOY / "grafana" / "provisioning"
PROMQL_WORDS = {"by", "without", "on", "ignoring", "group_left", "group_right", "bool", "and", "or", "unless"}
PROMQL_WORDS |= {"offset", "inf", "nan"}
GRAFANA_VARIABLES = {"$service": ".*"}


def promql_metric_names(expr: str) -> set[str]:
    """The metric names an expression reads: identifiers that are not functions, keywords or labels."""
    text = re.sub(r'"(?:[^"\\]|\\.)*"', '""', expr)
    text = re.sub(r"\{[^}]*\}", " ", text)
    text = re.sub(r"\[[^\]]*\]", " ", text)
    text = re.sub(r"\b(?:by|without|on|ignoring|group_left|group_right)\s*\([^)]*\)", " ", text)
    names = set()
    for match in re.finditer(r"(?<![\w.])[A-Za-z_:][A-Za-z0-9_:]*", text):
        word = match.group()
        if word.lower() in PROMQL_WORDS or text[match.end() :].lstrip().startswith("("):
            continue
        names.add(word)
    return names


def dashboard_files() -> list[Path]:
    return sorted((GRAFANA / "dashboards").glob("*.json"))


def dashboard_queries() -> list[tuple[str, str]]:
    """``(panel title, expression)`` of every query of every dashboard, Grafana variables filled in."""
    queries = []
    for path in dashboard_files():
        for panel in json.loads(path.read_text())["panels"]:
            for target in panel.get("targets", []):
                expr = target["expr"]
                for variable, value in GRAFANA_VARIABLES.items():
                    expr = expr.replace(variable, value)
                queries.append((f"{path.name}: {panel['title']}", expr))
    return queries


# -- metrics against dashboards ----------------------------------------------------------------------

EXTERNAL_EXPORTERS = {"DCGM_": "dcgm-exporter (profile gpu): the GPU's own figures"}
"""Name prefixes of metrics a dashboard shows that no SAGE service exports, and who exports them."""

NOT_ON_DASHBOARDS = {
    "process_virtual_memory_bytes": "address space, not memory used: resident memory is on the dashboard",
    "process_start_time_seconds": "a restart shows as a new instance label on every panel",
    "process_open_fds": "for chasing a descriptor leak with PromQL, not for operating the stack",
    "process_max_fds": "a limit of the container, not of SAGE",
}
"""Metric families the services export on purpose without a panel, each with the reason."""

EXPORTED_ON_ONE_PATH = {
    "sage_memory_frame_bytes": "set only by a memory that takes compressed frames (SAGE_MEMORY__INPUT="
    "compressed, the remote memory): test_remote_memory.py checks it there",
}
"""Families a dashboard shows that a plain local stack does not export, and where they are checked."""

_SAMPLE_SUFFIXES = ("_total", "_bucket", "_count", "_sum", "_created")


def metric_family(name: str, families: set[str]) -> str:
    """The family a sample or dashboard name belongs to (``x_bucket`` -> ``x``) among ``families``."""
    for suffix in _SAMPLE_SUFFIXES:
        if name.endswith(suffix) and name.removesuffix(suffix) in families:
            return name.removesuffix(suffix)
    return name


def exported_families(metrics_text: str) -> set[str]:
    """The metric families a metrics page declares (counters without their ``_total``).

    The text format has no place for a counter's or histogram's ``x_created`` sample, so the parser
    reads it as a family of its own: it is part of ``x``.
    """
    names = {family.name for family in text_string_to_metric_families(metrics_text)}
    return {n for n in names if not (n.endswith("_created") and n.removesuffix("_created") in names)}


def dashboard_families(families: set[str]) -> dict[str, str]:
    """``{family: panel}`` for every metric the dashboards read, named as in ``families`` where it is one."""
    return {
        metric_family(name, families): panel
        for panel, expr in dashboard_queries()
        for name in promql_metric_names(expr)
    }


def external(name: str) -> bool:
    return name.startswith(tuple(EXTERNAL_EXPORTERS))


def cross_check(exported: set[str]) -> tuple[dict[str, str], set[str]]:
    """Dashboard metrics nobody exports (``{name: panel}``), and exported families with no panel that
    are not in :data:`NOT_ON_DASHBOARDS`."""
    shown = dashboard_families(exported)
    not_exported = {
        name: panel for name, panel in shown.items() if name not in exported and not external(name)
    }
    not_shown = exported - set(shown) - set(NOT_ON_DASHBOARDS)
    return not_exported, not_shown
