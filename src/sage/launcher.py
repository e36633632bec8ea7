"""``sage up``: a router and a chosen set of services as local processes, supervised and stopped together.

Each service runs as ``python -m sage run NAME`` with its Zenoh session connecting to the router, so
the processes talk exactly as they would across machines. :meth:`ProcessGroup.supervise` restarts a
process that died, after a backoff that doubles on each quick death (1 s up to 30 s) and starts over
once a process has run for a minute, and reports each death and restart; the others keep running (the
services notice the gap through liveliness and go on without it). Ctrl-C (or SIGTERM) stops them all:
SIGTERM first, SIGKILL for any that has not exited after a grace period.

The memory keeps its snapshots in a folder under the run directory unless its config names one (or
``sage up --no-snapshots``), so a restarted memory reloads what it had mapped.

A fleet (``sage up --robots N``, :func:`start_fleet`) is one router, one memory serving every robot
(``fleet.robots``, docs/memory.md "Fleet mode"), one simulator in which every robot drives through the
same home on one clock (``fleet.robots``, docs/simulator.md "Several robots") and, per robot
``robot<i>``, the services of :data:`FLEET_SERVICES` under ``sage/robot<i>/...``.
"""

from __future__ import annotations

import json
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
from typing import Any

import yaml

from sage.access_control import OPERATOR, Credentials, robot_identity, router_config
from sage.common.config import env_prefix, load_config
from sage.services.coordinator.config import CoordinatorServiceConfig
from sage.services.sim.config import MAX_FLEET_ROBOTS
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
        default_setting(
            envs["memory"], files["memory"], "memory", "snapshot.directory", str(snapshot_dir.resolve())
        )
    if credentials is not None:
        for name in services:
            envs[name].update(credentials.env(name, env_prefix(name)))
    if "coordinator" in services and any(name in services for name in SIMULATORS):
        check_stack_configs(files, envs)
    group = start_router(router, robot_id, log_dir, credentials)
    for name in services:
        group.start(name, run_args(name, files[name]), envs[name], log_dir)
    return group


def start_router(
    router: str,
    robot_id: str,
    log_dir: Path | None,
    credentials: Credentials | None = None,
    fleet: Sequence[str] = (),
) -> ProcessGroup:
    """A process group with the router started and listening on ``router``; with ``credentials``, it
    enforces the stack's ACL (a fleet's, per robot, for the robots in ``fleet``)."""
    group = ProcessGroup()
    if log_dir is not None:
        log_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env["SAGE_ROUTER__ZENOH__LISTEN"] = f'["{router}"]'
    env["SAGE_ROUTER__ROBOT_ID"] = robot_id
    if credentials is not None:
        shared = FLEET_IDENTITIES_SHARED if fleet else ()
        config = router_config([router], credentials, robots=fleet, shared=shared)
        env["SAGE_ROUTER__ZENOH__CONFIG_FILE"] = str(config)
    group.start("router", ["router"], env, log_dir)
    wait_for_endpoint(router, group)
    return group


def run_args(name: str, config: Path | None) -> list[str]:
    """``run NAME [--config FILE]``: the arguments of one service process."""
    return ["run", name] + (["--config", str(config)] if config else [])


FLEET_SERVICES = ("scorer", "detector", "coordinator")
"""What each robot of a fleet runs itself; the memory and the simulator are one for all."""
FLEET_SHARED = ("memory", "sim")
"""What one process runs for every robot of a fleet (``fleet.robots`` in its config)."""
FLEET_IDENTITIES_SHARED = (*FLEET_SHARED, OPERATOR)
"""The identities of a fleet on one router that are one for all robots (:func:`fleet_identities`)."""


def fleet_robot_ids(count: int) -> list[str]:
    """``robot0`` .. ``robot<count - 1>``."""
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_FLEET_ROBOTS:
        raise ValueError(f"a fleet has 1 to {MAX_FLEET_ROBOTS} robots, got {count!r}")
    return [f"robot{i}" for i in range(count)]


def fleet_env(
    name: str, router: str, robots: Sequence[str], extra: dict[str, str] | None = None
) -> dict[str, str]:
    """The environment of service ``name`` shared by ``robots`` (its own robot id: the first)."""
    env = service_env(router, robots[0], name, extra)
    env[env_prefix(name) + "FLEET__ROBOTS"] = json.dumps(list(robots))
    return env


