"""deploy/healthcheck.py (`sage-healthcheck SERVICE` in the image) against a real router and service."""

from __future__ import annotations

import json
import os
import socket
import subprocess
from pathlib import Path

import pytest
from deploy_support import PYTHON, REPO, Processes, service_env, wait_until

from sage.common.transport import free_tcp_port

HEALTHCHECK = REPO / "deploy" / "healthcheck.py"


def healthcheck(
    service: str, env: dict[str, str], timeout_s: float = 60.0
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [PYTHON, str(HEALTHCHECK), service, "--timeout-s", "5"],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
        cwd=REPO,
    )


@pytest.mark.slow
def test_healthcheck_finds_its_own_instance_only(processes: Processes, tmp_path: Path) -> None:
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    router_env = dict(os.environ, SAGE_ROUTER__ZENOH__LISTEN=json.dumps([router]))
    processes.start("router", [PYTHON, "-m", "sage", "router"], router_env)
    env = service_env("coordinator", router)
    service = processes.start("coordinator", [PYTHON, "-m", "sage", "run", "coordinator"], env)
    instance = (
        f"{socket.gethostname()}-{service.popen.pid}"  # the default name: a container's host is its own
    )

    result = wait_until(
        lambda: (r := healthcheck("coordinator", env)).returncode == 0 and r,
        180,
        "the coordinator's health check to pass",
        processes.logs,
    )
    assert f"coordinator/{instance} active" in result.stdout

    other = healthcheck("coordinator", dict(env, SAGE_COORDINATOR__INSTANCE="replica-b"))
    assert other.returncode == 1, "a replica's check must not pass on another replica's token"
    assert f"no live coordinator instance replica-b on robot robot0 (live: {instance})" in other.stdout

    processes.stop(service)
    assert service.popen.returncode == 0, service.tail()
    gone = healthcheck("coordinator", env)
    assert gone.returncode == 1 and "no live coordinator instance" in gone.stdout


def test_healthcheck_fails_cleanly_without_a_router() -> None:
    env = service_env("sim", f"tcp/127.0.0.1:{free_tcp_port()}")
    result = healthcheck("sim", env, timeout_s=60)
    assert result.returncode == 1
    assert "cannot open a Zenoh session" in result.stdout
