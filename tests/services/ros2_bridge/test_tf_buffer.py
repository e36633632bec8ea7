"""The TF buffer: interpolation, chains, expiry, extrapolation and refusals, with hand-worked numbers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ros2_bridge_msgs import OPTICAL_IN_BASE, tf_message, transform, yaw_quaternion

from sage.services.ros2_bridge.maps import add_tf_message
from sage.services.ros2_bridge.rejection import RosInputError
from sage.services.ros2_bridge.tf_buffer import TfBuffer, TfExtrapolationError, TfLookupError

IDENTITY = (0.0, 0.0, 0.0, 1.0)


def robot_tree() -> TfBuffer:
    """map -> odom (static: (1, 2), yaw 90 deg), odom -> base_link (t=0 at origin, t=1 at (2, 0) yaw 90 deg),
    base_link -> camera optical frame (static: 0.1 m ahead, 0.88 m up)."""
    tf = TfBuffer(cache_s=10.0, extrapolation_s=0.1)
    tf.set_transform("map", "odom", 0.0, (1.0, 2.0, 0.0), yaw_quaternion(math.pi / 2), static=True)
    tf.set_transform("odom", "base_link", 0.0, (0.0, 0.0, 0.0), IDENTITY, static=False)
    tf.set_transform("odom", "base_link", 1.0, (2.0, 0.0, 0.0), yaw_quaternion(math.pi / 2), static=False)
    tf.set_transform("base_link", "camera", 0.0, (0.1, 0.0, 0.88), OPTICAL_IN_BASE, static=True)
    return tf


def test_lookup_interpolates_translation_linearly_and_rotation_by_slerp() -> None:
    t = robot_tree().lookup("odom", "base_link", 0.25)
    np.testing.assert_allclose(t.translation, [0.5, 0.0, 0.0], atol=1e-12)
    assert t.yaw == pytest.approx(math.radians(22.5), abs=1e-12)  # slerp about one axis: linear in angle


def test_a_chain_composes_through_the_tree() -> None:
    # base at t=0 sits at odom's origin: map <- base = map <- odom = (1, 2), yaw 90 deg;
    # the camera 0.1 m ahead of the base points along map +y, so it sits at (1, 2.1, 0.88)
    t = robot_tree().lookup("map", "camera", 0.0)
    m = t.matrix()
    np.testing.assert_allclose(m[:3, 3], [1.0, 2.1, 0.88], atol=1e-12)
    np.testing.assert_allclose(m[:3, 2], [0.0, 1.0, 0.0], atol=1e-12)  # optical z (forward) = map +y
    np.testing.assert_allclose(m[:3, 0], [1.0, 0.0, 0.0], atol=1e-12)  # optical x (right) = map +x
    np.testing.assert_allclose(m[:3, 1], [0.0, 0.0, -1.0], atol=1e-12)  # optical y (down) = map -z


def test_at_the_second_stamp_the_base_has_moved_and_turned() -> None:
    # odom <- base at t=1: (2, 0), yaw 90; map <- base = (1, 2) + R90 (2, 0) = (1, 4), yaw 180 deg
    t = robot_tree().lookup("map", "base_link", 1.0)
    np.testing.assert_allclose(t.translation, [1.0, 4.0, 0.0], atol=1e-12)
    assert abs(t.yaw) == pytest.approx(math.pi, abs=1e-12)


def test_a_lookup_between_siblings_is_the_inverse_of_the_reverse_lookup() -> None:
    tf = robot_tree()
    forward = tf.lookup("camera", "odom", 0.5)
    backward = tf.lookup("odom", "camera", 0.5)
    np.testing.assert_allclose((forward * backward).matrix(), np.eye(4), atol=1e-12)


def test_the_optical_frame_is_ros_convention_rep_103() -> None:
    """A point 2 m along the optical axis and 1 m to the image's right is 2 m ahead, 1 m right of the base."""
    tf = robot_tree()
    t = tf.lookup("base_link", "camera", 0.0).matrix()
    point = t @ np.array([1.0, 0.0, 2.0, 1.0])
    np.testing.assert_allclose(point[:3], [0.1 + 2.0, -1.0, 0.88], atol=1e-12)  # base: x ahead, y left


