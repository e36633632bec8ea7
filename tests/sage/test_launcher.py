"""``sage up``'s supervision: a dead process is restarted with a doubling backoff, the others run on;
the memory's snapshots default to a folder under the run directory unless its config names one."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from sage.common.transport import free_tcp_port
from sage.launcher import SNAPSHOT_ENV, ProcessGroup, RestartPolicy, default_snapshot_dir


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


def test_the_memory_snapshot_folder_defaults_under_the_run_dir(tmp_path: Path) -> None:
    env: dict[str, str] = {}
    default_snapshot_dir(env, None, tmp_path / "run" / "memory")
    assert env[SNAPSHOT_ENV] == str(tmp_path / "run" / "memory")
    own = tmp_path / "memory.yaml"
    own.write_text("snapshot:\n  directory: /var/lib/sage\n")
    env = {}
    default_snapshot_dir(env, own, tmp_path / "run" / "memory")
    assert env == {}  # the memory's own config wins
    env = {SNAPSHOT_ENV: "/srv/snaps"}
    default_snapshot_dir(env, None, tmp_path)
    assert env == {SNAPSHOT_ENV: "/srv/snaps"}
