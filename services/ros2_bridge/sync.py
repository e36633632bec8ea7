"""Approximate time synchronisation of colour, depth and camera info (message_filters' purpose).

Each stream keeps its newest ``queue_size`` messages sorted by stamp. The oldest colour image is
matched with the depth image (and any other partner stream: a simulator's instance ids and labels)
nearest in stamp if they are at most ``slop_s`` apart, and with the
camera info nearest in stamp within the slop, else the newest one (intrinsics rarely change, and
many drivers publish camera info less often than images). Messages that can no longer be matched are
dropped and counted by stream and reason: a depth image older than every colour image by more than
the slop, a colour image once a depth image newer than it by more than the slop has arrived (stamps
arrive in order per stream), and the oldest message of a full queue.
"""

from __future__ import annotations

import bisect
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass(order=True)
class Stamped:
    """A ROS message with its header stamp (seconds) and when it arrived (monotonic seconds)."""

    stamp_s: float
    received_s: float = field(compare=False)
    msg: Any = field(compare=False)


@dataclass(frozen=True)
class Matched:
    """A colour image, its partners (depth, and instance ids and labels when asked for) and camera info,
    stamped by the colour image."""

    color: Stamped
    partners: dict[str, Stamped]
    info: Stamped

    @property
    def stamp_s(self) -> float:
        return self.color.stamp_s


class FrameSync:
    """Matches colour, its partner streams and camera info by stamp; thread-safety is the caller's."""

    def __init__(
        self,
        slop_s: float,
        queue_size: int,
        on_drop: Callable[[str, str], None] | None = None,
        partners: tuple[str, ...] = ("depth",),
    ) -> None:
        self.slop_s = slop_s
        self.queue_size = queue_size
        self._on_drop = on_drop
        self._partners = partners
        self._queues: dict[str, list[Stamped]] = {s: [] for s in ("color", "camera_info", *partners)}
        self.dropped: Counter[tuple[str, str]] = Counter()

    def add(self, stream: str, item: Stamped) -> None:
        """Queue a message of ``color``, ``camera_info`` or a partner stream."""
        queue = self._queues[stream]
        bisect.insort(queue, item)
        if len(queue) > self.queue_size:
            queue.pop(0)
            if stream != "camera_info":  # camera info is reused, not consumed: its eviction loses nothing
                self._drop(stream, "queue_full")

    def _drop(self, stream: str, reason: str) -> None:
        self.dropped[stream, reason] += 1
        if self._on_drop is not None:
            self._on_drop(stream, reason)

    def pop_matched(self) -> list[Matched]:
        """Every set that can be matched now, oldest first; unmatchable messages are dropped."""
        colors, infos = self._queues["color"], self._queues["camera_info"]
        out = []
        while colors and infos:
            color = colors[0]
            found: dict[str, int] = {}
            hopeless = False
            for stream in self._partners:
                index = self._nearest(stream, color.stamp_s)
                if index is not None:
                    found[stream] = index
                elif self._queues[stream] and self._queues[stream][-1].stamp_s > color.stamp_s + self.slop_s:
                    hopeless = True  # every later message is newer still: this colour has no partner
            if hopeless:
                colors.pop(0)
                self._drop("color", "unmatched")
                continue
            if len(found) < len(self._partners):
                break  # a partner may still come
            partners = {}
            for stream, index in found.items():
                queue = self._queues[stream]
                for _ in range(index):
                    queue.pop(0)
                    self._drop(stream, "unmatched")
                partners[stream] = queue.pop(0)
            out.append(Matched(colors.pop(0), partners, self._info_for(color.stamp_s)))
        return out

    def _nearest(self, stream: str, stamp_s: float) -> int | None:
        """Index of the message of ``stream`` nearest ``stamp_s`` within the slop; older ones that can
        match no colour any more are dropped first."""
        queue = self._queues[stream]
        while queue and queue[0].stamp_s < stamp_s - self.slop_s:
            queue.pop(0)
            self._drop(stream, "unmatched")
        if not queue:
            return None
        best = min(range(len(queue)), key=lambda i: abs(queue[i].stamp_s - stamp_s))
        return best if abs(queue[best].stamp_s - stamp_s) <= self.slop_s else None

    def _info_for(self, stamp_s: float) -> Stamped:
        infos = self._queues["camera_info"]
        nearest = min(infos, key=lambda item: abs(item.stamp_s - stamp_s))
        return nearest if abs(nearest.stamp_s - stamp_s) <= self.slop_s else infos[-1]
