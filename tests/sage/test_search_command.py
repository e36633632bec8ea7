"""`sage search`, `sage cancel` and `sage ping` as a user runs them: real processes against a real stack.

`sage up sim coordinator` runs the router, the simulator and the coordinator as their own processes;
each command runs as its own process too, so Ctrl-C is a real SIGINT, the output is what a script
reads, and every exit code is the one a shell sees.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import sysconfig
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from sage.common.config import ZenohConfig
from sage.common.errors import RpcError, SageError
from sage.common.exit_codes import ExitCode
from sage.common.schemas import SearchRequest, SearchResult
from sage.common.transport import Transport, free_tcp_port, open_session
from sage.search_client import SearchClient

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

REPO = Path(__file__).resolve().parents[2]
SAGE = [sys.executable, "-m", "sage"]
CANCEL_WITHIN_S = 1.0


@dataclass
class Stack:
    router: str
    transport: Transport
    client: SearchClient
    log_dir: Path

    def sage(self, *argv: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess[str]:
        """A `sage` command against this stack, run to its end."""
        return subprocess.run(
            [*SAGE, *argv, "--connect", self.router],
            capture_output=True,
            text=True,
            timeout=timeout_s,
            cwd=REPO,
            check=False,
        )

    def result(self, task_id: str) -> SearchResult | None:
        return self.client.result(task_id)

    def logs(self) -> str:
        return "\n".join(
            f"{log.stem}| {line}"
            for log in sorted(self.log_dir.glob("*.log"))
            for line in log.read_text(errors="replace").splitlines()[-15:]
        )


@pytest.fixture(scope="module")
def stack(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Stack]:
    router = f"tcp/127.0.0.1:{free_tcp_port()}"
    log_dir = tmp_path_factory.mktemp("search-stack")
    up = subprocess.Popen(
        [*SAGE, "up", "sim", "coordinator", "--router", router, "--log-dir", str(log_dir)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=REPO,
        start_new_session=True,
    )
    session = None
    try:
        deadline = time.monotonic() + 120.0
        while session is None:
            assert up.poll() is None, f"sage up exited with {up.returncode}"
            with contextlib.suppress(SageError):
                session = open_session(ZenohConfig(mode="client", connect=[router]))
            assert time.monotonic() < deadline, "the router did not come up"
            time.sleep(0.5)
        transport = Transport(session, "robot0")
        client = SearchClient(transport)
        stack = Stack(router, transport, client, log_dir)
        _wait_until_searchable(client, stack)
        yield stack
    finally:
        if session is not None:
            session.close()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(up.pid, signal.SIGINT)  # `sage up` stops its services on Ctrl-C
        try:
            up.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(up.pid, signal.SIGKILL)
            up.wait(10)


def _wait_until_searchable(client: SearchClient, stack: Stack) -> None:
    """A search can start once the coordinator has the sim's map and pose: start one and cancel it."""
    deadline = time.monotonic() + 180.0
    while True:
        try:
            task_id = client.start(SearchRequest(prompt="bed", time_limit_s=5.0))
            break
        except RpcError as exc:
            assert time.monotonic() < deadline, f"no search could start: {exc}\n{stack.logs()}"
            time.sleep(1.0)
    client.cancel(task_id)


def test_ctrl_c_cancels_the_search_on_the_coordinator(stack: Stack) -> None:
    search = subprocess.Popen(
        [*SAGE, "search", "bed", "--json", "--follow", "--time-limit-s", "600", "--connect", stack.router],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=REPO,
    )
    try:
        assert search.stdout is not None
        started = json.loads(search.stdout.readline())
        assert started["event"] == "started" and started["prompt"] == "bed", started
        task_id = started["task_id"]
        status = json.loads(search.stdout.readline())  # the search runs: the coordinator reports it
        assert status["event"] == "status" and status["task_id"] == task_id, status
        assert stack.result(task_id) is None, "the search ended before Ctrl-C"
        search.send_signal(signal.SIGINT)
        sent = time.monotonic()
        result = None
        while result is None and time.monotonic() - sent < 5.0:
            result = stack.result(task_id)
        cancelled_after_s = time.monotonic() - sent
        assert result is not None and result.outcome == "canceled", result
        assert cancelled_after_s < CANCEL_WITHIN_S, f"cancelled only {cancelled_after_s:.2f} s after Ctrl-C"
        assert search.wait(30) == 130
        assert search.stderr is not None
        assert f"search {task_id} ('bed'): cancelled on the coordinator" in search.stderr.read()
    finally:
        if search.poll() is None:
            search.kill()
            search.wait()


