"""A ROS 2 node over Zenoh: publishers, subscribers, service servers and clients, no ROS installation.

Under ``rmw_zenoh`` the node behaves as rmw_zenoh_cpp does on the wire: a liveliness token per node and
endpoint (so ``ros2 node list`` / ``ros2 topic info`` on the robot see it), the 33-byte attachment on
every sample, query and reply, service queryables declared complete and queried with ``ALL_COMPLETE``,
and Zenoh's advanced publisher/subscriber for TRANSIENT_LOCAL topics (rmw_zenoh and the ros2dds bridge
both serve late joiners from an advanced publisher's cache). Under ``ros2dds`` it only puts, subscribes,
queries and answers on the bridge's keys.

Every payload received is decoded strictly (:func:`sage.common.ros2.types.deserialize`); a bad one is
counted, logged and handed to ``on_error``; nothing raises into Zenoh's threads. Service handlers run on
a worker pool, so a slow handler does not stall the session.
"""

from __future__ import annotations

import hashlib
import itertools
import logging
import re
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import zenoh
import zenoh.ext

from sage.common.bounded_text import truncate
from sage.common.ros2.keys import (
    SERVICE_QOS,
    Attachment,
    EntityKind,
    KeyConvention,
    Qos,
    liveliness_token,
    normalize_namespace,
)
from sage.common.ros2.types import Ros2DecodeError, deserialize, is_message, is_service, serialize

log = logging.getLogger(__name__)

_NODE_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ids = itertools.count()  # rmw_zenoh numbers nodes and entities per context; a process is our context


class Ros2ServiceError(RuntimeError):
    """A service answered with an error reply instead of a response."""


@dataclass
class EndpointStats:
    """What one subscriber or service server has seen: accepted and refused payloads."""

    received: int = 0
    rejected: int = 0
    last_error: str = ""
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def accept(self) -> None:
        with self._lock:
            self.received += 1

    def reject(self, reason: str) -> None:
        with self._lock:
            self.rejected += 1
            self.last_error = reason


class Ros2Publisher:
    """Publishes one topic; under rmw_zenoh each sample carries a sequence number, timestamp and GID."""

    def __init__(self, node: Ros2Node, topic: str, typename: str, qos: Qos) -> None:
        self.topic = node.convention.qualified(topic)
        self.typename = typename
        self.key = node.convention.topic_key(topic, typename)
        self._attach = node.convention.announces
        self.gid = node.announce("MP", self.topic, typename, qos)
        if qos.transient_local:
            self._pub: Any = zenoh.ext.declare_advanced_publisher(
                node.session,
                self.key,
                cache=zenoh.ext.CacheConfig(max_samples=max(1, qos.depth)),
                publisher_detection=True,
            )
        else:
            self._pub = node.session.declare_publisher(self.key)
        node.keep(self._pub)
        self._sequence = itertools.count(1)
        self._lock = threading.Lock()

    def publish(self, msg: object) -> None:
        payload = serialize(msg, self.typename)
        with self._lock:
            if self._attach:
                attachment = Attachment(next(self._sequence), time.time_ns(), self.gid).encode()
                self._pub.put(payload, attachment=attachment)
            else:
                self._pub.put(payload)


@dataclass
class Responder:
    """Answers one service request, now or later, from any thread, exactly once."""

    _query: zenoh.Query
    _typename: str
    _attachment: bytes | None
    _done: bool = False
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def reply(self, response: object) -> None:
        payload = serialize(response, self._typename)
        with self._lock:
            if self._done:
                return
            self._done = True
            try:
                self._query.reply(self._query.key_expr, payload, attachment=self._attachment)
            except zenoh.ZError as exc:  # the querier gave up (timeout) or the session closed
                log.debug("reply on %s not sent: %s", self._query.key_expr, exc)
            finally:
                self._query.drop()

    def fail(self, reason: str) -> None:
        with self._lock:
            if self._done:
                return
            self._done = True
            try:
                self._query.reply_err(truncate(reason).encode())
            except zenoh.ZError as exc:
                log.debug("error reply on %s not sent: %s", self._query.key_expr, exc)
            finally:
                self._query.drop()


