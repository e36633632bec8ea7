"""Our nav/goto, nav/spin and nav/cancel served by Nav2's NavigateToPose and Spin action servers.

Semantics are the simulator's (services/sim/adapter.py), which are Nav2's: a request starts an action
and its reply comes when the action ends; a new goto or spin preempts the running one (the bridge
cancels it on Nav2, whichever server runs it, and its reply says ``canceled``); nav/cancel cancels
the action a request id started. Nav2's NavigateToPose has no timeout of its own, so the bridge
cancels it after ``timeout_s`` and replies ``timeout``; Spin gets ``timeout_s`` as its
``time_allowance`` and Nav2 ends it itself.

``path_length_m`` is the distance along the base poses the bridge observed while the action ran
(:meth:`NavBridge.observe_pose`, fed by the pose stream): the coordinator sums it into the search's
path length, as it does with the simulator's.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from sage.common.errors import ErrorCode, SageError
from sage.common.ros2.actions import ActionClient
from sage.common.ros2.node import Ros2ServiceError
from sage.common.ros2.types import Ros2DecodeError, msg_class, time_from_s
from sage.common.schemas import Ack, NavGoal, NavResult, NavSpin, Pose
from sage.services.ros2_bridge.config import ActionSettings
from sage.services.ros2_bridge.nav_codes import Stopped, nav_outcome

NAVIGATE = "nav2_msgs/action/NavigateToPose"
SPIN = "nav2_msgs/action/Spin"

CALL_FAILURES = (TimeoutError, Ros2ServiceError, Ros2DecodeError)
"""What a call to an action server's services raises when it gets no usable answer."""

BasePose = tuple[float, float, float]
"""(x, y, yaw) of the base in the map frame."""


@dataclass
class _Action:
    """One running goal: who asked, on which server, how it is to end, and the path driven so far."""

    request_id: str
    action: str
    client: ActionClient
    handle: Any = None
    stopped: Stopped | None = None
    stop_reason: str = ""
    path_m: float = 0.0
    last_xy: tuple[float, float] | None = None
    cancel_sent: bool = field(default=False)


