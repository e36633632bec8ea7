"""A TF buffer: the transform tree of ``/tf`` and ``/tf_static``, looked up at a time (tf2's semantics).

Every frame has at most one parent. A static edge (``/tf_static``) holds one transform valid at all
times and never expires; a dynamic edge (``/tf``) keeps its stamped transforms for ``cache_s``
behind its newest one (tf2's 10 s), at most ``max_stamps_per_edge`` of them. A lookup of
``T_target_source`` at time ``t`` walks both frames up to their common ancestor, interpolates every
dynamic edge at ``t`` (lerp + slerp between the two stamps around it) and composes the chain.

Unlike tf2, a small extrapolation is allowed: a time up to ``extrapolation_s`` past an edge's newest
stamp (or before its oldest) uses that end stamp. Images are often stamped a few milliseconds after
the last odometry transform; waiting for the next one would delay every frame. Beyond the tolerance
the lookup fails with :class:`TfExtrapolationError`, whose ``future`` flag says whether waiting can
help. Transforms that would make a cycle, unknown frames, disconnected trees, non-finite numbers and
non-unit quaternions are refused with a one-line reason.
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.rigid import Rigid, check_quaternion


class TfLookupError(LookupError):
    """A lookup the tree cannot answer (unknown frame, no connection between the frames)."""


class TfExtrapolationError(TfLookupError):
    """The time lies outside an edge's buffered stamps by more than the tolerance."""

    def __init__(self, message: str, future: bool) -> None:
        super().__init__(message)
        self.future = future
        """True when the time is newer than the newest transform: waiting for more TF can answer it."""


def frame_name(frame_id: str) -> str:
    """A frame id without the leading slash tf2 also strips (``/map`` and ``map`` are one frame)."""
    return frame_id.lstrip("/")


@dataclass
class _Edge:
    """The transform from one child frame to its parent."""

    parent: str
    static: bool
    stamps: list[float] = field(default_factory=list)
    transforms: list[Rigid] = field(default_factory=list)

    def insert(self, stamp_s: float, transform: Rigid, cache_s: float, max_stamps: int) -> None:
        if self.static:
            self.stamps, self.transforms = [stamp_s], [transform]
            return
        i = bisect.bisect_left(self.stamps, stamp_s)
        if i < len(self.stamps) and self.stamps[i] == stamp_s:
            self.transforms[i] = transform  # a repeated stamp replaces (tf2 ignores it with a warning)
        else:
            self.stamps.insert(i, stamp_s)
            self.transforms.insert(i, transform)
        keep_from = bisect.bisect_left(self.stamps, self.stamps[-1] - cache_s)
        keep_from = max(keep_from, len(self.stamps) - max_stamps)
        if keep_from > 0:
            del self.stamps[:keep_from], self.transforms[:keep_from]

    def at(self, stamp_s: float, tolerance_s: float, child: str) -> Rigid:
        if self.static:
            return self.transforms[0]
        first, last = self.stamps[0], self.stamps[-1]
        if stamp_s > last:
            if stamp_s - last > tolerance_s:
                raise TfExtrapolationError(
                    f"{self.parent} <- {child}: {stamp_s:.3f} is {stamp_s - last:.3f} s after the newest "
                    f"transform ({last:.3f}; tolerance {tolerance_s} s)",
                    future=True,
                )
            return self.transforms[-1]
        if stamp_s < first:
            if first - stamp_s > tolerance_s:
                raise TfExtrapolationError(
                    f"{self.parent} <- {child}: {stamp_s:.3f} is {first - stamp_s:.3f} s before the oldest "
                    f"buffered transform ({first:.3f}; tolerance {tolerance_s} s)",
                    future=False,
                )
            return self.transforms[0]
        i = bisect.bisect_left(self.stamps, stamp_s)
        if self.stamps[i] == stamp_s:
            return self.transforms[i]
        t0, t1 = self.stamps[i - 1], self.stamps[i]
        return self.transforms[i - 1].interpolate(self.transforms[i], (stamp_s - t0) / (t1 - t0))