def test_json_gives_one_object_per_query(stack: Stack) -> None:
    done = stack.sage("search", "bed", "a red chair", "--json", "--time-limit-s", "2")
    assert done.returncode == ExitCode.NOT_FOUND, done.stderr  # no detector in this stack: nothing found
    records = [json.loads(line) for line in done.stdout.splitlines()]
    assert [r["prompt"] for r in records] == ["bed", "a red chair"], done.stdout
    for record in records:
        assert record["event"] == "result" and record["found"] is False
        assert record["outcome"] in ("not_found", "timeout") and record["image_file"] is None
        assert SearchResult.model_validate(
            {k: v for k, v in record.items() if k not in ("event", "found", "image_file")}
        )


def test_without_a_terminal_progress_is_a_line_every_few_seconds(stack: Stack) -> None:
    done = stack.sage("search", "bed", "--time-limit-s", "4", "--progress-every-s", "1")
    lines = done.stdout.splitlines()
    assert done.returncode == ExitCode.NOT_FOUND, done.stderr
    assert lines[-1].startswith("'bed': "), done.stdout
    progress = [line for line in lines[:-1] if line.startswith("'bed'") and " s  det " in line]
    assert len(progress) >= 2, done.stdout
    assert "\r" not in done.stdout


def test_sage_cancel(stack: Stack) -> None:
    task_id = stack.client.start(SearchRequest(prompt="bed", time_limit_s=600.0))
    done = stack.sage("cancel", task_id, "--json")
    assert done.returncode == ExitCode.OK, done.stderr
    assert json.loads(done.stdout) == {"canceled": True, "message": f"search {task_id} canceled"}
    result = stack.result(task_id)
    assert result is not None and result.outcome == "canceled"
    again = stack.sage("cancel", task_id)
    assert again.returncode == ExitCode.REFUSED, again.stderr
    (line,) = again.stderr.splitlines()
    assert line.startswith("sage: error: the service refused: no running search"), line


def test_exit_codes(stack: Stack) -> None:
    nobody = f"tcp/127.0.0.1:{free_tcp_port()}"
    unreachable = subprocess.run(
        [*SAGE, "search", "bed", "--connect", nobody], capture_output=True, text=True, check=False
    )
    assert unreachable.returncode == ExitCode.UNREACHABLE
    (line,) = unreachable.stderr.splitlines()
    assert ".rs:" not in line and "`sage up`" in line, line
    no_coordinator = stack.sage("search", "bed", "--robot", "nobody", "--start-timeout-s", "1")
    assert no_coordinator.returncode == ExitCode.UNREACHABLE, no_coordinator.stderr
    assert stack.sage("ping", "--robot", "nobody", "--timeout-s", "1").returncode == ExitCode.UNREACHABLE
    pinged = stack.sage("ping", "--json")
    assert pinged.returncode == ExitCode.OK
    assert {"sim", "coordinator"} <= {entry["service"] for entry in json.loads(pinged.stdout)}
    assert stack.sage("search", "bed", "--hard-threshold", "0.1").returncode == ExitCode.USAGE
    assert stack.sage("search", "bed", "--no-such-flag").returncode == ExitCode.USAGE


def test_the_compose_command_line_container_finds_the_stack_by_its_environment(stack: Stack) -> None:
    """`docker compose run --rm sage search bed` as a process: the `sage` container's own environment
    (from compose-go's normalised model) with only the router's address made local, and no --connect."""
    compose_bin = Path(sysconfig.get_paths()["purelib"]) / "compose" / "docker-compose"
    if not compose_bin.is_file():
        pytest.skip("the compose-go package is not installed (pip install -e '.[dev]')")
    model = subprocess.run(
        [str(compose_bin), "config", "--format", "json"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=60,
        check=True,
        env={**os.environ, "COMPOSE_PROFILES": "cli"},
    )
    container = json.loads(model.stdout)["services"]["sage"]
    env = {k: str(v) for k, v in container["environment"].items()}
    assert env["SAGE_CONNECT"] == "tcp/zenoh:7447"
    env["SAGE_CONNECT"] = stack.router
    # the container logs in as the operator with the password of the secrets volume; this test's
    # router has no access control (a Zenoh router without a dictionary refuses a link that offers
    # credentials), so they are dropped here: logging in is tested in tests/deploy
    assert env.pop("SAGE_ZENOH_USER") == "operator"
    assert env.pop("SAGE_ZENOH_PASSWORD_FILE") == "/etc/sage/secrets/password"
    done = subprocess.run(
        [*SAGE, "search", "bed", "--json", "--time-limit-s", "2"],
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
        check=False,
        env={**os.environ, **env},
    )
    assert done.returncode == ExitCode.NOT_FOUND, done.stderr
    (record,) = [json.loads(line) for line in done.stdout.splitlines()]
    assert record["prompt"] == "bed" and record["event"] == "result"
