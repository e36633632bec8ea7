"""Per-process GPU memory: NVML's per-process figure attributed to this process, torch's counters.

The attribution rules are checked on NVML-shaped entries; the real NVML query runs where a driver and a
CUDA device exist (a process that allocates through torch must see its own figure grow), and is skipped
with the reason elsewhere.
"""

from __future__ import annotations

import os
import subprocess
import sys
import types

import pytest
from prometheus_client import generate_latest

from sage.common.gpu_memory import ProcessGpuMemory, attribute, torch_memory
from sage.common.metrics import ServiceMetrics

MIB = 1024 * 1024


def visible_here(pid: int) -> bool:
    return pid < 1000


def test_own_entries_are_summed_over_devices() -> None:
    assert attribute([(7, 300 * MIB), (8, 5 * MIB), (7, 100 * MIB)], 7, visible_here) == 400 * MIB


def test_a_process_listed_nowhere_holds_nothing() -> None:
    assert attribute([(8, 5 * MIB)], 7, visible_here) == 0
    assert attribute([], 7, visible_here) == 0


def test_host_pids_seen_from_a_container_prove_nothing() -> None:
    """Inside a PID namespace NVML names host pids: our own may be among them under another number."""
    assert attribute([(123456, 300 * MIB)], 7, visible_here) is None


def test_a_withheld_figure_stays_absent() -> None:
    assert attribute([(7, None)], 7, visible_here) is None


def test_a_torch_still_being_imported_is_not_asked(monkeypatch: pytest.MonkeyPatch) -> None:
    """A scorer's first task imports torch on a worker thread while the main loop exports metrics: the
    half-built module (no ``cuda`` yet) once made ``update_gpu_memory`` raise and the service exit."""
    monkeypatch.setitem(sys.modules, "torch", types.ModuleType("torch"))
    assert torch_memory() == {}


def test_without_nvml_no_gpu_series_is_exported() -> None:
    """A CPU machine: the figure is absent (no sample), not a misleading zero."""
    if ProcessGpuMemory().used_bytes() is not None or torch_memory():
        pytest.skip("this machine has GPU figures: see test_nvml_sees_this_process_allocate")
    metrics = ServiceMetrics("scorer", "test")
    metrics.update_gpu_memory()
    samples = [
        line
        for line in generate_latest(metrics.registry).decode().splitlines()
        if line.startswith("sage_gpu")
    ]
    assert samples == []


ALLOCATE = """
import torch
from sage.common.gpu_memory import ProcessGpuMemory, torch_memory
nvml = ProcessGpuMemory()
torch.zeros(1, device="cuda")
before = nvml.used_bytes()
block = torch.empty(256 * 1024 * 1024, dtype=torch.uint8, device="cuda")
torch.cuda.synchronize()
after = nvml.used_bytes()
print(before, after, torch_memory()["torch_allocated"])
"""


def test_nvml_sees_this_process_allocate() -> None:
    """The real per-process query: 256 MiB allocated through torch show up in this process's figure."""
    pytest.importorskip("pynvml")
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("no CUDA device here")
    if ProcessGpuMemory().used_bytes() is None:
        pytest.skip("NVML cannot attribute memory to processes here (no driver library or a PID namespace)")
    done = subprocess.run(
        [sys.executable, "-c", ALLOCATE], capture_output=True, text=True, timeout=120, env=dict(os.environ)
    )
    assert done.returncode == 0, done.stderr
    before, after, allocated = (int(v) for v in done.stdout.split())
    assert allocated >= 256 * MIB
    assert after - before >= 256 * MIB, (before, after)
