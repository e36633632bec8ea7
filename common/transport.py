"""Typed Zenoh transport: sessions from config, publishers, subscribers, RPC, liveliness, presence.

Every payload goes through :mod:`sage.common.codec`; every received payload is validated and, when it
fails, counted in ``sage_messages_rejected_total`` with its reason and logged, never raised into Zenoh's
threads. Key expressions are ``sage/<robot>/<suffix>`` (DESIGN.md section 4).
"""

from __future__ import annotations

import copy
import json
import logging
import socket
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import zenoh

from sage.common import codec
from sage.common.bounded_text import truncate
from sage.common.config import ZenohConfig
from sage.common.errors import CodecError, ErrorCode, RpcError, SageError
from sage.common.metrics import ServiceMetrics
from sage.common.schemas import ErrorReply, Message

log = logging.getLogger(__name__)

M = TypeVar("M", bound=Message)
R = TypeVar("R", bound=Message)


def free_tcp_port(host: str = "127.0.0.1") -> int:
    """A TCP port nobody listens on right now (for tests, benchmarks and local stacks)."""
    with socket.socket() as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


def zenoh_config(cfg: ZenohConfig) -> zenoh.Config:
    """Translate our config into Zenoh's.

    Without a JSON5 file every field applies; with one, only the fields set explicitly override it, so
    a file's own ``shared_memory: false`` is not undone by our default.
    """
    conf = zenoh.Config.from_file(cfg.config_file) if cfg.config_file else zenoh.Config()
    fields = cfg.model_fields_set if cfg.config_file else set(type(cfg).model_fields)
    settings = {
        "mode": ("mode", cfg.mode),
        "connect": ("connect/endpoints", cfg.connect),
        "listen": ("listen/endpoints", cfg.listen),
        "multicast_scouting": ("scouting/multicast/enabled", cfg.multicast_scouting),
        "shared_memory": ("transport/shared_memory/enabled", cfg.shared_memory),
        "timestamping": ("timestamping/enabled", cfg.timestamping),
        "lease_s": ("transport/link/tx/lease", round(cfg.lease_s * 1000)),
    }
    for name, (key, value) in settings.items():
        if name in fields and value is not None and not (name in ("connect", "listen") and not value):
            conf.insert_json5(key, json.dumps(value))
    if cfg.user is not None:
        if cfg.password_file is None:
            raise SageError(ErrorCode.BAD_REQUEST, "zenoh.user is set but zenoh.password_file is not")
        try:
            password = Path(cfg.password_file).read_text().strip()
        except OSError as exc:
            raise SageError(ErrorCode.BAD_REQUEST, f"cannot read zenoh.password_file: {exc}") from exc
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(cfg.user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return conf


def open_session(cfg: ZenohConfig) -> zenoh.Session:
    """Open a Zenoh session; a clear error when an endpoint is unusable."""
    try:
        return zenoh.open(zenoh_config(cfg))
    except zenoh.ZError as exc:
        raise SageError(
            ErrorCode.UNAVAILABLE,
            f"cannot open a Zenoh session (mode {cfg.mode}, connect {cfg.connect}, listen {cfg.listen}): {exc}",
        ) from exc


def error_reply(error: SageError) -> ErrorReply:
    """The reply for ``error``; its message is bounded (:class:`SageError` cuts it), so it always builds."""
    return ErrorReply(code=int(error.code), name=error.code.name, message=truncate(error.message))


class LatestSubscriber(Generic[M]):
    """Keeps only the newest valid message (a ring of one, DESIGN.md rule 6).

    A message replaced before anyone took it counts as a dropped frame: slow consumers drop, they never
    queue without bound.
    """

    def __init__(self, stream: str, metrics: ServiceMetrics | None) -> None:
        self._stream = stream
        self._metrics = metrics
        self._cond = threading.Condition()
        self._latest: M | None = None
        self._fresh = False
        self.received = 0

    def offer(self, message: M) -> None:
        with self._cond:
            if self._fresh and self._metrics is not None:
                self._metrics.frame_dropped(self._stream)
            self._latest = message
            self._fresh = True
            self.received += 1
            self._cond.notify_all()

    def take(self, timeout_s: float | None = None) -> M | None:
        """The newest message not yet taken, waiting up to ``timeout_s``; None if nothing new came."""
        with self._cond:
            if not self._fresh and timeout_s:
                self._cond.wait_for(lambda: self._fresh, timeout=timeout_s)
            if not self._fresh:
                return None
            self._fresh = False
            return self._latest

    def peek(self) -> M | None:
        """The newest message, taken or not."""
        with self._cond:
            return self._latest


@dataclass(frozen=True)
class Presence:
    service: str
    instance: str
    since_s: float


class PresenceTracker:
    """Follows liveliness tokens ``sage/<robot>/alive/<service>/<instance>`` (DESIGN.md rule 7)."""

    def __init__(self, session: zenoh.Session, robot_id: str) -> None:
        self._prefix = f"sage/{robot_id}/alive/"
        self._lock = threading.Lock()
        self._alive: dict[tuple[str, str], float] = {}
        self._listeners: list[Callable[[str, str, bool], None]] = []
        self._sub = session.liveliness().declare_subscriber(
            self._prefix + "**", self._on_sample, history=True
        )

    def _on_sample(self, sample: zenoh.Sample) -> None:
        rest = str(sample.key_expr)[len(self._prefix) :].split("/")
        if len(rest) != 2:
            return
        key = (rest[0], rest[1])
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._lock:
            if alive:
                self._alive.setdefault(key, time.time())
            else:
                self._alive.pop(key, None)
            listeners = list(self._listeners)
        for listener in listeners:
            listener(key[0], key[1], alive)

    def add_listener(self, listener: Callable[[str, str, bool], None]) -> None:
        """``listener(service, instance, alive)`` is called on every change."""
        with self._lock:
            self._listeners.append(listener)

    def alive(self) -> list[Presence]:
        with self._lock:
            return [Presence(s, i, t) for (s, i), t in sorted(self._alive.items())]

    def is_alive(self, service: str) -> bool:
        with self._lock:
            return any(s == service for s, _ in self._alive)

    def close(self) -> None:
        self._sub.undeclare()


class Transport:
    """One service's typed view of a Zenoh session."""

    def __init__(
        self,
        session: zenoh.Session,
        robot_id: str,
        metrics: ServiceMetrics | None = None,
        max_message_bytes: int = codec.DEFAULT_MAX_BYTES,
        rpc_workers: int = 4,
    ) -> None:
        self.session = session
        self.robot_id = robot_id
        self.metrics = metrics
        self.max_message_bytes = max_message_bytes
        self._declared: list[Any] = []
        self._latched: dict[str, bytes] = {}
        self._pool = ThreadPoolExecutor(max_workers=rpc_workers, thread_name_prefix="sage-rpc")

    def key(self, suffix: str) -> str:
        return f"sage/{self.robot_id}/{suffix}"

    def for_robot(self, robot_id: str) -> Transport:
        """This transport under ``sage/<robot_id>/`` keys, for a service that serves several robots (the
        fleet memory): the same session, workers, metrics and list of declarations, so closing either
        undeclares what both declared."""
        view = copy.copy(self)
        view.robot_id = robot_id
        return view

    def _keep(self, entity: Any) -> Any:
        self._declared.append(entity)
        return entity

    def _reject(self, key: str, error: SageError) -> None:
        """Count and log a refused message or request; "not now" answers (3xx and up) are not rejections."""
        if error.code >= ErrorCode.NOT_READY:
            log.debug("request on %s answered %s", key, error)
            return
        if self.metrics is not None:
            self.metrics.message_rejected(key, error.reason)
        log.warning("rejected a message on %s: %s", key, error)

    # -- publish / subscribe ---------------------------------------------------------------------------
    def publisher(self, suffix: str, latched: bool = False) -> Callable[[Message], None]:
        """A function that publishes messages on ``suffix``; ``latched`` also answers late joiners' gets."""
        key = self.key(suffix)
        pub = self._keep(self.session.declare_publisher(key))
        if latched:
            self._keep(self.session.declare_queryable(key, lambda q: self._answer_latched(key, q)))

        def put(message: Message) -> None:
            payload = codec.encode(message)
            if latched:
                self._latched[key] = payload
            pub.put(payload)

        return put

    def _answer_latched(self, key: str, query: zenoh.Query) -> None:
        payload = self._latched.get(key)
        if payload is not None:
            query.reply(key, payload)

    def subscribe(
        self,
        suffix: str,
        schema: type[M],
        callback: Callable[[M], None],
        fetch_latched: bool = False,
        robot: str | None = None,
    ) -> None:
        """Call ``callback`` with each valid ``schema`` message on ``suffix`` (any robot-relative key).

        ``robot="*"`` reads ``suffix`` of every robot (fleet inputs): a message whose ``header.robot_id``
        is not the robot of the key it came on is refused and counted, so a robot cannot speak for another.
        """
        key = self.key(suffix) if robot is None else f"sage/{robot}/{suffix}"

        def on_sample(sample: zenoh.Sample) -> None:
            on_payload(sample.payload.to_bytes(), str(sample.key_expr).split("/")[1])

        def on_payload(payload: bytes, sender: str | None = None) -> None:
            if self.metrics is not None:
                self.metrics.observe_message_bytes(key, len(payload))
            try:
                message = codec.decode(payload, schema, self.max_message_bytes)
            except CodecError as exc:
                self._reject(key, exc)
                return
            said = getattr(getattr(message, "header", None), "robot_id", None)
            if robot is not None and sender is not None and said != sender:
                self._reject(
                    key, SageError(ErrorCode.BAD_REQUEST, f"header robot {said!r} on {sender}'s key")
                )
                return
            if self.metrics is not None:
                self.metrics.message_received(key)
            try:
                callback(message)
            except SageError as exc:
                self._reject(key, exc)
            except Exception:
                log.exception("handler for %s failed", key)

        self._keep(self.session.declare_subscriber(key, on_sample))
        if fetch_latched:
            for reply in self.session.get(key, timeout=1.0):
                if reply.ok is not None:
                    on_payload(reply.ok.payload.to_bytes())

    def latest(self, suffix: str, schema: type[M], fetch_latched: bool = False) -> LatestSubscriber[M]:
        """Subscribe keeping only the newest message (heavy streams)."""
        holder: LatestSubscriber[M] = LatestSubscriber(suffix, self.metrics)
        self.subscribe(suffix, schema, holder.offer, fetch_latched=fetch_latched)
        return holder

    # -- RPC -------------------------------------------------------------------------------------------
    def serve(self, suffix: str, request_schema: type[M], handler: Callable[[M], Message]) -> None:
        """Answer requests on ``suffix``; a handler's SageError becomes an error reply with its code.

        Handlers run on a worker pool, not on Zenoh's threads, so a long request (navigation) does not
        stall the session.
        """
        key = self.key(suffix)
        self._keep(
            self.session.declare_queryable(
                key, lambda q: self._pool.submit(self._handle, key, q, request_schema, handler)
            )
        )

    def _handle(self, key: str, query: zenoh.Query, schema: type[M], handler: Callable[[M], Message]) -> None:
        try:
            try:
                if query.payload is None:
                    raise CodecError(ErrorCode.MALFORMED, f"request on {key} has no payload")
                request = codec.decode(query.payload.to_bytes(), schema, self.max_message_bytes)
                if self.metrics is not None:
                    self.metrics.message_received(key)
                reply = handler(request)
                query.reply(key, codec.encode(reply))
            except SageError as exc:
                self._reject(key, exc)
                query.reply_err(codec.encode(error_reply(exc)))
            except Exception as exc:
                log.exception("request handler for %s failed", key)
                failure = SageError(ErrorCode.FAILED, f"{type(exc).__name__}: {exc}")
                query.reply_err(codec.encode(error_reply(failure)))
        finally:
            query.drop()

    def call(self, suffix: str, request: Message, response_schema: type[R], timeout_s: float = 5.0) -> R:
        """Send a request and return the first reply; RpcError on an error reply, timeout or no server."""
        key = self.key(suffix)
        replies = self.session.get(key, payload=codec.encode(request), timeout=timeout_s)
        for reply in replies:
            if reply.ok is not None:
                try:
                    return codec.decode(reply.ok.payload.to_bytes(), response_schema, self.max_message_bytes)
                except CodecError as exc:
                    raise RpcError(exc.code, f"reply from {key}: {exc.message}") from exc
            if reply.err is None:
                continue
            raw = reply.err.payload.to_bytes()
            try:
                err = codec.decode(raw, ErrorReply)
            except CodecError as exc:
                if (
                    "timeout" in raw.decode("utf-8", "replace").lower()
                ):  # Zenoh's own reply to a late queryable
                    raise RpcError(
                        ErrorCode.TIMEOUT, f"{key} did not answer within {timeout_s:.1f} s"
                    ) from exc
                raise RpcError(
                    ErrorCode.MALFORMED, f"unreadable error reply from {key}: {exc.message}"
                ) from exc
            known = err.code in {int(c) for c in ErrorCode}
            raise RpcError(ErrorCode(err.code) if known else ErrorCode.FAILED, err.message)
        raise RpcError(
            ErrorCode.UNAVAILABLE, f"no reply from {key} within {timeout_s:.1f} s: is the service running?"
        )

    def workers_responsive(self, timeout_s: float) -> bool:
        """Whether the request workers (which answer health queries too) run a no-op within ``timeout_s``."""
        try:
            self._pool.submit(lambda: None).result(timeout=timeout_s)
        except (TimeoutError, RuntimeError):  # RuntimeError: the pool is shut down
            return False
        return True

    # -- presence --------------------------------------------------------------------------------------
    def declare_alive(self, service: str, instance: str) -> zenoh.LivelinessToken:
        return self._keep(self.session.liveliness().declare_token(self.key(f"alive/{service}/{instance}")))

    def presence(self) -> PresenceTracker:
        return PresenceTracker(self.session, self.robot_id)

    def close(self) -> None:
        """Undeclare everything this transport declared (the session stays open), then stop the workers,
        so no request arrives for a pool that is gone."""
        for entity in reversed(self._declared):
            try:
                entity.undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclare failed: %s", exc)
        self._declared.clear()
        self._pool.shutdown(wait=False, cancel_futures=True)
