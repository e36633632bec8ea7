"""The coordinator adapter's fleet link: claims and finds over Zenoh (``coordinator.fleet.enabled``).

Reads every robot's ``fleet/claim`` and ``fleet/found`` (manifest inputs marked ``fleet``: the transport
refuses a message whose header names another robot than its key), follows the liveliness tokens of
every robot's coordinator (``sage/*/alive/coordinator/*``: a robot whose coordinator is gone loses its
claim at once), and sends this robot's claim and finds as the core says (:mod:`.fleet`). Everything
that touches the core runs under the adapter's lock; times are the adapter's sim-time ``now``.
"""

from __future__ import annotations

import logging
import threading
from collections import defaultdict
from collections.abc import Callable

import zenoh

from sage.common.errors import ErrorCode, SageError
from sage.common.ports import Ports
from sage.common.schemas import FleetClaim, FleetFound, Header

from .core import CoordinatorCore

log = logging.getLogger(__name__)

COORDINATOR_TOKENS = "sage/*/alive/coordinator/*"


class FleetLink:
    """Claims and finds between this robot's coordinator core and the fleet's."""

    def __init__(
        self,
        core: CoordinatorCore,
        ports: Ports,
        session: zenoh.Session,
        lock: threading.RLock,
        header: Callable[[], Header],
        now_s: Callable[[], float],
    ) -> None:
        self.core, self._lock, self._header, self._now_s = core, lock, header, now_s
        self.config = core.config.fleet
        self._instances: dict[str, set[str]] = defaultdict(set)
        ports.subscribe("fleet_claims", self._on_claim)
        ports.subscribe("fleet_found", self._on_found)
        self._pub_claim = ports.publisher("claim")
        self._pub_found = ports.publisher("found")
        self._tokens = session.liveliness().declare_subscriber(
            COORDINATOR_TOKENS, self._on_token, history=True
        )

    def close(self) -> None:
        self._tokens.undeclare()

    def _check_frame(self, header: Header) -> None:
        if header.frame_id != self.config.frame_id:
            raise SageError(
                ErrorCode.BAD_REQUEST,
                f"fleet message from {header.robot_id} in frame {header.frame_id!r}; this fleet's common "
                f"frame is {self.config.frame_id!r} (coordinator.fleet.frame_id)",
            )

    def _on_claim(self, msg: FleetClaim) -> None:
        self._check_frame(msg.header)
        with self._lock:
            heard = self.core.fleet.table.hear(
                msg.header.robot_id, msg.task_id, msg.position, msg.since_s, msg.ttl_s, self._now_s()
            )
        if heard:
            log.debug("claim of %s: %s", msg.header.robot_id, msg.position)

    def _on_found(self, msg: FleetFound) -> None:
        self._check_frame(msg.header)
        with self._lock:
            ended = self.core.on_fleet_found(msg.header.robot_id, msg.prompt, msg.position, self._now_s())
        if ended:
            log.info("search for %r ended: found by robot %s", msg.prompt, msg.header.robot_id)

    def _on_token(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        robot, instance = parts[1], parts[-1]
        with self._lock:
            if sample.kind == zenoh.SampleKind.PUT:
                self._instances[robot].add(instance)
                return
            self._instances[robot].discard(instance)
            if self._instances[robot] or robot == self.core.fleet.table.robot_id:
                return
            self.core.fleet.table.robot_gone(robot)
        log.info("coordinator of %s is gone: its claim is dropped", robot)

    def after_tick(self) -> None:
        """Send what the core's last tick decided: a new, renewed or released claim, a confirmed target.

        Called under the lock before the tick's commands are dispatched, so a claim precedes its goto.
        """
        claim = self.core.fleet_claim(self._now_s())
        header = self._header().model_copy(update={"frame_id": self.config.frame_id})
        if claim is not None:
            self._pub_claim(
                FleetClaim(
                    header=header,
                    task_id=claim.task_id,
                    prompt=claim.prompt,
                    position=claim.position,
                    source="memory" if claim.source == "memory" else "frontier",
                    since_s=claim.since_s,
                    ttl_s=claim.ttl_s,
                )
            )
        found = self.core.take_found()
        if found is not None:
            self._pub_found(
                FleetFound(header=header, task_id=found.task_id, prompt=found.prompt, position=found.position)
            )
