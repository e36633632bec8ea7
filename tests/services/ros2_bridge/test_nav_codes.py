"""Nav2 goal status and Jazzy error codes mapped to our NavResult states and reasons."""

from __future__ import annotations

from sage.common.ros2.actions import GoalStatus
from sage.common.ros2.types import msg_class
from sage.services.ros2_bridge.nav_codes import nav_outcome


def result(action: str, code: int, message: str = "") -> object:
    return msg_class(f"nav2_msgs/action/{action}_Result")(
        **(
            {"total_elapsed_time": msg_class("builtin_interfaces/msg/Duration")(sec=0, nanosec=0)}
            if action == "Spin"
            else {}
        ),
        error_code=code,
        error_msg=message,
    )


def test_succeeded_is_succeeded_even_when_the_bridge_was_cancelling() -> None:
    assert nav_outcome("navigate_to_pose", GoalStatus.SUCCEEDED, None, "timeout", "late") == ("succeeded", "")


def test_aborted_names_the_jazzy_error_code_and_message() -> None:
    outcome = nav_outcome(
        "navigate_to_pose",
        GoalStatus.ABORTED,
        result("NavigateToPose", 104, "Failed to make progress"),
        None,
        "",
    )
    assert outcome == (
        "failed",
        "Nav2 navigate_to_pose aborted: error 104 FOLLOW_PATH_PATIENCE_EXCEEDED: Failed to make progress",
    )
    planner = nav_outcome("navigate_to_pose", GoalStatus.ABORTED, result("NavigateToPose", 206), None, "")
    assert planner == ("failed", "Nav2 navigate_to_pose aborted: error 206 COMPUTE_PATH_GOAL_OCCUPIED")


def test_a_spin_out_of_time_allowance_is_a_timeout() -> None:
    assert nav_outcome("spin", GoalStatus.ABORTED, result("Spin", 701), None, "") == (
        "timeout",
        "Nav2 spin aborted: error 701 SPIN_TIMEOUT",
    )
    assert nav_outcome("spin", GoalStatus.ABORTED, result("Spin", 703), None, "")[0] == "failed"


def test_canceled_says_who_cancelled() -> None:
    assert nav_outcome("spin", GoalStatus.CANCELED, None, "timeout", "no result within 3.0 s") == (
        "timeout",
        "no result within 3.0 s",
    )
    assert nav_outcome("spin", GoalStatus.CANCELED, None, "canceled", "preempted") == (
        "canceled",
        "preempted",
    )
    assert nav_outcome("spin", GoalStatus.ABORTED, result("Spin", 700), "canceled", "preempted") == (
        "canceled",
        "preempted (Nav2 spin aborted: error 700 SPIN_UNKNOWN)",
    )
    state, reason = nav_outcome("spin", GoalStatus.CANCELED, None, None, "")
    assert state == "canceled" and "another client" in reason


def test_no_result_and_odd_statuses_fail() -> None:
    assert nav_outcome("spin", None, None, "timeout", "no result within 3.0 s") == (
        "timeout",
        "no result within 3.0 s; Nav2 spin sent no result",
    )
    assert nav_outcome("spin", GoalStatus.EXECUTING, None, None, "") == (
        "failed",
        "Nav2 spin ended the goal with status EXECUTING",
    )
