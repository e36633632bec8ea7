"""Which robots contributed to each region: a bitmask per region over a table of robot ids.

A shared memory (:mod:`.fleet`) integrates keyframes of several robots. Every region carries a uint64
bitmask of the robots whose keyframes created or fused it; bit ``i`` stands for the ``i``-th robot id
of the table, which grows as robots are first seen and travels with snapshots, so a snapshot keeps its
origins whatever order a later configuration lists the robots in. Regions of snapshots older than
version 3 have no recorded origin (mask 0).
"""

from __future__ import annotations

MAX_ORIGINS = 64
"""Robots one memory can tell apart (the bits of a uint64 mask)."""


class OriginTable:
    """Robot ids in the order they were first seen; the bit of each."""

    def __init__(self) -> None:
        self._names: list[str] = []

    @property
    def names(self) -> list[str]:
        return list(self._names)

    def bit(self, robot: str) -> int:
        """The mask bit of ``robot``, which joins the table if it is new (ValueError past 64 robots)."""
        if robot not in self._names:
            if len(self._names) >= MAX_ORIGINS:
                raise ValueError(
                    f"the memory already holds keyframes of {MAX_ORIGINS} robots; {robot!r} is one too many"
                )
            self._names.append(robot)
        return 1 << self._names.index(robot)

    def names_of(self, mask: int) -> tuple[str, ...]:
        """The robot ids whose bits are set in ``mask``, in table order."""
        return tuple(name for i, name in enumerate(self._names) if (int(mask) >> i) & 1)

    def restore(self, names: list[str]) -> None:
        if len(names) > MAX_ORIGINS or len(set(names)) != len(names):
            raise ValueError(f"origin robots must be at most {MAX_ORIGINS} distinct ids, got {names}")
        self._names = list(names)

    def clear(self) -> None:
        self._names = []