class TfBuffer:
    """The tree of frames; thread-safe (TF arrives on subscriber threads, lookups on loops)."""

    def __init__(
        self,
        cache_s: float = 10.0,
        extrapolation_s: float = 0.1,
        max_frames: int = 1000,
        max_stamps_per_edge: int = 10_000,
    ) -> None:
        self.cache_s = cache_s
        self.extrapolation_s = extrapolation_s
        self.max_frames = max_frames
        self.max_stamps_per_edge = max_stamps_per_edge
        self._edges: dict[str, _Edge] = {}
        self._lock = threading.Lock()

    @property
    def frames(self) -> set[str]:
        with self._lock:
            return set(self._edges) | {edge.parent for edge in self._edges.values()}

    def set_transform(
        self,
        parent: str,
        child: str,
        stamp_s: float,
        translation: tuple[float, float, float],
        rotation: tuple[float, float, float, float],
        static: bool,
    ) -> None:
        """Add ``T_parent_child`` at ``stamp_s``; RosInputError (label ``tf``) for one that cannot be used."""
        parent, child = frame_name(parent), frame_name(child)
        what = f"transform {parent or '(empty)'} <- {child or '(empty)'}"
        if not parent or not child:
            raise RosInputError("tf", f"{what}: frame ids must not be empty")
        if parent == child:
            raise RosInputError("tf", f"{what}: a frame cannot be its own parent")
        if not math.isfinite(stamp_s) or stamp_s < 0.0:
            raise RosInputError("tf", f"{what}: stamp {stamp_s} is not a finite time >= 0")
        t = np.asarray(translation, dtype=np.float64)
        if t.shape != (3,) or not np.isfinite(t).all():
            raise RosInputError("tf", f"{what}: translation {list(translation)} is not three finite numbers")
        try:
            q = check_quaternion(rotation, what)
        except ValueError as exc:
            raise RosInputError("tf", str(exc)) from exc
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                self._check_new_edge(parent, child, what)
                edge = _Edge(parent, static)  # a new parent replaces the old one, as in tf2
                self._edges[child] = edge
            edge.insert(stamp_s, Rigid(t, q), self.cache_s, self.max_stamps_per_edge)

    def _check_new_edge(self, parent: str, child: str, what: str) -> None:
        frame: str | None = parent
        while frame is not None:  # would child become its own ancestor?
            if frame == child:
                raise RosInputError(
                    "tf", f"{what}: {child} is already an ancestor of {parent}; refused a cycle"
                )
            edge = self._edges.get(frame)
            frame = None if edge is None else edge.parent
        known = set(self._edges) | {e.parent for e in self._edges.values()}
        if len(known | {parent, child}) > self.max_frames:
            raise RosInputError("tf", f"{what}: the tree already holds {self.max_frames} frames (max_frames)")

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        chain = [frame]
        while (edge := self._edges.get(chain[-1])) is not None:
            chain.append(edge.parent)
        return chain

    def _paths(self, target: str, source: str) -> tuple[list[str], list[str]]:
        """The child frames from ``target`` and from ``source`` up to (not including) their common ancestor."""
        known = set(self._edges) | {e.parent for e in self._edges.values()}
        for frame in (target, source):
            if frame not in known:
                raise TfLookupError(
                    f"frame {frame!r} is unknown (known: {', '.join(sorted(known)) or 'none yet'})"
                )
        up_source, up_target = self._chain(source), self._chain(target)
        common = next((f for f in up_source if f in set(up_target)), None)
        if common is None:
            raise TfLookupError(
                f"{target} and {source} are not connected: their roots are {up_target[-1]} and {up_source[-1]}"
            )
        return up_target[: up_target.index(common)], up_source[: up_source.index(common)]

    def lookup(self, target: str, source: str, stamp_s: float | None = None) -> Rigid:
        """``T_target_source`` at ``stamp_s`` (None: the newest time every dynamic edge of the chain has)."""
        target, source = frame_name(target), frame_name(source)
        with self._lock:
            target_path, source_path = self._paths(target, source)
            if stamp_s is None:
                stamp_s = self._latest_common(source_path + target_path)
            t_common_source = Rigid.identity()  # T_common_source: compose edges from the source upward
            for frame in source_path:
                t_common_source = self._at(frame, stamp_s) * t_common_source
            t_common_target = Rigid.identity()
            for frame in target_path:
                t_common_target = self._at(frame, stamp_s) * t_common_target
        return t_common_target.inverse() * t_common_source

    def latest_common_time(self, target: str, source: str) -> float:
        """The newest time a lookup between the frames needs no extrapolation at (inf: all static)."""
        target, source = frame_name(target), frame_name(source)
        with self._lock:
            target_path, source_path = self._paths(target, source)
            return self._latest_common(source_path + target_path)

    def _latest_common(self, frames: list[str]) -> float:
        ends = [e.stamps[-1] for f in frames if (e := self._edges.get(f)) is not None and not e.static]
        return min(ends) if ends else math.inf

    def _at(self, child: str, stamp_s: float) -> Rigid:
        edge = self._edges[child]
        if math.isinf(stamp_s):  # only static edges on the chain
            return edge.transforms[-1]
        return edge.at(stamp_s, self.extrapolation_s, child)
