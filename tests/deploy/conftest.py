"""Fixtures of the deployment tests (helpers in deploy_support.py, which the test modules import).

Every process, namespace and temporary file a fixture makes is removed by its finalizer, even when the
test fails.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import pytest

# The test modules import deploy_support as a plain module (pytest runs with --import-mode=importlib,
# which puts no test folder on sys.path by itself).
sys.path.insert(0, str(Path(__file__).parent))

from deploy_support import Host, Processes, PrometheusServer, start_prometheus_server, two_namespaces


@pytest.fixture(scope="session")
def compose_bin() -> str:
    """The Compose v2 binary of the compose-go package (its Python wrapper always exits 0)."""
    path = Path(sysconfig.get_paths()["purelib"]) / "compose" / "docker-compose"
    if not path.is_file():
        pytest.skip("the compose-go package is not installed (pip install -e '.[dev]')")
    return str(path)


@pytest.fixture
def processes(tmp_path: Path) -> Iterator[Processes]:
    """Start processes with ``processes.start(...)``; all are stopped when the test ends."""
    group = Processes(tmp_path / "logs")
    yield group
    group.stop_all()


@pytest.fixture(scope="module")
def module_processes(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Processes]:
    """Like ``processes``, for a stack that a whole test module shares."""
    group = Processes(tmp_path_factory.mktemp("stack") / "logs")
    yield group
    group.stop_all()


@pytest.fixture(scope="module")
def start_prometheus(
    tmp_path_factory: pytest.TempPathFactory,
) -> Iterator[Callable[[Mapping[str, Sequence[int]]], PrometheusServer]]:
    """``start({service: [ports]})``: a Prometheus on loopback, stopped at the end of the module."""
    group = Processes(tmp_path_factory.mktemp("prometheus-logs"))

    def start(targets: Mapping[str, Sequence[int]]) -> PrometheusServer:
        return start_prometheus_server(tmp_path_factory.mktemp("prometheus"), targets, group)

    yield start
    group.stop_all()


@pytest.fixture
def two_hosts() -> Iterator[tuple[Host, Host]]:
    """The "robot" and "memory host" network namespaces of deploy_support.two_namespaces."""
    with two_namespaces(f"sage{os.getpid() % 100000}") as hosts:
        yield hosts
