"""``sage up``'s supervision: a dead process is restarted with a doubling backoff, the others run on;
the memory's snapshots default to a folder under the run directory unless its config names one; a
fleet's shared memory is configured for every robot and ``sage up --robots`` refuses what it cannot run."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from sage.access_control import fleet_identities, write_credentials
from sage.cli import main
from sage.common.config import load_config
from sage.common.transport import free_tcp_port
from sage.launcher import (
    FLEET_IDENTITIES_SHARED,
    ProcessGroup,
    RestartPolicy,
    default_setting,
    fleet_envs,
    fleet_memory_env,
    fleet_robot_ids,
)
from sage.services.coordinator.adapter import CoordinatorServiceConfig
from sage.services.memory.adapter import MemoryServiceConfig

SNAPSHOT_ENV = "SAGE_MEMORY__SNAPSHOT__DIRECTORY"


@pytest.mark.slow
def test_a_dead_process_is_restarted_and_the_others_keep_running(tmp_path: Path) -> None:
    group = ProcessGroup()
    env = dict(os.environ, SAGE_ROUTER__ZENOH__LISTEN=f'["tcp/127.0.0.1:{free_tcp_port()}"]')
    group.start("quick", ["config", "show", "router"], env, tmp_path)  # exits at once, like a crash
    group.start("steady", ["router"], env, tmp_path)
    steady = group.procs["steady"]
    policy = RestartPolicy(first_backoff_s=0.2, max_backoff_s=0.4, stable_after_s=60.0)
    events: list[str] = []
    deadline = time.monotonic() + 60
    try:
        while group.restarts["quick"] < 3 and time.monotonic() < deadline:
            events += group.supervise(time.monotonic(), policy)
            time.sleep(0.05)
        assert steady.poll() is None and group.procs["steady"] is steady  # untouched throughout
    finally:
        group.stop()
    assert group.restarts == {"quick": 3, "steady": 0}
    assert [e.split(" after ")[0] if "exited" in e else e for e in events] == [
        "quick exited with code 0",
        "quick restarted (restart 1)",
        "quick exited with code 0",
        "quick restarted (restart 2)",
        "quick exited with code 0",
        "quick restarted (restart 3)",
    ]
    assert (tmp_path / "quick.log").read_text().count("robot_id") >= 3  # appended across restarts


@pytest.mark.slow
def test_backoff_doubles_up_to_the_cap_and_starts_over_after_a_stable_run() -> None:
    group = ProcessGroup()
    policy = RestartPolicy(first_backoff_s=1.0, max_backoff_s=4.0, stable_after_s=60.0)
    group.start("x", ["config", "show", "router"], dict(os.environ), None)
    group.procs["x"].wait()
    t = time.monotonic()
    waits = []
    for _ in range(4):
        (event,) = group.supervise(t, policy)
        waits.append(float(event.rsplit("restarting in ", 1)[1].split()[0]))
        t += waits[-1]
        assert group.supervise(t, policy) == [f"x restarted (restart {len(waits)})"]
        group.procs["x"].wait()
    group._started_s["x"] = t - 61.0  # it ran a minute before dying this time
    (event,) = group.supervise(t, policy)
    group.stop()
    assert waits == [1.0, 2.0, 4.0, 4.0] and event.endswith("restarting in 1 s")


def test_launcher_defaults_never_override_the_users_settings(tmp_path: Path) -> None:
    env: dict[str, str] = {}
    default_setting(env, None, "memory", "snapshot.directory", "/run/memory")
    assert env == {SNAPSHOT_ENV: "/run/memory"}
    own = tmp_path / "memory.yaml"
    own.write_text("snapshot:\n  directory: /var/lib/sage\n")
    env = {}
    default_setting(env, own, "memory", "snapshot.directory", "/run/memory")
    assert env == {}  # the memory's own config wins
    env = {SNAPSHOT_ENV: "/srv/snaps"}
    default_setting(env, None, "memory", "snapshot.directory", "/run/memory")
    assert env == {SNAPSHOT_ENV: "/srv/snaps"}
    coordinator = tmp_path / "coordinator.yaml"
    coordinator.write_text("coordinator:\n  fleet:\n    claim_radius_m: 2.0\n")
    env = {}
    default_setting(env, coordinator, "coordinator", "coordinator.fleet.enabled", "true")
    assert env == {"SAGE_COORDINATOR__COORDINATOR__FLEET__ENABLED": "true"}  # a sibling is not the setting


def test_a_fleets_memory_serves_every_robot_and_answers_to_the_first() -> None:
    robots = fleet_robot_ids(3)
    assert robots == ["robot0", "robot1", "robot2"]
    config = load_config(
        MemoryServiceConfig, "memory", environ=fleet_memory_env("tcp/127.0.0.1:7447", robots)
    )
    assert config.fleet.robots == robots and config.robot_id == "robot0"
    for count in (0, 17, True):
        with pytest.raises(ValueError, match="1 to 16 robots"):
            fleet_robot_ids(count)


def test_a_secured_fleet_logs_each_robots_services_in_as_that_robots_own_identities(tmp_path: Path) -> None:
    robots = fleet_robot_ids(2)
    credentials = write_credentials(tmp_path, fleet_identities(robots, FLEET_IDENTITIES_SHARED))
    files: dict[str, Path | None] = dict.fromkeys(("memory", "sim", "scorer", "detector", "coordinator"))
    processes = fleet_envs(robots, "tcp/127.0.0.1:7447", files, credentials=credentials)
    assert sorted(processes) == sorted(
        ["memory", "sim", *(f"{s}-{r}" for r in robots for s in ("scorer", "detector", "coordinator"))]
    )
    service, env = processes["coordinator-robot1"]
    config = load_config(CoordinatorServiceConfig, "coordinator", environ=env)
    assert (
        service == "coordinator" and config.robot_id == "robot1" and config.zenoh.user == "coordinator@robot1"
    )
    assert config.coordinator.fleet.enabled
    assert (
        Path(str(config.zenoh.password_file)).read_text()
        == credentials.password_file("coordinator@robot1").read_text()
    )
    assert processes["sim"][1]["SAGE_SIM__ZENOH__USER"] == "sim"
    assert processes["memory"][1]["SAGE_MEMORY__ZENOH__USER"] == "memory"


@pytest.mark.parametrize(
    "argv",
    [
        ["up", "--robots", "2", "sim"],
        ["up", "--robots", "2", "--robot", "robotA"],
        ["up", "--robots", "0"],
    ],
)
def test_sage_up_refuses_a_fleet_it_cannot_start(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    assert "sage up: --robots" in capsys.readouterr().err
