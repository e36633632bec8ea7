"""A run directory on disk: ``results.jsonl`` (one line per judged query) and ``run.json`` (provenance).

Every result line is written with flush and fsync before the next query starts, so a run killed at
any moment leaves at most one torn last line; :meth:`ResultStore.load` drops (and truncates away) such
a line, and the harness resumes with the queries that are missing. ``run.json`` records the config,
its digest, the seeds, the code version and every session that worked on the run; it is replaced
atomically.
"""

from __future__ import annotations

import hashlib
import importlib.metadata
import json
import logging
import math
import os
import platform
import subprocess
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from .config import EvalConfig
from .episodes import QueryKey

log = logging.getLogger(__name__)

RESULTS_FILE = "results.jsonl"
RUN_FILE = "run.json"
REPO_ROOT = Path(__file__).resolve().parents[2]


def query_key(record: dict[str, Any]) -> QueryKey:
    return (
        str(record["arm"]),
        int(record["scene_seed"]),
        int(record["start_index"]),
        int(record["query_index"]),
    )


class ResultStore:
    """Append-only JSON-lines results of one run directory."""

    def __init__(self, directory: Path) -> None:
        self.path = Path(directory) / RESULTS_FILE
        self._file: Any = None

    def load(self) -> list[dict[str, Any]]:
        """All complete records; a torn last line is cut off the file, a bad line elsewhere is an error."""
        if not self.path.exists():
            return []
        raw = self.path.read_bytes()
        records: list[dict[str, Any]] = []
        seen: set[QueryKey] = set()
        offset = 0
        for number, line in enumerate(raw.split(b"\n"), start=1):
            end = offset + len(line) + 1
            if not line.strip():
                offset = end
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError as exc:
                if end >= len(raw):
                    log.warning("dropping a torn last line of %s (%d bytes)", self.path, len(line))
                    with self.path.open("r+b") as f:
                        f.truncate(offset)
                    break
                raise ValueError(
                    f"{self.path} line {number} is not JSON ({exc}); the file is damaged"
                ) from exc
            key = query_key(record)
            if key in seen:
                log.warning("%s line %d repeats query %s; keeping the first", self.path, number, key)
            else:
                seen.add(key)
                records.append(record)
            offset = end
        else:
            if raw and not raw.endswith(b"\n"):
                with self.path.open("ab") as f:  # a complete record whose newline was cut off
                    f.write(b"\n")
        return records

    def append(self, record: dict[str, Any]) -> None:
        """Write one record as a line and make it durable (flush + fsync) before returning."""
        if self._file is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = self.path.open("a", encoding="utf-8")
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def finite_json(value: Any) -> Any:
    """``value`` with NaN and infinities replaced by None, since JSON has no such numbers."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_json(v) for v in value]
    return value


def done_keys(records: Iterable[dict[str, Any]]) -> set[QueryKey]:
    return {query_key(r) for r in records}


def code_version(repo: Path = REPO_ROOT) -> str:
    """``git describe --always --dirty`` of the checkout, else the installed package version."""
    try:
        out = subprocess.run(
            ["git", "-C", str(repo), "describe", "--always", "--dirty", "--tags"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
        return f"git {out.stdout.strip()}"
    except (OSError, subprocess.SubprocessError):
        try:
            return f"package {importlib.metadata.version('sage-distributed')}"
        except importlib.metadata.PackageNotFoundError:
            return "unknown"


def machine_info() -> dict[str, Any]:
    """What the timings were measured on."""
    return {
        "cpu_count": os.cpu_count(),
        "processor": platform.processor() or platform.machine(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }


def config_digest(config: EvalConfig) -> str:
    """SHA-256 of the config without ``workers``: a resumed run must use the same episodes and arms.

    Open-vocabulary fields left empty and a static home (no ``home_changes``) are left out, so
    configs written before they existed keep their digest (and their runs can resume)."""
    data = config.model_dump(mode="json", exclude={"workers"})
    for key in ("targets", "target_categories"):
        if not data[key]:
            del data[key]
    if not config.home_changes.enabled:
        del data["home_changes"]
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def read_run_json(directory: Path) -> dict[str, Any] | None:
    path = Path(directory) / RUN_FILE
    if not path.exists():
        return None
    data: dict[str, Any] = json.loads(path.read_text())
    return data


def write_run_json(directory: Path, data: dict[str, Any]) -> None:
    """Replace ``run.json`` atomically (write a temporary file, fsync, rename)."""
    path = Path(directory) / RUN_FILE
    tmp = path.with_suffix(".json.tmp")
    with tmp.open("w", encoding="utf-8") as f:
        json.dump(data, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
