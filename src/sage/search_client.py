"""Client of the coordinator's search API, with the same verbs as the service: start, status, cancel, result.

``SearchClient.run`` starts a search and waits for its result while the ``search/status`` stream
reports progress; ``sage search`` and ``sage demo`` are built on it. A client that stops waiting
(Ctrl-C) cancels its search first: the robot must not keep searching for nobody.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from sage.common.errors import ErrorCode, RpcError
from sage.common.schemas import Ack, SearchAccepted, SearchRequest, SearchResult, SearchStatus, TaskRef
from sage.common.transport import Transport


class SearchInterrupted(KeyboardInterrupt):
    """Ctrl-C while waiting for a search: the search was cancelled on the coordinator (or had ended)."""

    def __init__(self, task_id: str, prompt: str, cancel_reply: str) -> None:
        super().__init__(f"interrupted: search {task_id} ({prompt!r}): {cancel_reply}")
        self.task_id = task_id
        self.cancel_reply = cancel_reply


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
        on_started: Callable[[str], None] | None = None,
    ) -> SearchResult:
        """Start a search (retrying while the stack warms up) and block until it ends.

        ``abort`` is called while waiting; it raises to give up (for example when a service died).
        ``on_started`` gets the task id once the coordinator accepted the search. Ctrl-C while waiting
        cancels the search on the coordinator and raises :class:`SearchInterrupted`.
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
        if on_started is not None:
            on_started(task_id)
        try:
            return self._wait(task_id, request, on_status, poll_s, abort)
        except KeyboardInterrupt as exc:
            raise SearchInterrupted(task_id, request.prompt, self._cancel_after_interrupt(task_id)) from exc

    def _cancel_after_interrupt(self, task_id: str) -> str:
        """Cancel the search we stopped waiting for; what the coordinator said, for the user."""
        try:
            self.cancel(task_id)
            return "cancelled on the coordinator"
        except RpcError as exc:
            if exc.code == ErrorCode.NOT_FOUND:
                return "it had already ended on the coordinator"
            return f"could not cancel it ({exc.message}); run `sage cancel {task_id}`"

    def _wait(
        self,
        task_id: str,
        request: SearchRequest,
        on_status: Callable[[SearchStatus], None] | None,
        poll_s: float,
        abort: Callable[[], None] | None,
    ) -> SearchResult:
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