class Ros2Node:
    """One ROS 2 node on a Zenoh session (the session is the caller's; :meth:`close` leaves it open)."""

    def __init__(
        self,
        session: zenoh.Session,
        convention: KeyConvention,
        name: str,
        namespace: str | None = None,
        max_message_bytes: int = 64 * 1024 * 1024,
        workers: int = 8,
    ) -> None:
        """``namespace`` is the convention's (relative names resolve against it there); giving another
        one is refused rather than silently announcing the node somewhere its topics are not."""
        if not _NODE_NAME.match(name):
            raise ValueError(f"node name {name!r} is not a ROS node name (letters, digits, '_')")
        if namespace is not None and normalize_namespace(namespace) != convention.namespace:
            raise ValueError(
                f"node namespace {namespace!r} differs from the key convention's {convention.namespace!r}; "
                "set it once, in convention(..., namespace=...)"
            )
        self.session = session
        self.convention = convention
        self.name = name
        self.namespace = convention.namespace
        self.max_message_bytes = max_message_bytes
        self.zid = str(session.zid())
        self.node_id = next(_ids)
        self._declared: list[Any] = []
        self._lock = threading.Lock()
        self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix=f"ros2-{name}")
        self.stats: dict[str, EndpointStats] = {}
        self._clients: set[str] = set()
        self._calls = itertools.count(1)
        self.gid = self.announce("NN", None, None, None)

    # -- bookkeeping --------------------------------------------------------------------------------------
    def keep(self, entity: Any) -> Any:
        with self._lock:
            self._declared.append(entity)
        return entity

    def announce(self, kind: EntityKind, name: str | None, typename: str | None, qos: Qos | None) -> bytes:
        """Declare rmw_zenoh's liveliness token for an entity (nothing under ros2dds); its 16-byte GID.

        rmw_zenoh derives a GID from the token with XXH3-128; ours is BLAKE2b-128 of the same string:
        equally unique and stable, and only ever compared for equality.
        """
        token = liveliness_token(
            domain_id=self.convention.domain_id,
            zid=self.zid,
            node_id=self.node_id,
            entity_id=next(_ids),
            kind=kind,
            node_namespace=self.namespace,
            node_name=self.name,
            name=name,
            typename=typename,
            qos=qos,
        )
        if self.convention.announces:
            self.keep(self.session.liveliness().declare_token(token))
        return hashlib.blake2b(token.encode(), digest_size=16).digest()

    def _stats(self, key: str) -> EndpointStats:
        with self._lock:
            return self.stats.setdefault(key, EndpointStats())

    @staticmethod
    def _report(
        stats: EndpointStats, where: str, reason: str, on_error: Callable[[str], None] | None
    ) -> None:
        stats.reject(reason)
        log.warning("rejected a ROS 2 payload on %s: %s", where, reason)
        if on_error is not None:
            try:
                on_error(reason)
            except Exception:
                log.exception("on_error for %s failed", where)

    # -- topics --------------------------------------------------------------------------------------------
    def publisher(self, topic: str, typename: str, qos: Qos | None = None) -> Ros2Publisher:
        if not is_message(typename):
            raise ValueError(f"{typename!r} is not a message type of the project type store")
        return Ros2Publisher(self, topic, typename, qos or Qos())

    def subscribe(
        self,
        topic: str,
        typename: str,
        callback: Callable[[Any], None],
        on_error: Callable[[str], None] | None = None,
        qos: Qos | None = None,
    ) -> EndpointStats:
        """Call ``callback(msg)`` with each valid ``typename`` message on ``topic``; its counters.

        A payload that does not decode goes to ``on_error(reason)`` and is counted; an exception in
        ``callback`` is logged and counted the same way. TRANSIENT_LOCAL (``qos``) also fetches what
        publishers cached before this subscriber existed (``/tf_static``, ``/map``).
        """
        if not is_message(typename):
            raise ValueError(f"{typename!r} is not a message type of the project type store")
        qos = qos or Qos()
        selector = self.convention.topic_selector(topic, typename)
        stats = self._stats(selector)
        self.announce("MS", self.convention.qualified(topic), typename, qos)

        def on_sample(sample: zenoh.Sample) -> None:
            try:
                msg = deserialize(sample.payload.to_bytes(), typename, self.max_message_bytes)
            except Ros2DecodeError as exc:
                self._report(stats, selector, str(exc), on_error)
                return
            stats.accept()
            try:
                callback(msg)
            except Exception as exc:
                log.exception("callback for %s failed", selector)
                self._report(stats, selector, f"callback failed: {type(exc).__name__}: {exc}", on_error)

        if qos.transient_local:
            history = zenoh.ext.HistoryConfig(detect_late_publishers=True, max_samples=max(1, qos.depth))
            self.keep(
                zenoh.ext.declare_advanced_subscriber(self.session, selector, on_sample, history=history)
            )
        else:
            self.keep(self.session.declare_subscriber(selector, on_sample))
        return stats

    # -- services ------------------------------------------------------------------------------------------
    def serve_deferred(
        self,
        service: str,
        srvtype: str,
        handler: Callable[[Any, Responder], None],
        on_error: Callable[[str], None] | None = None,
    ) -> EndpointStats:
        """Answer ``service`` requests with ``handler(request, responder)``, which may reply later.

        For requests whose answer waits on something else (an action's ``get_result`` replies when the
        goal ends) without holding a worker. The handler runs on the node's worker pool.
        """
        if not is_service(srvtype):
            raise ValueError(f"{srvtype!r} is not a service type of the project type store")
        key = self.convention.service_key(service, srvtype)
        stats = self._stats(key)
        self.announce("SS", self.convention.qualified(service), srvtype, SERVICE_QOS)
        request_type, response_type = f"{srvtype}_Request", f"{srvtype}_Response"

        def handle(query: zenoh.Query) -> None:
            attachment: bytes | None = None
            responder: Responder | None = None
            try:
                if self.convention.announces:
                    raw = query.attachment.to_bytes() if query.attachment is not None else b""
                    request_info = Attachment.decode(raw)
                    attachment = Attachment(
                        request_info.sequence_number, time.time_ns(), request_info.gid
                    ).encode()
                responder = Responder(query, response_type, attachment)
                if query.payload is None:
                    raise Ros2DecodeError(f"{request_type}: request has no payload")
                request = deserialize(query.payload.to_bytes(), request_type, self.max_message_bytes)
            except (Ros2DecodeError, ValueError) as exc:
                self._report(stats, key, str(exc), on_error)
                (responder or Responder(query, response_type, None)).fail(str(exc))
                return
            stats.accept()
            try:
                handler(request, responder)
            except Exception as exc:
                log.exception("service handler for %s failed", key)
                responder.fail(f"{type(exc).__name__}: {exc}")

        self.keep(self.session.declare_queryable(key, lambda q: self._pool.submit(handle, q), complete=True))
        return stats

    def serve(
        self,
        service: str,
        srvtype: str,
        handler: Callable[[Any], Any],
        on_error: Callable[[str], None] | None = None,
    ) -> EndpointStats:
        """Answer ``service`` requests with ``handler(request) -> response`` (on the worker pool)."""
        return self.serve_deferred(service, srvtype, lambda req, res: res.reply(handler(req)), on_error)

    def call(self, service: str, srvtype: str, request: object, timeout_s: float = 5.0) -> Any:
        """The response to ``request``; TimeoutError without one in time, Ros2ServiceError on an error
        reply, Ros2DecodeError on a response that does not decode."""
        if not is_service(srvtype):
            raise ValueError(f"{srvtype!r} is not a service type of the project type store")
        key = self.convention.service_key(service, srvtype)
        payload = serialize(request, f"{srvtype}_Request")
        with self._lock:
            first_call = key not in self._clients
            self._clients.add(key)
        if first_call:  # a client endpoint, announced once (rmw_zenoh ``SC``)
            self.announce("SC", self.convention.qualified(service), srvtype, SERVICE_QOS)
        options: dict[str, Any] = {}
        if self.convention.announces:
            options["target"] = zenoh.QueryTarget.ALL_COMPLETE
            options["attachment"] = Attachment(next(self._calls), time.time_ns(), self.gid).encode()
        replies = self.session.get(key, payload=payload, timeout=timeout_s, **options)
        for reply in replies:
            if reply.ok is not None:
                return deserialize(reply.ok.payload.to_bytes(), f"{srvtype}_Response", self.max_message_bytes)
            if reply.err is not None:
                text = reply.err.payload.to_bytes().decode("utf-8", "replace")
                if "timeout" in text.lower():
                    break
                raise Ros2ServiceError(f"{self.convention.qualified(service)} failed: {truncate(text)}")
        raise TimeoutError(f"no reply from {self.convention.qualified(service)} within {timeout_s:.1f} s")

    def close(self) -> None:
        """Undeclare everything this node declared, newest first, then stop its workers."""
        with self._lock:
            entities, self._declared = list(reversed(self._declared)), []
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclare failed: %s", exc)
        self._pool.shutdown(wait=False, cancel_futures=True)
