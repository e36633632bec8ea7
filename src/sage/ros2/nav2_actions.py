"""Nav2's ``NavigateToPose`` and ``Spin`` action servers on the simulated base (the robot double's side).

Each accepted goal starts a navigation action of :class:`~sage.services.sim.core.SimCore` and is polled
until that action ends; feedback goes out while it runs, a cancel request cancels it, and the result
carries Nav2 Jazzy's status and error codes:

==========================================  =========  ==================================================
simulated outcome                           status     ``error_code``
==========================================  =========  ==================================================
succeeded                                   SUCCEEDED  0
canceled on request                         CANCELED   0
preempted by a newer goal                   ABORTED    0 (Nav2's servers abort the old goal, empty result)
no path / goal outside map / goal occupied  ABORTED    208 / 204 / 206 (ComputePathToPose's codes)
blocked (no progress)                       ABORTED    105 FAILED_TO_MAKE_PROGRESS (FollowPath's)
navigation timeout                          ABORTED    107 CONTROLLER_TIMED_OUT (FollowPath's); Spin: 701
goal in a frame other than map or odom      ABORTED    202 TF_ERROR (ComputePathToPose's)
a behavior tree, a bad goal                 ABORTED    0 with error_msg (Jazzy's navigator aborts these)
==========================================  =========  ==================================================

Jazzy's ``NavigateToPose`` result defines no codes of its own (only NONE): ``bt_navigator`` reports
the failing BT node's code (its ``error_code_names``), hence the planner's and the controller's codes.
Those two actions are not in the project typestore, so their codes are written here, from nav2_msgs'
``ComputePathToPose.action`` and ``FollowPath.action`` (Jazzy). ``Spin`` has its own (700-703).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from sage.common.ros2.actions import ActionServer, GoalStatus, ServerGoal
from sage.common.ros2.node import Ros2Node
from sage.common.ros2.types import msg_class, time_from_s
from sage.ros2 import messages
from sage.ros2.config import RobotDoubleConfig
from sage.services.sim.core import SimCore
from sage.services.sim.navigation import ActionStatus

NAVIGATE_TO_POSE = "nav2_msgs/action/NavigateToPose"
SPIN = "nav2_msgs/action/Spin"

NONE = 0
COMPUTE_PATH_TF_ERROR = 202
COMPUTE_PATH_GOAL_OUTSIDE_MAP = 204
COMPUTE_PATH_GOAL_OCCUPIED = 206
COMPUTE_PATH_NO_VALID_PATH = 208
FOLLOW_PATH_UNKNOWN = 100
FOLLOW_PATH_FAILED_TO_MAKE_PROGRESS = 105
FOLLOW_PATH_CONTROLLER_TIMED_OUT = 107
SPIN_UNKNOWN = 700
SPIN_TIMEOUT = 701


@dataclass(frozen=True)
class ErrorCodes:
    """The error code of each way a simulated action can fail, for one Nav2 action."""

    failed: dict[str, int]
    unknown: int
    timeout: int


NAVIGATE_CODES = ErrorCodes(
    failed={
        "no_path": COMPUTE_PATH_NO_VALID_PATH,
        "goal_outside_map": COMPUTE_PATH_GOAL_OUTSIDE_MAP,
        "goal_in_obstacle": COMPUTE_PATH_GOAL_OCCUPIED,
        "blocked": FOLLOW_PATH_FAILED_TO_MAKE_PROGRESS,
    },
    unknown=FOLLOW_PATH_UNKNOWN,
    timeout=FOLLOW_PATH_CONTROLLER_TIMED_OUT,
)
SPIN_CODES = ErrorCodes(failed={}, unknown=SPIN_UNKNOWN, timeout=SPIN_TIMEOUT)


@dataclass(frozen=True)
class Outcome:
    """A finished goal: its action_msgs status and Nav2's error code and message."""

    status: int
    error_code: int
    error_msg: str


def duration(seconds: float) -> object:
    t = time_from_s(max(0.0, seconds))
    return msg_class("builtin_interfaces/msg/Duration")(sec=t.sec, nanosec=t.nanosec)


def duration_s(msg: Any) -> float:
    return float(msg.sec) + float(msg.nanosec) * 1e-9


def goal_yaw(q: Any) -> float:
    """Heading of a goal orientation; a quaternion that is not a unit one is refused (ValueError)."""
    x, y, z, w = (float(getattr(q, c)) for c in ("x", "y", "z", "w"))
    if (
        not all(math.isfinite(c) for c in (x, y, z, w))
        or abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) > 1e-3
    ):
        raise ValueError(f"goal orientation ({x}, {y}, {z}, {w}) is not a unit quaternion")
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def outcome(status: ActionStatus, codes: ErrorCodes, preempted: bool = False) -> Outcome:
    """Nav2's ending of a goal whose simulated action ended with ``status`` (``preempted``: because the
    action server took a newer goal, which cancels this one first)."""
    message = status.message or status.reason
    if preempted and status.state != "succeeded":
        return Outcome(GoalStatus.ABORTED, NONE, "preempted by a new goal")
    if status.state == "succeeded":
        return Outcome(GoalStatus.SUCCEEDED, NONE, "")
    if status.state == "canceled":
        preempted = status.reason == "preempted"
        return Outcome(GoalStatus.ABORTED if preempted else GoalStatus.CANCELED, NONE, message)
    if status.state == "timeout":
        return Outcome(GoalStatus.ABORTED, codes.timeout, message)
    return Outcome(GoalStatus.ABORTED, codes.failed.get(status.reason, codes.unknown), message)


