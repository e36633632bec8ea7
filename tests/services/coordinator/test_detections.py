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
