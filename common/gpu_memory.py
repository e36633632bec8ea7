"""GPU memory of this process, from the driver and from the frameworks that allocate it.

Three heavy services can share one GPU, so a per-service figure must come from a per-process source:

- NVML's per-process query (``nvmlDeviceGetComputeRunningProcesses`` on every device): what the driver
  has given this process, whichever framework asked (torch, Open3D's TSDF, the CUDA context itself).
  The device-wide figure is dcgm-exporter's, not ours.
- torch's caching allocator (allocated, reserved, peak), when the process has imported torch.
- Open3D 0.20 exposes no allocator counters to Python (``open3d.core.cuda`` has ``device_count``,
  ``is_available``, ``release_cache`` and ``synchronize`` only), so its share is in the NVML figure and
  the memory service's own ``sage_memory_bytes_held``.

NVML comes from ``pynvml`` (the ``nvidia-ml-py`` package) and the driver's library; without either the
figure is absent, never zero.
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import Iterable
from typing import Any

log = logging.getLogger(__name__)


class ProcessGpuMemory:
    """NVML, opened once per process, asked for the memory of one process id on every device."""

    def __init__(self, pid: int | None = None) -> None:
        self.pid = os.getpid() if pid is None else pid
        self._nvml: Any = None
        self._unavailable = False

    def used_bytes(self) -> int | None:
        """This process's GPU memory over all devices; None when NVML cannot say (see :func:`attribute`)."""
        nvml = self._open()
        if nvml is None:
            return None
        entries: list[tuple[int, int | None]] = []
        try:
            for index in range(nvml.nvmlDeviceGetCount()):
                handle = nvml.nvmlDeviceGetHandleByIndex(index)
                for query in (
                    nvml.nvmlDeviceGetComputeRunningProcesses,
                    nvml.nvmlDeviceGetGraphicsRunningProcesses,
                ):
                    entries.extend((p.pid, p.usedGpuMemory) for p in query(handle))
        except nvml.NVMLError as exc:
            log.debug("NVML per-process query failed: %s", exc)
            return None
        return attribute(entries, self.pid, visible_pid)

    def _open(self) -> Any:
        if self._nvml is not None or self._unavailable:
            return self._nvml
        try:
            import pynvml

            pynvml.nvmlInit()
        except ImportError:
            log.debug("pynvml is not installed: no per-process GPU memory")
            self._unavailable = True
            return None
        except pynvml.NVMLError as exc:  # no driver library (a CPU machine), or no permission
            log.debug("NVML unavailable: %s", exc)
            self._unavailable = True
            return None
        self._nvml = pynvml
        return pynvml


def attribute(entries: Iterable[tuple[int, int | None]], pid: int, visible: Any) -> int | None:
    """Bytes of ``pid`` among NVML's ``(pid, bytes)`` entries (one per device it uses), or None.

    None when NVML withholds the figure (``bytes`` None, as under some virtualised GPUs) or when the
    entries cannot be ours to judge: inside a container NVML names host process ids, which this PID
    namespace does not see (``visible(pid)`` false), so a missing ``pid`` proves nothing there. A
    process listed nowhere, among entries all visible here, holds no GPU memory: 0.
    """
    total = 0
    found = False
    foreign = False
    for entry_pid, used in entries:
        if entry_pid == pid:
            if used is None:
                return None
            total += used
            found = True
        elif not visible(entry_pid):
            foreign = True
    if found:
        return total
    return None if foreign else 0


def visible_pid(pid: int) -> bool:
    """Whether ``pid`` is a process of this PID namespace."""
    return os.path.exists(f"/proc/{pid}")


def torch_memory() -> dict[str, int]:
    """torch's allocator figures for the current device, if this process uses torch on CUDA; else {}.

    Only a process that imported torch already is asked: importing it here would cost a second and
    hundreds of MB in services that never use it. A torch that another thread is still importing (a
    scorer loading its model on the first task) is not asked either.
    """
    cuda: Any = getattr(sys.modules.get("torch"), "cuda", None)  # None while torch is being imported
    ready = all(callable(getattr(cuda, name, None)) for name in ("is_available", "is_initialized"))
    if not ready or not cuda.is_available() or not cuda.is_initialized():
        return {}
    return {
        "torch_allocated": int(cuda.memory_allocated()),
        "torch_reserved": int(cuda.memory_reserved()),
        "torch_peak": int(cuda.max_memory_allocated()),
    }
