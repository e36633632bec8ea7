"""Detection tracks: detector nodes associated over time, fused, and timed for the behavior tree.

The detector publishes per-frame instances (its instance ids are per frame). The behavior tree needs
more: "a fused detection above the soft threshold for a sustained second" and, after realignment, "a fresh
detection at the hard threshold". A track gathers the observations of one object: observations within
``match_radius_m`` (planar) of a track join it, greedily by confidence; its position is the
confidence-weighted mean of its observations, its s_det the latest confidence, and s_map, s_mem, s_fused
(eq. 38) are computed when an observation arrives, with the maps as they are then.

Tracks accumulate over a task (about one per object seen, plus spurious ones), so the per-tick work
looks only at the *active* tracks, those observed within ``max_gap_s``: only they can be sustained
candidates (:func:`sustained` needs a recent observation), and a dormant track changes only when an
observation joins it again, which makes it active. Dormant tracks stay for association, so an object
seen again continues its own track (position, attempts), and their fused nodes are kept rather than
rebuilt per tick; none of this changes what the tree decides. Only past ``max_tracks`` tracks are any
dropped: the weakest (lowest s_fused, then the longest unseen) of the dormant tracks never approached.
That bound keeps a task of any length finite; it is the one rule that can change a decision (an object
whose old track was dropped starts a new one), and it is set far above what a task of our evaluations
gathers (docs/benchmarks.md, "Coordinator").
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .config import DetectionConfig
from .nodes import SearchNode
from .observations import DetectionObservation

FuseFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]
"""(xy (N, 2), s_det (N,)) -> (s_map, s_mem, s_fused), each (N,)."""


@dataclass
class DetectionTrack:
    """One object hypothesis built from detector observations."""

    track_id: int
    position: np.ndarray
    weight: float
    s_det: float
    s_map: float
    s_mem: float
    s_fused: float
    first_seen_s: float
    last_seen_s: float
    above_since_s: float | None
    n_observations: int = 1
    attempts: int = 0

    @property
    def xy(self) -> np.ndarray:
        return self.position[:2]

    def node(self) -> SearchNode:
        """The fused detection node of eq. 38."""
        return SearchNode(
            self.track_id,
            (float(self.position[0]), float(self.position[1]), float(self.position[2])),
            self.s_fused,
            "detection",
            True,
            s_det=self.s_det,
            s_map=self.s_map,
            s_mem=self.s_mem,
            s_fused=self.s_fused,
        )


def advance_sustain(
    above_since_s: float | None,
    previous_seen_s: float,
    stamp_s: float,
    s_fused: float,
    threshold: float,
    max_gap_s: float,
) -> float | None:
    """The sustain timer of a track after an observation at ``stamp_s`` fused to ``s_fused``.

    It starts when the track rises to ``threshold``, restarts after a gap longer than ``max_gap_s``
    since the previous observation (``-inf`` for none), and stops (None) when the track falls below.
    One function for the behavior tree and for the evaluation's post-hoc labels, so that both apply
    the same rule.
    """
    if s_fused < threshold:
        return None
    if above_since_s is None or stamp_s - previous_seen_s > max_gap_s:
        return stamp_s
    return above_since_s


def sustained(
    above_since_s: float | None, last_seen_s: float, now_s: float, sustained_s: float, max_gap_s: float
) -> bool:
    """Above the threshold for ``sustained_s`` without a gap, and seen within ``max_gap_s`` of now."""
    return (
        above_since_s is not None
        and last_seen_s - above_since_s >= sustained_s
        and now_s - last_seen_s <= max_gap_s
    )


class DetectionTracker:
    """All detection tracks of the current task."""

    def __init__(self, config: DetectionConfig) -> None:
        self.config = config
        self.tracks: dict[int, DetectionTrack] = {}
        self.active: dict[int, DetectionTrack] = {}
        """The tracks observed within ``max_gap_s`` of the last :meth:`retire` (and any updated since)."""
        self.dropped = 0
        self._nodes: dict[int, SearchNode] = {}
        self._next_id = 1

    def reset(self) -> None:
        """Forget every track (start of a new task)."""
        self.tracks.clear()
        self.active.clear()
        self._nodes.clear()
        self.dropped = 0
        self._next_id = 1

    def retire(self, now_s: float) -> list[DetectionTrack]:
        """Make the tracks not observed within ``max_gap_s`` of ``now_s`` dormant; returns the active ones."""
        gap = self.config.max_gap_s
        for track_id in [k for k, t in self.active.items() if now_s - t.last_seen_s > gap]:
            del self.active[track_id]
        return list(self.active.values())

    def node(self, track: DetectionTrack) -> SearchNode:
        """The track's fused node, built again only after an observation changed the track."""
        node = self._nodes.get(track.track_id)
        if node is None:
            node = self._nodes[track.track_id] = track.node()
        return node

    def _bound(self, now_s: float) -> None:
        """Drop the weakest dormant, never-approached tracks while there are more than ``max_tracks``."""
        excess = len(self.tracks) - self.config.max_tracks
        if excess <= 0:
            return
        self.retire(now_s)
        spare = [t for t in self.tracks.values() if t.track_id not in self.active and t.attempts == 0]
        spare.sort(key=lambda t: (t.s_fused, t.last_seen_s, t.track_id))
        for track in spare[:excess]:
            del self.tracks[track.track_id]
            self._nodes.pop(track.track_id, None)
            self.dropped += 1

    def update(
        self,
        observations: Sequence[DetectionObservation],
        stamp_s: float,
        fuse: FuseFn,
        soft_threshold: float,
    ) -> list[DetectionTrack]:
        """Associate one frame's observations to tracks, fuse them, and advance the sustain timers."""
        if not observations:
            return []
        order = sorted(range(len(observations)), key=lambda i: -observations[i].confidence)
        tracks = list(self.tracks.values())
        track_xy = np.array([t.xy for t in tracks]).reshape(-1, 2)
        claimed: set[int] = set()
        touched: list[tuple[DetectionTrack, float]] = []
        for i in order:
            obs = observations[i]
            pos = np.asarray(obs.position, dtype=np.float64)
            track = None
            if tracks:
                dist = np.hypot(track_xy[:, 0] - pos[0], track_xy[:, 1] - pos[1])
                for j in np.argsort(dist, kind="stable"):
                    if dist[j] > self.config.match_radius_m:
                        break
                    if int(j) not in claimed:
                        claimed.add(int(j))
                        track = tracks[j]
                        break
            if track is None:
                track = DetectionTrack(
                    self._next_id,
                    pos.copy(),
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    stamp_s,
                    stamp_s,
                    None,
                    n_observations=0,
                )
                self.tracks[track.track_id] = track
                self._next_id += 1
            previous_seen = track.last_seen_s if track.n_observations else None
            self.active[track.track_id] = track
            self._nodes.pop(track.track_id, None)
            w = max(obs.confidence, 1e-6)
            track.position = (track.position * track.weight + pos * w) / (track.weight + w)
            track.weight += w
            track.s_det = obs.confidence
            track.n_observations += 1
            track.last_seen_s = stamp_s
            touched.append((track, previous_seen if previous_seen is not None else -np.inf))

        xy = np.array([t.xy for t, _ in touched]).reshape(-1, 2)
        s_map, s_mem, s_fused = fuse(xy, np.array([t.s_det for t, _ in touched]))
        for (track, previous_seen), m, e, f in zip(touched, s_map, s_mem, s_fused, strict=True):
            track.s_map, track.s_mem, track.s_fused = float(m), float(e), float(f)
            track.above_since_s = advance_sustain(
                track.above_since_s,
                previous_seen,
                stamp_s,
                track.s_fused,
                soft_threshold,
                self.config.max_gap_s,
            )
        self._bound(stamp_s)
        return [t for t, _ in touched]

    def is_sustained(self, track: DetectionTrack, now_s: float) -> bool:
        """Above the soft threshold for ``sustained_s`` without a gap, and seen within ``max_gap_s``."""
        return sustained(
            track.above_since_s, track.last_seen_s, now_s, self.config.sustained_s, self.config.max_gap_s
        )

    def may_attempt(self, track: DetectionTrack, hard_threshold: float) -> bool:
        """A fresh track may be approached; after a failed attempt only at the hard threshold, and a few times."""
        if track.attempts == 0:
            return True
        return track.attempts < self.config.max_attempts and track.s_fused >= hard_threshold

    def confirmed_near(self, xy: np.ndarray, since_s: float, hard_threshold: float) -> DetectionTrack | None:
        """The best track near ``xy`` observed at or after ``since_s`` with s_fused at the hard threshold."""
        best = None
        for track in self.tracks.values():
            near = float(np.hypot(*(track.xy - xy))) <= self.config.verify_radius_m
            fresh = track.last_seen_s >= since_s and track.s_fused >= hard_threshold
            if near and fresh and (best is None or track.s_fused > best.s_fused):
                best = track
        return best
