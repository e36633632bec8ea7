"""A finished task as the ``search/result`` reply: the coordinator core's :class:`TaskRecord` on the wire."""

from __future__ import annotations

from sage.common.schemas import Image, Pose, SearchResult

from .core import Pose2D, TaskRecord

WIRE_OUTCOMES = ("found", "found_by_other", "not_found", "timeout", "canceled")
"""Outcomes ``sage.SearchResult`` knows; anything else the core may say is reported as not found."""


def _pose(pose: Pose2D) -> Pose:
    x, y, yaw = pose
    return Pose.from_xy_yaw(x, y, yaw)


def search_result(record: TaskRecord, fallback_pose: Pose2D, image: Image | None) -> SearchResult:
    """The reply for a finished task; ``image`` is the detector overlay kept when the target was captured.

    ``fallback_pose`` stands in for a pose the core never received (a task started and ended before the
    first pose arrived).
    """
    outcome = record.outcome if record.outcome in WIRE_OUTCOMES else "not_found"
    target = record.found_position
    if target is None and record.capture is not None:
        target = record.capture.target_xyz
    return SearchResult(
        task_id=record.task_id,
        prompt=record.prompt,
        outcome=outcome,
        reason=record.reason,
        start_pose=_pose(record.start_pose or fallback_pose),
        final_pose=_pose(record.final_pose or fallback_pose),
        target_position=target,
        path_length_m=record.path_length_m,
        elapsed_s=record.elapsed_s,
        image=image,
    )