def fleet_memory_env(
    router: str, robots: Sequence[str], extra: dict[str, str] | None = None
) -> dict[str, str]:
    """The environment of a memory shared by ``robots`` (its own robot id: the first, the admin)."""
    return fleet_env("memory", router, robots, extra)


def fleet_envs(
    robots: Sequence[str],
    router: str,
    files: dict[str, Path | None],
    extra_env: dict[str, str] | None = None,
    snapshot_dir: Path | None = None,
    credentials: Credentials | None = None,
) -> dict[str, tuple[str, dict[str, str]]]:
    """The service and environment of every process of :func:`start_fleet`, by process name
    (``memory``, ``sim``, ``coordinator-robot1``), checked (:func:`check_stack_configs`) before
    anything starts.

    With ``credentials`` the memory and the simulator log in as themselves and each robot's services
    as that robot's own identities (``coordinator@robot1``, :func:`sage.access_control.robot_identity`).
    """
    shared = {name: fleet_env(name, router, robots, extra_env) for name in FLEET_SHARED}
    if snapshot_dir is not None:
        default_setting(
            shared["memory"], files["memory"], "memory", "snapshot.directory", str(snapshot_dir.resolve())
        )
    if credentials is not None:
        for name, env in shared.items():
            env.update(credentials.env(name, env_prefix(name)))
    processes = {name: (name, env) for name, env in shared.items()}
    for robot in robots:
        own = {name: service_env(router, robot, name, extra_env) for name in FLEET_SERVICES}
        # the robots split the search and end it together (docs/concepts.md, "Coordinated search")
        default_setting(
            own["coordinator"], files["coordinator"], "coordinator", "coordinator.fleet.enabled", "true"
        )
        check_stack_configs(files, {**own, "sim": shared["sim"]})
        for name, env in own.items():
            if credentials is not None:
                env.update(credentials.env(robot_identity(name, robot), env_prefix(name)))
            processes[f"{name}-{robot}"] = (name, env)
    return processes


def start_fleet(
    count: int,
    router: str = DEFAULT_ROUTER,
    config_dir: Path | None = None,
    log_dir: Path | None = None,
    extra_env: dict[str, str] | None = None,
    snapshot_dir: Path | None = None,
    credentials: Credentials | None = None,
) -> ProcessGroup:
    """The router, one memory and one simulator shared by ``count`` robots, and each robot's
    :data:`FLEET_SERVICES`.

    Processes are named ``memory``, ``sim`` and ``SERVICE-robot<i>`` (their log files too). The
    simulator drives every robot through the same home on one clock, each from its own seeded start
    pose, and each sees the others as obstacles; their maps all are the simulator's world frame, so the
    memory's alignment transforms stay the identity unless ``config_dir/memory.yaml`` says otherwise.
    With ``credentials`` (written for :func:`sage.access_control.fleet_identities` of the same robots
    and :data:`FLEET_IDENTITIES_SHARED`), the router enforces the fleet's ACL: each robot's services own
    their actions under their robot's keys only (:func:`sage.access_control.owned_actions`).
    """
    robots = fleet_robot_ids(count)
    files = {name: config_file(config_dir, name) for name in (*FLEET_SHARED, *FLEET_SERVICES)}
    processes = fleet_envs(robots, router, files, extra_env, snapshot_dir, credentials)
    group = start_router(router, robots[0], log_dir, credentials, robots)
    for process, (service, env) in processes.items():
        group.start(process, run_args(service, files[service]), env, log_dir)
    return group


def default_setting(env: dict[str, str], config: Path | None, service: str, dotted: str, value: str) -> None:
    """Give ``service`` the setting ``dotted`` (``snapshot.directory``) through its environment, unless
    its environment or its config file ``config`` sets it already: a default of the launcher, never an
    override of what the user configured."""
    name = env_prefix(service) + dotted.upper().replace(".", "__")
    if name in env:
        return
    if config is not None:
        tree: Any = yaml.safe_load(config.read_text()) or {}
        for part in dotted.split("."):
            if not isinstance(tree, dict) or part not in tree:
                break
            tree = tree[part]
        else:
            return
    env[name] = value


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
