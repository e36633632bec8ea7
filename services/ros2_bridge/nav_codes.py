"""How a Nav2 action ended, in our NavResult's terms (succeeded, failed with a reason, timeout, canceled).

The goal status comes from the action protocol (action_msgs/GoalStatus); on ABORTED the result's
``error_code`` says why. Nav2 Jazzy's bt_navigator passes up the lowest error code of its behavior
tree's nodes (``error_code_names``: compute_path_error_code, follow_path_error_code by default), so a
NavigateToPose result carries codes of ComputePathToPose (2xx) and FollowPath (1xx); Spin has its
own (7xx). The names below are those of nav2_msgs/action/*.action on the jazzy branch.
"""

from __future__ import annotations

from typing import Any, Literal

from sage.common.ros2.actions import GoalStatus
from sage.common.schemas.navigation import NavState

NAV2_ERROR_CODES: dict[int, str] = {
    100: "FOLLOW_PATH_UNKNOWN",
    101: "FOLLOW_PATH_INVALID_CONTROLLER",
    102: "FOLLOW_PATH_TF_ERROR",
    103: "FOLLOW_PATH_INVALID_PATH",
    104: "FOLLOW_PATH_PATIENCE_EXCEEDED",
    105: "FOLLOW_PATH_FAILED_TO_MAKE_PROGRESS",
    106: "FOLLOW_PATH_NO_VALID_CONTROL",
    200: "COMPUTE_PATH_UNKNOWN",
    201: "COMPUTE_PATH_INVALID_PLANNER",
    202: "COMPUTE_PATH_TF_ERROR",
    203: "COMPUTE_PATH_START_OUTSIDE_MAP",
    204: "COMPUTE_PATH_GOAL_OUTSIDE_MAP",
    205: "COMPUTE_PATH_START_OCCUPIED",
    206: "COMPUTE_PATH_GOAL_OCCUPIED",
    207: "COMPUTE_PATH_TIMEOUT",
    208: "COMPUTE_PATH_NO_VALID_PATH",
    700: "SPIN_UNKNOWN",
    701: "SPIN_TIMEOUT",
    702: "SPIN_TF_ERROR",
    703: "SPIN_COLLISION_AHEAD",
}
SPIN_TIMEOUT = 701
"""Spin's time_allowance ran out: our ``timeout`` (the request's timeout_s is the allowance)."""

Stopped = Literal["timeout", "canceled"]
"""Why the bridge cancelled a goal itself: its timeout passed, or nav/cancel or a newer goal asked."""


def error_name(code: int) -> str:
    return NAV2_ERROR_CODES.get(code, "UNLISTED")


def nav_outcome(
    action: str, status: int | None, result: Any, stopped: Stopped | None, stop_reason: str
) -> tuple[NavState, str]:
    """Our (state, reason) for a goal that ended with ``status`` (None: no result came back).

    ``stopped`` says whether the bridge cancelled it and why: then CANCELED and ABORTED both end it so
    (a goal preempted on its own server ends ABORTED in Nav2 and in our action server). Nav2's own word
    wins where it ended the goal otherwise: a goal that succeeded just as it was cancelled succeeded.
    """
    if status == GoalStatus.SUCCEEDED:
        return "succeeded", ""
    if status == GoalStatus.ABORTED:
        code = int(getattr(result, "error_code", 0))
        message = str(getattr(result, "error_msg", "")).strip()
        reason = f"Nav2 {action} aborted: error {code} {error_name(code)}" + (
            f": {message}" if message else ""
        )
        if stopped is not None:  # Nav2 aborts a goal it is preempting as often as it cancels it
            return stopped, f"{stop_reason} ({reason})"
        return ("timeout" if code == SPIN_TIMEOUT else "failed"), reason
    if status == GoalStatus.CANCELED:
        if stopped is None:
            return (
                "canceled",
                f"Nav2 {action} canceled the goal (another client, or a newer goal on its server)",
            )
        return stopped, stop_reason
    if status is None:
        what = stop_reason or "no result"
        return (stopped or "failed"), f"{what}; Nav2 {action} sent no result"
    name = GoalStatus(status).name if status in set(GoalStatus) else str(status)
    return "failed", f"Nav2 {action} ended the goal with status {name}"