class Nav2Actions:
    """Serves ``navigate_to_pose`` and ``spin`` on a :class:`SimCore` stepped by another thread.

    ``lock`` is the lock the stepping thread holds while it steps; ``stopping`` says the process is
    shutting down (a running goal is then canceled and ends CANCELED).
    """

    def __init__(
        self,
        node: Ros2Node,
        core: SimCore,
        lock: threading.Lock,
        config: RobotDoubleConfig,
        stopping: Callable[[], bool],
    ) -> None:
        self.core = core
        self.lock = lock
        self.config = config
        self.stopping = stopping
        self._nav_result = msg_class(f"{NAVIGATE_TO_POSE}_Result")
        self._spin_result = msg_class(f"{SPIN}_Result")
        self.servers = [
            ActionServer(node, config.topics.navigate_to_pose, NAVIGATE_TO_POSE, self._navigate),
            ActionServer(node, config.topics.spin, SPIN, self._spin),
        ]

    # -- navigate_to_pose --------------------------------------------------------------------------------
    def _navigate(self, goal: ServerGoal) -> tuple[int, object]:
        request = goal.goal
        frames = self.config.frames
        frame = request.pose.header.frame_id
        if frame not in ("", frames.map, frames.odom):  # odom coincides with map on the double
            return self._nav_end(
                Outcome(
                    GoalStatus.ABORTED,
                    COMPUTE_PATH_TF_ERROR,
                    f"goal frame {frame!r}: the robot double navigates in {frames.map!r} (or {frames.odom!r})",
                )
            )
        if request.behavior_tree:
            return self._nav_end(
                Outcome(
                    GoalStatus.ABORTED,
                    NONE,
                    "the robot double runs its built-in navigator and loads no behavior tree",
                )
            )
        position = request.pose.pose.position
        try:
            yaw = goal_yaw(request.pose.pose.orientation)
            start = self._start(lambda: self.core.goto(position.x, position.y, yaw))
        except ValueError as exc:
            return self._nav_end(Outcome(GoalStatus.ABORTED, NONE, str(exc)))
        target = (float(position.x), float(position.y))
        status = self._follow(goal, start, lambda: self._nav_feedback(goal, start[1], target))
        return self._nav_end(outcome(status, NAVIGATE_CODES, goal.preempted))

    def _nav_feedback(self, goal: ServerGoal, started_s: float, target: tuple[float, float]) -> None:
        with self.lock:
            x, y, yaw = self.core.base_pose()
            now = self.core.time_s
        remaining = math.hypot(target[0] - x, target[1] - y)
        pose = msg_class("geometry_msgs/msg/PoseStamped")(
            header=messages.header(now, self.config.frames.map),
            pose=msg_class("geometry_msgs/msg/Pose")(
                position=msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
                orientation=msg_class("geometry_msgs/msg/Quaternion")(
                    x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)
                ),
            ),
        )
        goal.publish_feedback(
            msg_class(f"{NAVIGATE_TO_POSE}_Feedback")(
                current_pose=pose,
                navigation_time=duration(now - started_s),
                estimated_time_remaining=duration(remaining / self.config.sim.base.max_linear_speed_mps),
                number_of_recoveries=0,
                distance_remaining=remaining,
            )
        )

    def _nav_end(self, end: Outcome) -> tuple[int, object]:
        return end.status, self._nav_result(error_code=end.error_code, error_msg=end.error_msg)

    # -- spin ------------------------------------------------------------------------------------------
    def _spin(self, goal: ServerGoal) -> tuple[int, object]:
        request = goal.goal
        allowance = duration_s(request.time_allowance)
        timeout = allowance if allowance > 0.0 else None  # 0: the simulator's default spin timeout
        try:
            action, started_s = self._start(lambda: self.core.spin(float(request.target_yaw), timeout))
        except ValueError as exc:
            return self._spin_end(Outcome(GoalStatus.ABORTED, SPIN_UNKNOWN, str(exc)), 0.0)
        turned = [0.0]
        with self.lock:
            last_yaw = [self.core.base_pose()[2]]

        def feedback() -> None:
            with self.lock:
                yaw = self.core.base_pose()[2]
            turned[0] += abs(math.remainder(yaw - last_yaw[0], 2.0 * math.pi))
            last_yaw[0] = yaw
            goal.publish_feedback(msg_class(f"{SPIN}_Feedback")(angular_distance_traveled=turned[0]))

        status = self._follow(goal, (action, started_s), feedback)
        elapsed = (status.ended_s if status.ended_s is not None else self.core.time_s) - started_s
        return self._spin_end(outcome(status, SPIN_CODES, goal.preempted), elapsed)

    def _spin_end(self, end: Outcome, elapsed_s: float) -> tuple[int, object]:
        return end.status, self._spin_result(
            total_elapsed_time=duration(elapsed_s), error_code=end.error_code, error_msg=end.error_msg
        )

    # -- shared ----------------------------------------------------------------------------------------
    def _start(self, start: Callable[[], int]) -> tuple[int, float]:
        """Start a simulated action (it preempts any running one); its id and sim start time."""
        with self.lock:
            return start(), self.core.time_s

    def _follow(
        self, goal: ServerGoal, action: tuple[int, float], feedback: Callable[[], None]
    ) -> ActionStatus:
        """Poll the simulated action until it ends, with feedback; a cancel request cancels it."""
        action_id = action[0]
        period = 1.0 / self.config.feedback_rate_hz
        next_feedback = time.monotonic()
        while True:
            with self.lock:
                status = self.core.action_status(action_id)
                if not status.done and (goal.cancel_requested or self.stopping()):
                    status = self.core.cancel(action_id)
            if status.done:
                return status
            if time.monotonic() >= next_feedback:
                feedback()
                next_feedback += period
            time.sleep(self.config.nav_poll_s)
