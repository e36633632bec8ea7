"""Service runtime: lifecycle, fixed-rate loops, liveliness, health and metrics.

A service is configured (session, transport, metrics endpoint, the adapter's declarations), activated
(liveliness token, loops started), deactivated (loops stopped, token withdrawn) and cleaned up
(everything undeclared, session closed), like a Nav2 lifecycle node. ``run()`` drives the whole cycle
and turns SIGINT and SIGTERM into a clean shutdown.

An adapter declares its ports by name through :attr:`Service.ports`, with keys and message types from
the ``manifest.yaml`` beside it (:mod:`sage.common.ports`). The runtime itself declares what every
service has and no manifest lists: the health queryable ``health/<service>/<instance>`` (``sage.Empty``
to ``sage.ServiceHealth``, what ``sage ping`` asks) and the liveliness token
``alive/<service>/<instance>``, both under each robot of :meth:`Service.served_robots` (a fleet memory
serves several, so every robot's coordinator and ``sage ping`` see it).

Liveliness means "working", not just "connected": a watchdog in :meth:`Service.run` withdraws the
token while any loop has finished no iteration, or the request workers (which answer health) have run
nothing, for ``stall_after_s``, and declares it again once they recover. A frozen process (SIGSTOP)
cannot withdraw anything; its router drops it after ``zenoh.lease_s`` of silence, tokens included.
"""

from __future__ import annotations

import logging
import signal
import threading
import time
from collections.abc import Callable
from typing import ClassVar, Generic, TypeVar

import zenoh

from sage.common.config import ServiceSettings
from sage.common.manifest import Manifest, load_manifest
from sage.common.metrics import ServiceMetrics
from sage.common.ports import Ports
from sage.common.schemas import Empty, ServiceHealth
from sage.common.transport import Transport, open_session

log = logging.getLogger(__name__)

C = TypeVar("C", bound=ServiceSettings)


class RateLoop:
    """Calls ``fn`` every ``1 / rate_hz`` seconds on its own thread; counts iterations and overruns.

    An iteration that ends after the next deadline is an overrun: the loop then starts again from now
    instead of bursting to catch up, so a slow stage lowers the rate instead of piling up work.
    """

    def __init__(self, name: str, rate_hz: float, fn: Callable[[], None], metrics: ServiceMetrics) -> None:
        if rate_hz <= 0:
            raise ValueError(f"loop {name}: rate_hz must be positive, got {rate_hz}")
        self.name = name
        self.period_s = 1.0 / rate_hz
        self._fn = fn
        self._metrics = metrics
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"loop-{name}", daemon=True)
        self.iterations = 0
        self.overruns = 0
        self._rate_hz = 0.0
        self._last_start: float | None = None
        self.progress_s = time.monotonic()
        """When the loop last started or finished an iteration (monotonic seconds)."""

    @property
    def measured_rate_hz(self) -> float:
        """Exponentially smoothed iteration rate."""
        return self._rate_hz

    def start(self) -> None:
        self.progress_s = time.monotonic()
        self._thread.start()

    def stalled(self, now_s: float, after_s: float) -> bool:
        """Whether no iteration finished for ``after_s`` (or two periods of a slower loop)."""
        return now_s - self.progress_s > max(after_s, 2 * self.period_s)

    def stop(self, timeout_s: float = 5.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)

    def _run(self) -> None:
        deadline = time.monotonic()
        while not self._stop.is_set():
            start = time.monotonic()
            if self._last_start is not None:
                rate = 1.0 / max(start - self._last_start, 1e-6)
                self._rate_hz = rate if self._rate_hz == 0.0 else 0.8 * self._rate_hz + 0.2 * rate
            self._last_start = start
            try:
                self._fn()
            except Exception:
                log.exception("loop %s iteration failed", self.name)
            deadline += self.period_s
            now = time.monotonic()
            overrun = now > deadline
            if overrun:
                deadline = now
                self.overruns += 1
            self.iterations += 1
            self.progress_s = now
            self._metrics.loop_iteration(self.name, overrun)
            self._stop.wait(max(0.0, deadline - now))


