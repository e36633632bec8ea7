"""The memory's snapshot folder: snapshots addressed by name, never by a path a request chooses.

``memory/save`` and ``memory/load`` once took a path from the request and used it as given: ``../x``
wrote outside the working folder, an absolute path overwrote an unrelated file, a FIFO blocked a load
for 25 s while the memory was locked, and the error text told "no such file" from "bad magic", so it
revealed which files exist. Here a request names a snapshot (letters, digits, ``_``, ``-``, ``.``; no
separator, no leading dot, at most 64 characters) and the file is ``<name>.sagemem`` in the configured
folder. Files are opened without following links and without blocking (:func:`.snapshot.read_regular`),
must be regular and at most ``snapshot.max_file_bytes`` long, and every failure is a
:class:`~sage.common.errors.SageError` whose message names only the snapshot, never a path.

I/O happens outside the memory's lock (the adapter exports the state under the lock, then writes it
here), and one snapshot operation runs at a time: a second one while another runs is answered BUSY at
once, so request workers never pile up behind a slow disk and health keeps answering.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TypeVar

from sage.common.bounded_text import echo
from sage.common.errors import ErrorCode, SageError
from sage.services.memory.snapshot import (
    SNAPSHOT_PATTERN,
    MemoryState,
    SnapshotError,
    SnapshotInfo,
    newest_snapshots,
    read_snapshot,
    write_next_snapshot,
    write_snapshot,
)

NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
SUFFIX = ".sagemem"
T = TypeVar("T")


def snapshot_name(path: Path) -> str:
    """The name a request uses for the snapshot file ``path``."""
    return path.name.removesuffix(SUFFIX)


class SnapshotFolder:
    """Named and numbered snapshots in one folder, with bounded reads and one operation at a time."""

    def __init__(self, directory: Path, keep: int, max_file_bytes: int) -> None:
        self.directory = directory
        self.keep = keep
        self.max_file_bytes = max_file_bytes
        self._busy = threading.Lock()

    @contextmanager
    def operation(self, what: str) -> Iterator[None]:
        """Hold the folder for one save or load; BUSY at once if another one is running."""
        if not self._busy.acquire(blocking=False):
            raise SageError(ErrorCode.BUSY, f"another snapshot save or load is running; {what} again later")
        try:
            yield
        finally:
            self._busy.release()

    def path_of(self, name: str) -> Path:
        """The file of snapshot ``name``; BAD_REQUEST for anything but a plain name."""
        stem = name.removesuffix(SUFFIX)
        if not NAME_PATTERN.fullmatch(stem) or ".." in stem:
            raise SageError(
                ErrorCode.BAD_REQUEST,
                f"snapshot name {echo(name)} is not a plain name: use letters, digits, '_', '-' and '.', "
                "no path separators, at most 64 characters",
            )
        return self.directory / f"{stem}{SUFFIX}"

    def save(self, state: MemoryState, name: str) -> SnapshotInfo:
        """Write ``state`` as snapshot ``name``, or as the next numbered one when ``name`` is empty."""
        if not name:
            return self._guard(
                name, lambda: write_next_snapshot(self.directory, state, self.keep, self.max_file_bytes)
            )
        path = self.path_of(name)
        if SNAPSHOT_PATTERN.fullmatch(path.name):
            raise SageError(
                ErrorCode.BAD_REQUEST,
                f"{snapshot_name(path)!r} is an automatic snapshot's name; save under another name",
            )
        return self._guard(name, lambda: write_snapshot(path, state))

    def read(self, name: str) -> tuple[MemoryState, SnapshotInfo]:
        """Read and verify snapshot ``name``; NOT_FOUND when there is none of that name."""
        path = self.path_of(name)
        return self._guard(name, lambda: read_snapshot(path, self.max_file_bytes))

    def newest(self) -> Iterator[tuple[MemoryState, SnapshotInfo]]:
        """Valid numbered snapshots, newest first (corrupt or oversized ones skipped with a warning)."""
        return newest_snapshots(self.directory, self.max_file_bytes)

    def _guard(self, name: str, action: Callable[[], T]) -> T:
        """Run ``action``; every failure becomes a SageError naming the snapshot, never its path."""
        label = repr(name) if name else "the next numbered snapshot"
        try:
            return action()
        except FileNotFoundError as exc:
            raise SageError(ErrorCode.NOT_FOUND, f"there is no snapshot {label}") from exc
        except SnapshotError as exc:
            raise SageError(exc.code, f"snapshot {label}: {exc.reason}") from exc
        except OSError as exc:
            raise SageError(
                ErrorCode.FAILED, f"snapshot {label}: {exc.strerror or type(exc).__name__}"
            ) from exc
