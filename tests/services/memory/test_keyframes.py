"""The keyframe pose gate: a frame must be new against every earlier keyframe."""

from __future__ import annotations

import math

import numpy as np

from sage.services.memory.keyframes import KeyframeGate

from .conftest import SyntheticRoom


def test_first_frame_is_a_keyframe_and_repeats_are_not() -> None:
    gate = KeyframeGate(translation_m=0.5, rotation_deg=30.0)
    pose = SyntheticRoom.camera_pose(1.0, 1.0, 0.0)
    assert gate.rejection(pose) is None
    gate.add(pose)
    reason = gate.rejection(pose)
    assert reason is not None and "keyframe 0" in reason


def test_moving_or_turning_enough_makes_a_keyframe() -> None:
    gate = KeyframeGate(translation_m=0.5, rotation_deg=30.0)
    gate.add(SyntheticRoom.camera_pose(1.0, 1.0, 0.0))
    assert gate.rejection(SyntheticRoom.camera_pose(1.4, 1.0, 0.0)) is not None
    assert gate.rejection(SyntheticRoom.camera_pose(1.0, 1.0, math.radians(25))) is not None
    assert gate.rejection(SyntheticRoom.camera_pose(1.6, 1.0, 0.0)) is None
    assert gate.rejection(SyntheticRoom.camera_pose(1.0, 1.0, math.radians(35))) is None


def test_returning_to_an_earlier_viewpoint_is_not_a_keyframe() -> None:
    gate = KeyframeGate(translation_m=0.5, rotation_deg=30.0)
    for x in (0.0, 1.0, 2.0):
        gate.add(SyntheticRoom.camera_pose(x, 0.0, 0.0))
    assert gate.rejection(SyntheticRoom.camera_pose(0.1, 0.05, 0.1)) is not None
    gate.restore(np.zeros((0, 4, 4)))
    assert gate.rejection(SyntheticRoom.camera_pose(0.1, 0.05, 0.1)) is None