class Service(Generic[C]):
    """Base of every SAGE service; subclasses implement the ``on_*`` hooks."""

    name: ClassVar[str] = "service"
    config_model: ClassVar[type[ServiceSettings]] = ServiceSettings

    def __init__(self, config: C) -> None:
        self.config = config
        self.metrics = ServiceMetrics(self.name, config.instance)
        self.state = "unconfigured"
        self.session: zenoh.Session | None = None
        self._transport: Transport | None = None
        self._ports: Ports | None = None
        self._loops: list[RateLoop] = []
        self._tokens: list[zenoh.LivelinessToken] = []
        self._started = time.monotonic()
        self._stop = threading.Event()
        self._workers_progress_s = time.monotonic()
        self.metrics_port = 0

    @property
    def transport(self) -> Transport:
        if self._transport is None:
            raise RuntimeError(f"{self.name} is not configured")
        return self._transport

    @classmethod
    def manifest(cls) -> Manifest:
        """The manifest shipped beside the adapter that names this service (a subclass keeps it)."""
        owner = next(c for c in cls.__mro__ if "name" in vars(c))
        manifest = load_manifest(owner.__module__.rpartition(".")[0])
        if manifest.service != cls.name:
            raise ValueError(
                f"the manifest beside {owner.__qualname__} is {manifest.service!r}'s, not {cls.name!r}'s"
            )
        return manifest

    @property
    def ports(self) -> Ports:
        """This service's ports by manifest name, on its transport (available once configuring)."""
        if self._ports is None:
            self._ports = Ports(self.transport, self.manifest())
        return self._ports

    # -- hooks -----------------------------------------------------------------------------------------
    def on_configure(self) -> None:
        """Build the core, declare subscribers, publishers and queryables."""

    def on_activate(self) -> None:
        """Start loops with :meth:`add_loop`."""

    def on_deactivate(self) -> None:
        """Stop anything the service started itself."""

    def health_detail(self) -> dict[str, object]:
        """Extra facts for ``sage ping``."""
        return {}

    def served_robots(self) -> tuple[str, ...]:
        """The robots whose ``health/`` and ``alive/`` keys this service answers on (its own robot); read
        from the config alone, before :meth:`on_configure`."""
        return (self.config.robot_id,)

    def _declare_alive(self) -> None:
        transport = self.transport
        self._tokens = [
            transport.for_robot(robot).declare_alive(self.name, self.config.instance)
            for robot in self.served_robots()
        ]

    def _withdraw_alive(self) -> None:
        for token in self._tokens:
            token.undeclare()
        self._tokens = []

    # -- lifecycle -------------------------------------------------------------------------------------
    def configure(self) -> None:
        self.metrics_port = self.metrics.serve(self.config.metrics_port, self.config.metrics_host)
        self.session = open_session(self.config.zenoh)
        self._transport = Transport(
            self.session, self.config.robot_id, self.metrics, self.config.max_message_bytes
        )
        for robot in self.served_robots():
            self.transport.for_robot(robot).serve(
                f"health/{self.name}/{self.config.instance}", Empty, lambda _: self.health()
            )
        self.on_configure()
        self.state = "inactive"
        log.info("%s/%s configured", self.name, self.config.instance)

    def activate(self) -> None:
        self.on_activate()
        for loop in self._loops:
            loop.start()
        self._declare_alive()
        self.metrics.set_up(True)
        self.state = "active"
        log.info("%s/%s active", self.name, self.config.instance)

    def deactivate(self) -> None:
        self._withdraw_alive()
        for loop in self._loops:
            loop.stop()
        self._loops.clear()
        self.on_deactivate()
        self.metrics.set_up(False)
        self.state = "inactive"

    def cleanup(self) -> None:
        self._ports = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        if self.session is not None:
            self.session.close()
            self.session = None
        self.metrics.close()
        self.state = "finalized"

    def add_loop(self, name: str, rate_hz: float, fn: Callable[[], None]) -> RateLoop:
        loop = RateLoop(name, rate_hz, fn, self.metrics)
        self._loops.append(loop)
        return loop

    def health(self) -> ServiceHealth:
        configuring = self.state == "unconfigured"  # asked while the adapter still builds its core
        if not configuring:  # (and may be importing torch: no second import from this thread)
            self.metrics.update_gpu_memory()
        return ServiceHealth(
            service=self.name,
            instance=self.config.instance,
            state=self.state,
            uptime_s=time.monotonic() - self._started,
            loop_rates_hz={loop.name: round(loop.measured_rate_hz, 3) for loop in self._loops},
            metrics_port=self.metrics_port,
            detail={} if configuring else self.health_detail(),
        )

    def stalled(self) -> list[str]:
        """What makes no progress: the names of stalled loops, and ``requests`` for the workers."""
        after = self.config.stall_after_s
        now = time.monotonic()
        stuck = [loop.name for loop in self._loops if loop.stalled(now, after)]
        if self._transport is not None and self._transport.workers_responsive(min(after, 1.0)):
            self._workers_progress_s = time.monotonic()
        if now - self._workers_progress_s > after:
            stuck.append("requests")
        return stuck

    def _watchdog(self) -> None:
        """Withdraw the liveliness token while something is stalled; declare it again on recovery."""
        if self.state not in ("active", "stalled"):
            return
        stuck = self.stalled()
        if stuck and self._tokens:
            self._withdraw_alive()
            self.state = "stalled"
            self.metrics.set_up(False)
            log.error(
                "%s/%s: %s made no progress for %.0f s; liveliness withdrawn",
                self.name,
                self.config.instance,
                ", ".join(stuck),
                self.config.stall_after_s,
            )
        elif not stuck and not self._tokens:
            self._declare_alive()
            self.state = "active"
            self.metrics.set_up(True)
            log.warning("%s/%s recovered; liveliness declared again", self.name, self.config.instance)

    def request_stop(self) -> None:
        self._stop.set()

    @property
    def stopping(self) -> bool:
        """True once shutdown began: long request handlers should wrap up and reply."""
        return self._stop.is_set()

    def run(self, stop_after_s: float | None = None) -> None:
        """Configure, activate, serve until SIGINT/SIGTERM (or ``stop_after_s``), then shut down cleanly."""
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self._stop.set())
        try:
            self.configure()
            self.activate()
            while not self._stop.wait(1.0):
                self.metrics.update_gpu_memory()
                self._watchdog()
                if stop_after_s is not None and time.monotonic() - self._started > stop_after_s:
                    break
        finally:
            self._stop.set()
            log.info("%s/%s shutting down", self.name, self.config.instance)
            if self.state in ("active", "stalled"):
                self.deactivate()
            self.cleanup()
