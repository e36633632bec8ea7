"""Detection tracks: association, the sustained-second timer, gaps, attempts and verification."""

from __future__ import annotations

import numpy as np
import pytest

from sage.services.coordinator.config import DetectionConfig
from sage.services.coordinator.detections import DetectionTracker
from sage.services.coordinator.observations import DetectionObservation


def passthrough(xy: np.ndarray, s_det: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fusion by the detector alone: s_fused = s_det."""
    zeros = np.zeros(len(s_det))
    return zeros, zeros, np.asarray(s_det, dtype=float)


def obs(x: float, y: float, confidence: float) -> DetectionObservation:
    return DetectionObservation(0, (x, y, 0.5), confidence)


def test_observations_join_the_nearest_track_once_per_frame():
    tracker = DetectionTracker(DetectionConfig())
    tracker.update([obs(1.0, 1.0, 0.9)], 0.0, passthrough, 0.6)
    # Two observations near the same track in one frame: the stronger joins it, the other starts a track.
    tracker.update([obs(1.2, 1.0, 0.5), obs(1.1, 1.0, 0.7)], 0.3, passthrough, 0.6)
    tracker.update([obs(4.0, 1.0, 0.8)], 0.6, passthrough, 0.6)
    assert len(tracker.tracks) == 3
    first = tracker.tracks[1]
    # Confidence-weighted mean position: (1.0 * 0.9 + 1.1 * 0.7) / 1.6 = 1.04375; latest s_det 0.7.
    assert first.position[0] == pytest.approx(1.04375)
    assert first.s_det == pytest.approx(0.7) and first.n_observations == 2


def test_sustained_means_a_second_above_soft_without_a_gap():
    tracker = DetectionTracker(DetectionConfig())  # sustained 1.0 s, max gap 1.0 s
    track = None
    for t in (0.0, 0.3, 0.6, 0.9):
        (track,) = tracker.update([obs(1.0, 1.0, 0.7)], t, passthrough, 0.6)
        assert not tracker.is_sustained(track, t)
    (track,) = tracker.update([obs(1.0, 1.0, 0.7)], 1.2, passthrough, 0.6)
    assert tracker.is_sustained(track, 1.2)
    assert not tracker.is_sustained(track, 2.5)  # not seen for 1.3 s: no longer currently detected
    # One observation below the soft threshold restarts the timer.
    tracker.update([obs(1.0, 1.0, 0.5)], 1.5, passthrough, 0.6)
    (track,) = tracker.update([obs(1.0, 1.0, 0.7)], 1.8, passthrough, 0.6)
    assert track.above_since_s == pytest.approx(1.8)
    # So does a gap longer than max_gap_s.
    (track,) = tracker.update([obs(1.0, 1.0, 0.7)], 3.0, passthrough, 0.6)
    assert track.above_since_s == pytest.approx(3.0)


def test_a_failed_track_needs_the_hard_threshold_to_be_tried_again():
    tracker = DetectionTracker(DetectionConfig(max_attempts=2))
    (track,) = tracker.update([obs(1.0, 1.0, 0.7)], 0.0, passthrough, 0.6)
    assert tracker.may_attempt(track, 0.8)
    track.attempts = 1
    assert not tracker.may_attempt(track, 0.8)
    tracker.update([obs(1.0, 1.0, 0.85)], 0.3, passthrough, 0.6)
    assert tracker.may_attempt(track, 0.8)
    track.attempts = 2
    assert not tracker.may_attempt(track, 0.8)


def test_confirmation_needs_a_fresh_observation_near_the_target():
    tracker = DetectionTracker(DetectionConfig())
    tracker.update([obs(1.0, 1.0, 0.9)], 0.0, passthrough, 0.6)
    target = np.array([1.0, 1.0])
    assert tracker.confirmed_near(target, since_s=0.5, hard_threshold=0.8) is None  # too old
    tracker.update([obs(1.0, 1.0, 0.75)], 0.6, passthrough, 0.6)
    assert tracker.confirmed_near(target, since_s=0.5, hard_threshold=0.8) is None  # too weak
    tracker.update([obs(1.1, 1.0, 0.82)], 0.9, passthrough, 0.6)
    confirmed = tracker.confirmed_near(target, since_s=0.5, hard_threshold=0.8)
    assert confirmed is not None and confirmed.track_id == 1
    assert tracker.confirmed_near(np.array([5.0, 5.0]), 0.5, 0.8) is None  # elsewhere
    tracker.reset()
    assert not tracker.tracks


def test_active_tracks_are_exactly_those_seen_within_the_gap_and_revive_on_a_new_observation():
    tracker = DetectionTracker(DetectionConfig())  # max gap 1.0 s
    rng = np.random.default_rng(0)
    for step in range(200):
        now = 0.1 * step
        if rng.random() < 0.5:
            frame = [obs(*rng.uniform(0.0, 6.0, size=2), float(rng.uniform(0.2, 0.9))) for _ in range(2)]
            tracker.update(frame, now, passthrough, 0.6)
        active = tracker.retire(now)
        expected = {t.track_id for t in tracker.tracks.values() if now - t.last_seen_s <= 1.0}
        assert {t.track_id for t in active} == expected
    # a dormant track seen again continues: same id, its history and attempts kept
    (old,) = [t for t in tracker.tracks.values() if t.track_id not in tracker.active][:1]
    old.attempts = 1
    n_before, weight = old.n_observations, old.weight
    (again,) = tracker.update([obs(*old.xy, 0.7)], 30.0, passthrough, 0.6)
    assert again is old and again.track_id in tracker.active
    assert (again.n_observations, again.attempts) == (n_before + 1, 1) and again.weight > weight


def test_fused_nodes_are_rebuilt_only_when_an_observation_changed_the_track():
    tracker = DetectionTracker(DetectionConfig())
    (track,) = tracker.update([obs(1.0, 1.0, 0.5)], 0.0, passthrough, 0.6)
    first = tracker.node(track)
    assert tracker.node(track) is first and first == track.node()
    tracker.update([obs(1.1, 1.0, 0.8)], 0.1, passthrough, 0.6)
    assert tracker.node(track) == track.node() and tracker.node(track).s_fused == pytest.approx(0.8)


def test_past_max_tracks_the_weakest_dormant_never_approached_tracks_are_dropped():
    tracker = DetectionTracker(DetectionConfig(max_tracks=4))
    for k, confidence in enumerate((0.3, 0.9, 0.2, 0.5, 0.4)):  # five objects, 2 m apart, 2 s apart
        tracker.update([obs(2.0 * k, 0.0, confidence)], 2.0 * k, passthrough, 0.6)
        tracker.retire(2.0 * k)
    # the fifth made five tracks; the weakest dormant one (0.2, id 3) went
    assert sorted(tracker.tracks) == [1, 2, 4, 5] and tracker.dropped == 1
    tracker.tracks[1].attempts = 1  # the tree approached it: never dropped
    tracker.update([obs(20.0, 0.0, 0.1), obs(22.0, 0.0, 0.1)], 10.0, passthrough, 0.6)
    # two more: the weakest dormant, never-approached ones (0.4, then 0.5) make room; the new ones are active
    assert sorted(tracker.tracks) == [1, 2, 6, 7] and tracker.dropped == 3
    tracker.update([obs(24.0, 0.0, 0.1)], 10.1, passthrough, 0.6)
    # nothing left to drop but the strong dormant track 2: it goes, the approached and active ones stay
    assert sorted(tracker.tracks) == [1, 6, 7, 8]
    tracker.update([obs(26.0, 0.0, 0.1)], 10.2, passthrough, 0.6)
    assert len(tracker.tracks) == 5  # only active or approached tracks are left: the bound waits