def test_extrapolation_within_tolerance_uses_the_end_stamp_beyond_it_fails() -> None:
    tf = robot_tree()
    np.testing.assert_allclose(tf.lookup("odom", "base_link", 1.05).translation, [2.0, 0.0, 0.0])
    with pytest.raises(TfExtrapolationError, match="after the newest") as future:
        tf.lookup("odom", "base_link", 1.2)
    assert future.value.future
    with pytest.raises(TfExtrapolationError, match="before the oldest") as past:
        tf.lookup("odom", "base_link", -0.5)
    assert not past.value.future


def test_dynamic_transforms_expire_static_ones_never() -> None:
    tf = TfBuffer(cache_s=10.0)
    tf.set_transform("map", "odom", 0.0, (0.0, 0.0, 0.0), IDENTITY, static=True)
    for stamp in range(21):
        tf.set_transform("odom", "base_link", float(stamp), (float(stamp), 0.0, 0.0), IDENTITY, static=False)
    with pytest.raises(TfExtrapolationError):
        tf.lookup("odom", "base_link", 5.0)  # older than 20 - 10 s: expired
    assert tf.lookup("odom", "base_link", 10.0).translation[0] == 10.0
    assert tf.lookup("map", "odom", 1e9).translation[0] == 0.0  # a static edge holds at any time


def test_no_time_means_the_newest_time_every_edge_has() -> None:
    tf = robot_tree()
    tf.set_transform("map", "other", 0.0, (0.0, 0.0, 0.0), IDENTITY, static=False)
    assert tf.latest_common_time("map", "base_link") == 1.0
    np.testing.assert_allclose(tf.lookup("odom", "base_link").translation, [2.0, 0.0, 0.0])


def test_unknown_and_disconnected_frames_fail_clearly() -> None:
    tf = robot_tree()
    with pytest.raises(TfLookupError, match="frame 'nowhere' is unknown"):
        tf.lookup("map", "nowhere", 0.0)
    tf.set_transform("world", "island", 0.0, (0.0, 0.0, 0.0), IDENTITY, static=True)
    with pytest.raises(TfLookupError, match="not connected: their roots are map and world"):
        tf.lookup("map", "island", 0.0)


def test_a_cycle_is_refused() -> None:
    tf = robot_tree()
    with pytest.raises(RosInputError, match="refused a cycle"):
        tf.set_transform("camera", "map", 0.0, (0.0, 0.0, 0.0), IDENTITY, static=True)
    assert tf.lookup("map", "camera", 0.0) is not None  # the tree is unchanged


@pytest.mark.parametrize(
    ("xyz", "q", "match"),
    [
        ((math.nan, 0.0, 0.0), IDENTITY, "not three finite numbers"),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 2.0), "not a unit quaternion"),
        ((0.0, 0.0, 0.0), (0.0, 0.0, math.inf, 1.0), "not four finite numbers"),
    ],
)
def test_non_finite_and_non_unit_transforms_are_refused(
    xyz: tuple[float, float, float], q: tuple[float, float, float, float], match: str
) -> None:
    with pytest.raises(RosInputError, match=match):
        TfBuffer().set_transform("map", "odom", 0.0, xyz, q, static=False)


def test_a_tf_message_keeps_the_good_transforms_and_returns_the_refused() -> None:
    tf = TfBuffer()
    msg = tf_message(
        transform("map", "odom", 1.0, (1.0, 0.0, 0.0), IDENTITY),
        transform("odom", "odom", 1.0, (0.0, 0.0, 0.0), IDENTITY),
        transform("/odom", "base_link", 1.0, (0.0, 1.0, 0.0), IDENTITY),
    )
    refused = add_tf_message(msg, tf, static=False)
    assert [str(r) for r in refused] == ["transform odom <- odom: a frame cannot be its own parent"]
    np.testing.assert_allclose(tf.lookup("map", "base_link", 1.0).translation, [1.0, 1.0, 0.0])
