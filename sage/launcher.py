"""``sage up``: a router and a chosen set of services as local processes, supervised and stopped together.

Each service runs as ``python -m sage run NAME`` with its Zenoh session connecting to the router, so
the processes talk exactly as they would across machines. :meth:`ProcessGroup.supervise` restarts a
process that died, after a backoff that doubles on each quick death (1 s up to 30 s) and starts over
once a process has run for a minute, and reports each death and restart; the others keep running (the
services notice the gap through liveliness and go on without it). Ctrl-C (or SIGTERM) stops them all:
SIGTERM first, SIGKILL for any that has not exited after a grace period.

The memory keeps its snapshots in a folder under the run directory unless its config names one (or
``sage up --no-snapshots``), so a restarted memory reloads what it had mapped.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from sage.access_control import Credentials, router_config
from sage.common.config import env_prefix, load_config
from sage.services.coordinator.config import CoordinatorServiceConfig
from sage.shared_quantities import check_shared_quantities

log = logging.getLogger(__name__)

DEFAULT_ROUTER = "tcp/127.0.0.1:7447"


@dataclass(frozen=True)
class RestartPolicy:
    """How :meth:`ProcessGroup.supervise` restarts a process that died."""

    first_backoff_s: float = 1.0
    max_backoff_s: float = 30.0
    stable_after_s: float = 60.0
    """A process that ran this long before dying is restarted after ``first_backoff_s`` again."""


@dataclass
class _Launch:
    args: list[str]
    env: dict[str, str]
    log_dir: Path | None


@dataclass
class ProcessGroup:
    """Processes started together, restarted one by one when they die, stopped together."""

    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    restarts: dict[str, int] = field(default_factory=dict)
    _launches: dict[str, _Launch] = field(default_factory=dict)
    _started_s: dict[str, float] = field(default_factory=dict)
    _backoff_s: dict[str, float] = field(default_factory=dict)
    _restart_at: dict[str, float] = field(default_factory=dict)

    def start(self, name: str, args: Sequence[str], env: dict[str, str], log_dir: Path | None) -> None:
        self._launches[name] = _Launch(list(args), env, log_dir)
        self.restarts.setdefault(name, 0)
        self._spawn(name, "wb")

    def _spawn(self, name: str, mode: str) -> None:
        launch = self._launches[name]
        log_path = launch.log_dir / f"{name}.log" if launch.log_dir else None
        out = open(log_path, mode) if log_path else None  # noqa: SIM115 - lives with the process
        self.procs[name] = subprocess.Popen(
            [sys.executable, "-m", "sage", *launch.args],
            env=launch.env,
            stdout=out,
            stderr=subprocess.STDOUT if out else None,
        )
        self._started_s[name] = time.monotonic()

    def failed(self) -> list[tuple[str, int]]:
        return [(n, p.returncode) for n, p in self.procs.items() if p.poll() is not None]

    def supervise(self, now_s: float, policy: RestartPolicy = RestartPolicy()) -> list[str]:
        """Schedule a restart for each process that died, start those whose backoff passed; returns one
        line per death and restart, for the operator."""
        events = []
        for name, proc in list(self.procs.items()):
            when = self._restart_at.get(name)
            if when is not None:
                if now_s >= when:
                    del self._restart_at[name]
                    self.restarts[name] += 1
                    self._spawn(name, "ab")
                    events.append(f"{name} restarted (restart {self.restarts[name]})")
                continue
            code = proc.poll()
            if code is None:
                continue
            ran_s = now_s - self._started_s[name]
            backoff = self._backoff_s.get(name, policy.first_backoff_s)
            if ran_s >= policy.stable_after_s:
                backoff = policy.first_backoff_s
            self._restart_at[name] = now_s + backoff
            self._backoff_s[name] = min(policy.max_backoff_s, 2 * backoff)
            events.append(
                f"{name} exited with code {code} after {ran_s:.1f} s; restarting in {backoff:.0f} s"
            )
        return events

    def stop(self, grace_s: float = 10.0) -> None:
        self._restart_at.clear()
        for proc in reversed(list(self.procs.values())):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        for name, proc in self.procs.items():
            try:
                proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.warning("%s did not stop within %.0f s; killing it", name, grace_s)
                proc.kill()
                proc.wait()


def wait_for_endpoint(endpoint: str, group: ProcessGroup, timeout_s: float = 60.0) -> None:
    """Block until a ``tcp/host:port`` endpoint accepts connections (the router has started)."""
    host, _, port = endpoint.removeprefix("tcp/").rpartition(":")
    host = "127.0.0.1" if host in ("0.0.0.0", "") else host
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if group.failed():
            name, code = group.failed()[0]
            raise RuntimeError(f"{name} exited with code {code} before {endpoint} came up")
        try:
            with socket.create_connection((host, int(port)), timeout=0.5):
                return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"nothing listens on {endpoint} after {timeout_s:.0f} s")


def service_env(router: str, robot_id: str, name: str, extra: dict[str, str] | None = None) -> dict[str, str]:
    """Environment that points service ``name`` at the router (config overrides, see sage.common.config)."""
    env = dict(os.environ)
    prefix = env_prefix(name)
    env[prefix + "ZENOH__MODE"] = "client"
    env[prefix + "ZENOH__CONNECT"] = f'["{router}"]'
    env[prefix + "ROBOT_ID"] = robot_id
    env.update(extra or {})
    return env


def start_stack(
    services: Sequence[str],
    router: str = DEFAULT_ROUTER,
    robot_id: str = "robot0",
    config_dir: Path | None = None,
    log_dir: Path | None = None,
    extra_env: dict[str, str] | None = None,
    snapshot_dir: Path | None = None,
    credentials: Credentials | None = None,
) -> ProcessGroup:
    """Start the router, then each service; returns the group (call ``stop`` on it).

    Before anything starts, the quantities that simulator and coordinator both configure must agree
    (:mod:`sage.shared_quantities`), read from the configs the two processes will load. With
    ``snapshot_dir``, the memory keeps its snapshots there unless its config or environment names a
    folder itself. With ``credentials`` (:mod:`sage.access_control`), the router asks every link for a
    user and password and enforces the stack's ACL, and each service logs in as itself.
    """
    files = {name: config_file(config_dir, name) for name in services}
    envs = {name: service_env(router, robot_id, name, extra_env) for name in services}
    if "memory" in services and snapshot_dir is not None:
        default_snapshot_dir(envs["memory"], files["memory"], snapshot_dir)
    if credentials is not None:
        for name in services:
            envs[name].update(credentials.env(name, env_prefix(name)))
    if "coordinator" in services and any(name in services for name in SIMULATORS):
        check_stack_configs(files, envs)
    group = ProcessGroup()
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["SAGE_ROUTER__ZENOH__LISTEN"] = f'["{router}"]'
    env["SAGE_ROUTER__ROBOT_ID"] = robot_id
    if credentials is not None:
        config = router_config([router], credentials)
        env["SAGE_ROUTER__ZENOH__CONFIG_FILE"] = str(config)
    group.start("router", ["router"], env, log_dir)
    wait_for_endpoint(router, group)
    for name in services:
        args = ["run", name] + (["--config", str(files[name])] if files[name] else [])
        group.start(name, args, envs[name], log_dir)
    return group


SNAPSHOT_ENV = "SAGE_MEMORY__SNAPSHOT__DIRECTORY"


def default_snapshot_dir(env: dict[str, str], memory_config: Path | None, folder: Path) -> None:
    """Point the memory's snapshots at ``folder`` unless its environment or config file names one."""
    if SNAPSHOT_ENV in env:
        return
    if memory_config is not None:
        tree = yaml.safe_load(memory_config.read_text()) or {}
        snapshot = tree.get("snapshot") if isinstance(tree, dict) else None
        if isinstance(snapshot, dict) and "directory" in snapshot:
            return
    env[SNAPSHOT_ENV] = str(folder.resolve())


def config_file(config_dir: Path | None, name: str) -> Path | None:
    """``config_dir/NAME.yaml`` when it exists: the ``--config`` the service is started with."""
    path = config_dir / f"{name}.yaml" if config_dir is not None else None
    return path if path is not None and path.is_file() else None


SIMULATORS = ("sim", "robot-double")
"""Services that run the simulator core (``sim`` config section): each must agree with the coordinator."""


def check_stack_configs(files: dict[str, Path | None], envs: dict[str, dict[str, str]]) -> None:
    """Load each simulator's and the coordinator's effective configs as their processes will and compare them."""
    from sage.registry import service_class  # the simulators load Open3D: only when a stack starts

    coordinator = load_config(
        CoordinatorServiceConfig, "coordinator", files["coordinator"], environ=envs["coordinator"]
    )
    for name in SIMULATORS:
        if name in files:
            sim = load_config(service_class(name).config_model, name, files[name], environ=envs[name])
            check_shared_quantities(sim.sim, coordinator.coordinator)