class NavBridge:
    """Runs one Nav2 goal at a time for the nav/* queryables (handlers run on the request workers)."""

    def __init__(
        self,
        navigate: ActionClient,
        spin: ActionClient,
        settings: ActionSettings,
        map_frame: str,
        base_pose: Callable[[], BasePose | None],
    ) -> None:
        self._navigate = navigate
        self._spin = spin
        self._settings = settings
        self._map_frame = map_frame
        self._base_pose = base_pose
        self._lock = threading.Lock()
        self._active: _Action | None = None

    def observe_pose(self, x: float, y: float) -> None:
        """Add the step to ``(x, y)`` to the running action's path."""
        with self._lock:
            action = self._active
            if action is None:
                return
            if action.last_xy is not None:
                action.path_m += math.hypot(x - action.last_xy[0], y - action.last_xy[1])
            action.last_xy = (x, y)

    # -- requests --------------------------------------------------------------------------------------
    def goto(self, goal: NavGoal) -> NavResult:
        pose = self._base_pose()
        if pose is None:
            raise SageError(ErrorCode.NOT_READY, "no base pose yet (TF map <- base): cannot send a goal")
        yaw = goal.yaw
        if yaw is None:  # keep the arrival heading: the heading of the straight line to the goal
            yaw = math.atan2(goal.y - pose[1], goal.x - pose[0])
        stamped = msg_class("geometry_msgs/msg/PoseStamped")(
            header=msg_class("std_msgs/msg/Header")(stamp=time_from_s(0.0), frame_id=self._map_frame),
            pose=_ros_pose(goal.x, goal.y, yaw),
        )
        message = msg_class(f"{NAVIGATE}_Goal")(pose=stamped, behavior_tree=self._settings.behavior_tree)
        return self._run(goal.request_id, "navigate_to_pose", self._navigate, message, goal.timeout_s)

    def spin(self, spin: NavSpin) -> NavResult:
        t = time_from_s(spin.timeout_s)
        allowance = msg_class("builtin_interfaces/msg/Duration")(sec=t.sec, nanosec=t.nanosec)
        message = msg_class(f"{SPIN}_Goal")(target_yaw=spin.angle_rad, time_allowance=allowance)
        # Nav2 ends a spin at its time allowance itself; the bridge waits a grace period longer
        return self._run(
            spin.request_id, "spin", self._spin, message, spin.timeout_s + self._settings.result_grace_s
        )

    def cancel(self, request_id: str) -> Ack:
        with self._lock:
            action = self._active
        if action is None or action.request_id != request_id:
            return Ack(ok=False, message=f"no running action for request {request_id!r}")
        self._stop(action, "canceled", f"canceled by nav/cancel of request {request_id}")
        return Ack(message=f"request {request_id} canceled")

    def close(self) -> None:
        """Cancel the running goal (the service stops): its pending reply then says canceled."""
        with self._lock:
            action = self._active
        if action is not None:
            self._stop(action, "canceled", "the ros2-bridge service is stopping")

    # -- one goal --------------------------------------------------------------------------------------
    def _run(
        self, request_id: str, name: str, client: ActionClient, goal: Any, timeout_s: float
    ) -> NavResult:
        action = _Action(request_id, name, client)
        pose = self._base_pose()
        if pose is not None:
            action.last_xy = (pose[0], pose[1])
        with self._lock:
            previous, self._active = self._active, action
        if previous is not None:
            self._stop(previous, "canceled", f"preempted by a new {name} goal {request_id or '(no id)'}")
        status: int | None = None
        result: Any = None
        try:
            try:
                handle = client.send_goal(goal, self._settings.send_goal_timeout_s)
            except CALL_FAILURES as exc:
                return self._reply(action, "failed", f"Nav2 {name} server did not take the goal: {exc}")
            if handle is None:
                return self._reply(action, "failed", f"Nav2 {name} server rejected the goal")
            with self._lock:
                action.handle = handle
                stop_early = action.stopped is not None  # preempted or canceled while being sent
            if stop_early:
                self._send_cancel(action)
            try:
                status, result = client.get_result(handle, timeout_s)
            except TimeoutError:
                self._stop(action, "timeout", f"no result within {timeout_s:.1f} s; canceled on Nav2")
                try:
                    status, result = client.get_result(handle, self._settings.result_grace_s)
                except CALL_FAILURES:
                    status = None
            except (Ros2ServiceError, Ros2DecodeError) as exc:
                return self._reply(action, "failed", f"Nav2 {name} result request failed: {exc}")
        finally:
            with self._lock:
                if self._active is action:
                    self._active = None
        state, reason = nav_outcome(name, status, result, action.stopped, action.stop_reason)
        return self._reply(action, state, reason)

    def _stop(self, action: _Action, why: Stopped, reason: str) -> None:
        """Mark ``action`` to end as ``why`` and cancel it on Nav2 once it has a goal id."""
        with self._lock:
            if action.stopped is None:
                action.stopped, action.stop_reason = why, reason
            ready = action.handle is not None
        if ready:
            self._send_cancel(action)

    def _send_cancel(self, action: _Action) -> None:
        with self._lock:
            if action.cancel_sent:
                return
            action.cancel_sent = True
        try:
            action.client.cancel(action.handle, self._settings.cancel_timeout_s)
        except CALL_FAILURES as exc:
            action.stop_reason += f" (Nav2 {action.action} did not take the cancel request: {exc})"

    def _reply(self, action: _Action, state: Any, reason: str) -> NavResult:
        """The result, with the last step (from the newest observed pose to the final one) in the path."""
        pose = self._base_pose()
        final = Pose() if pose is None else Pose.from_xy_yaw(*pose)
        if pose is not None and action.last_xy is not None:
            with self._lock:
                action.path_m += math.hypot(pose[0] - action.last_xy[0], pose[1] - action.last_xy[1])
        return NavResult(state=state, reason=reason, path_length_m=action.path_m, final_pose=final)


def _ros_pose(x: float, y: float, yaw: float) -> Any:
    return msg_class("geometry_msgs/msg/Pose")(
        position=msg_class("geometry_msgs/msg/Point")(x=x, y=y, z=0.0),
        orientation=msg_class("geometry_msgs/msg/Quaternion")(
            x=0.0, y=0.0, z=math.sin(yaw / 2.0), w=math.cos(yaw / 2.0)
        ),
    )
