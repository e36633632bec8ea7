"""Sharing a stream between replicas of one service without coordination messages.

Every replica follows the liveliness tokens of its service (``sage/<robot>/alive/<service>/*``), sorts
the live instance names and takes its index ``i`` among ``n``; it then handles only the frames whose
sequence number satisfies ``seq % n == i``. All replicas see the same tokens, so in steady state every
frame has exactly one owner and none is processed twice. While membership changes (a replica starting
or dying) the views may briefly differ; at worst a frame is skipped or handled twice during that
moment. ``docker compose up --scale detector=2`` needs nothing more.
"""

from __future__ import annotations

from sage.common.transport import PresenceTracker


class ReplicaPartition:
    """Which share of a sequence-numbered stream this replica owns."""

    def __init__(self, presence: PresenceTracker, service: str, instance: str) -> None:
        self._presence = presence
        self._service = service
        self._instance = instance

    def share(self) -> tuple[int, int]:
        """(index, count) of this replica among the live ones; (0, 1) before it sees itself."""
        names = sorted(p.instance for p in self._presence.alive() if p.service == self._service)
        if self._instance not in names:
            return 0, 1
        return names.index(self._instance), len(names)

    def owner_share(self, seq: int) -> tuple[int, int] | None:
        """The (index, count) under which this replica owns frame ``seq`` now; None if it does not."""
        index, count = self.share()
        return (index, count) if seq % count == index else None
