"""Approximate time synchronisation: nearest stamps within the slop, unmatched messages dropped and counted."""

from __future__ import annotations

from sage.services.ros2_bridge.sync import FrameSync, Stamped


def add(sync: FrameSync, stream: str, *stamps: float) -> None:
    for stamp in stamps:
        sync.add(stream, Stamped(stamp, 0.0, f"{stream}@{stamp}"))


def pairs(sync: FrameSync) -> list[tuple[str, str, str]]:
    return [(m.color.msg, m.partners["depth"].msg, m.info.msg) for m in sync.pop_matched()]


def test_nearest_depth_within_the_slop_is_matched_and_late_colours_wait() -> None:
    sync = FrameSync(slop_s=0.05, queue_size=10)
    add(sync, "camera_info", 0.0)
    add(sync, "color", 0.0, 0.1, 0.2)
    add(sync, "depth", 0.01, 0.12)
    assert pairs(sync) == [
        ("color@0.0", "depth@0.01", "camera_info@0.0"),
        ("color@0.1", "depth@0.12", "camera_info@0.0"),  # the nearest info is 0.1 s away: the newest is used
    ]
    assert pairs(sync) == []  # colour 0.2 waits: its depth image may still come
    add(sync, "depth", 0.3)  # newer than 0.2 + slop: colour 0.2 can never be matched
    assert pairs(sync) == []
    assert sync.dropped == {("color", "unmatched"): 1}


def test_depth_images_older_than_every_colour_are_dropped() -> None:
    sync = FrameSync(slop_s=0.02, queue_size=10)
    add(sync, "camera_info", 1.0)
    add(sync, "depth", 0.90, 0.95, 1.005)
    add(sync, "color", 1.0)
    assert pairs(sync) == [("color@1.0", "depth@1.005", "camera_info@1.0")]
    assert sync.dropped == {("depth", "unmatched"): 2}


def test_camera_info_nearest_in_stamp_is_chosen_within_the_slop() -> None:
    sync = FrameSync(slop_s=0.05, queue_size=10)
    add(sync, "camera_info", 0.0, 0.5, 1.0)
    add(sync, "color", 0.49)
    add(sync, "depth", 0.49)
    assert pairs(sync) == [("color@0.49", "depth@0.49", "camera_info@0.5")]


def test_a_full_queue_drops_its_oldest_and_counts_it() -> None:
    sync = FrameSync(slop_s=0.05, queue_size=2)
    add(sync, "color", 0.0, 1.0, 2.0)
    add(sync, "camera_info", 0.0, 1.0, 2.0)  # camera info is reused, its eviction is no loss
    assert sync.dropped == {("color", "queue_full"): 1}
    add(sync, "depth", 1.0)
    assert pairs(sync) == [("color@1.0", "depth@1.0", "camera_info@1.0")]


def test_out_of_order_arrivals_are_sorted_by_stamp() -> None:
    sync = FrameSync(slop_s=0.01, queue_size=10)
    add(sync, "camera_info", 0.0)
    add(sync, "color", 0.2, 0.1)
    add(sync, "depth", 0.2, 0.1)
    assert [m[0] for m in pairs(sync)] == ["color@0.1", "color@0.2"]
