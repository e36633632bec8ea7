"""Client of the coordinator's search API, with the same verbs as the service: start, status, cancel, result.

``SearchClient.run`` starts a search and waits for its result while the ``search/status`` stream
reports progress; ``sage search`` and ``sage demo`` are built on it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from sage.common.errors import ErrorCode, RpcError
from sage.common.schemas import Ack, SearchAccepted, SearchRequest, SearchResult, SearchStatus, TaskRef
from sage.common.transport import Transport


class SearchClient:
    def __init__(self, transport: Transport, timeout_s: float = 10.0) -> None:
        self.transport = transport
        self.timeout_s = timeout_s
        self._latest: SearchStatus | None = None
        self._cond = threading.Condition()
        transport.subscribe("search/status", SearchStatus, self._on_status)

    def _on_status(self, status: SearchStatus) -> None:
        with self._cond:
            self._latest = status
            self._cond.notify_all()

    def start(self, request: SearchRequest) -> str:
        return self.transport.call("search/start", request, SearchAccepted, self.timeout_s).task_id

    def status(self) -> SearchStatus:
        return self.transport.call("search/status", TaskRef(), SearchStatus, self.timeout_s)

    def cancel(self, task_id: str = "") -> str:
        return self.transport.call("search/cancel", TaskRef(task_id=task_id), Ack, self.timeout_s).message

    def result(self, task_id: str) -> SearchResult | None:
        """The result once the search has ended; None while it runs."""
        try:
            return self.transport.call(
                "search/result", TaskRef(task_id=task_id), SearchResult, self.timeout_s
            )
        except RpcError as exc:
            if exc.code == ErrorCode.NOT_READY:
                return None
            raise

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until the coordinator answers (and has a map and a pose), or raise with what is missing."""
        deadline = time.monotonic() + timeout_s
        last: Exception | None = None
        while time.monotonic() < deadline:
            try:
                self.status()
                return
            except RpcError as exc:
                last = exc
                time.sleep(0.5)
        raise RpcError(
            ErrorCode.UNAVAILABLE, f"the coordinator did not answer within {timeout_s:.0f} s ({last})"
        )

    def run(
        self,
        request: SearchRequest,
        on_status: Callable[[SearchStatus], None] | None = None,
        start_timeout_s: float = 60.0,
        poll_s: float = 0.5,
        abort: Callable[[], None] | None = None,
    ) -> SearchResult:
        """Start a search (retrying while the stack warms up) and block until it ends.

        ``abort`` is called while waiting; it raises to give up (for example when a service died).
        """
        deadline = time.monotonic() + start_timeout_s
        while True:
            try:
                task_id = self.start(request)
                break
            except RpcError as exc:
                if (
                    exc.code not in (ErrorCode.NOT_READY, ErrorCode.UNAVAILABLE)
                    or time.monotonic() > deadline
                ):
                    raise
                if abort is not None:
                    abort()
                time.sleep(1.0)
        hard_deadline = time.monotonic() + request.time_limit_s * 4 + 120.0
        while time.monotonic() < hard_deadline:
            if abort is not None:
                abort()
            with self._cond:
                self._cond.wait(timeout=poll_s)
                latest = self._latest
            if on_status is not None and latest is not None and latest.task_id == task_id:
                on_status(latest)
            result = self.result(task_id)
            if result is not None:
                return result
        self.cancel(task_id)
        raise RpcError(ErrorCode.TIMEOUT, f"search {task_id} did not end in time")


def progress_line(status: SearchStatus) -> str:
    """One line of live progress: phase, time, best scores, and any source that is down."""
    down = [name for name, alive in status.sources_alive.items() if not alive]
    line = (
        f"{status.prompt!r:<16} {status.phase:<11} {status.elapsed_s:6.1f} s  det {status.best_detection:.2f}"
        f"  frontier {status.best_frontier:.2f}  memory {status.best_memory:.2f}"
    )
    if down:
        line += f"  [without {', '.join(down)}]"
    if status.message:
        line += f"  {status.message}"
    return line
