"""The ROS 2 action protocol (rcl_action) over a :class:`~sage.common.ros2.node.Ros2Node`.

An action ``A`` on name ``n`` is three services and two topics: ``n/_action/send_goal``
(``A_SendGoal``: goal id + goal -> accepted + stamp), ``n/_action/get_result`` (``A_GetResult``: goal id ->
status + result, answered when the goal ends), ``n/_action/cancel_goal`` (``action_msgs/srv/CancelGoal``),
``n/_action/feedback`` (``A_FeedbackMessage``) and ``n/_action/status`` (``action_msgs/msg/GoalStatusArray``,
TRANSIENT_LOCAL). Goal ids are 16-byte UUIDs (uuid4) chosen by the client.

The server runs one goal at a time, as Nav2's servers do: a new goal preempts the running one, which then
ends ABORTED (nav2_util SimpleActionServer aborts the goal it replaces).
"""

from __future__ import annotations

import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any

import numpy as np
import zenoh

from sage.common.ros2.keys import ACTION_STATUS_QOS, action_part_type
from sage.common.ros2.node import Responder, Ros2Node
from sage.common.ros2.types import default_message, is_action, msg_class, stamp_to_s, time_from_s

log = logging.getLogger(__name__)


class GoalStatus(IntEnum):
    """action_msgs/msg/GoalStatus values."""

    UNKNOWN = 0
    ACCEPTED = 1
    EXECUTING = 2
    CANCELING = 3
    SUCCEEDED = 4
    CANCELED = 5
    ABORTED = 6


class CancelReturn(IntEnum):
    """action_msgs/srv/CancelGoal return codes."""

    ERROR_NONE = 0
    ERROR_REJECTED = 1
    ERROR_UNKNOWN_GOAL_ID = 2
    ERROR_GOAL_TERMINATED = 3


TERMINAL = frozenset({GoalStatus.SUCCEEDED, GoalStatus.CANCELED, GoalStatus.ABORTED})

RESULT_TIMEOUT_S = 900.0
"""How long a finished goal's result stays available (rcl_action's default result_timeout)."""


def _uuid(goal_id: bytes) -> Any:
    return msg_class("unique_identifier_msgs/msg/UUID")(uuid=np.frombuffer(goal_id, dtype=np.uint8).copy())


def _goal_id(uuid_msg: Any) -> bytes:
    return bytes(np.asarray(uuid_msg.uuid, dtype=np.uint8))


def _check_action(action_type: str) -> None:
    if not is_action(action_type):
        raise ValueError(f"{action_type!r} is not an action type of the project type store")


# -- server ---------------------------------------------------------------------------------------------------
@dataclass
class ServerGoal:
    """One accepted goal as the execute function sees it."""

    goal: Any
    goal_id: bytes
    stamp: Any
    publish_feedback: Callable[[Any], None]
    status: int = GoalStatus.ACCEPTED
    cancel_requested: bool = False
    preempted: bool = False
    result: Any = None
    ended_s: float = 0.0
    waiters: list[Responder] = field(default_factory=list)


class ActionServer:
    """Serves ``action_type`` on ``action_name``; ``execute(goal) -> (terminal status, result)``.

    ``execute`` runs in the server's worker thread, one goal at a time; it should poll
    ``goal.cancel_requested`` and return CANCELED when it stops for it. A status it returns that is not
    terminal, or an exception, ends the goal ABORTED.
    """

    def __init__(
        self,
        node: Ros2Node,
        action_name: str,
        action_type: str,
        execute: Callable[[ServerGoal], tuple[int, Any]],
    ) -> None:
        _check_action(action_type)
        self._node = node
        self._type = action_type
        self._execute = execute
        self._lock = threading.Lock()
        self._goals: dict[bytes, ServerGoal] = {}
        self._pending: queue.Queue[ServerGoal | None] = queue.Queue()
        self._feedback_type = action_part_type(action_type, "feedback")
        self._feedback = node.publisher(f"{action_name}/_action/feedback", self._feedback_type)
        self._status = node.publisher(
            f"{action_name}/_action/status", "action_msgs/msg/GoalStatusArray", ACTION_STATUS_QOS
        )
        base = f"{action_name}/_action"
        node.serve(f"{base}/send_goal", f"{action_type}_SendGoal", self._on_send_goal)
        node.serve(f"{base}/cancel_goal", "action_msgs/srv/CancelGoal", self._on_cancel)
        node.serve_deferred(f"{base}/get_result", f"{action_type}_GetResult", self._on_get_result)
        self._worker = threading.Thread(target=self._run, name=f"action-{action_name}", daemon=True)
        self._worker.start()
        self._publish_status()

    # -- protocol handlers ------------------------------------------------------------------------------
    def _on_send_goal(self, request: Any) -> Any:
        goal_id = _goal_id(request.goal_id)
        stamp = time_from_s(time.time())
        response = msg_class(f"{self._type}_SendGoal_Response")
        with self._lock:
            if goal_id in self._goals:  # a repeated UUID is a client bug; rcl_action rejects it too
                return response(accepted=False, stamp=stamp)
            goal = ServerGoal(request.goal, goal_id, stamp, lambda fb: self._publish_feedback(goal_id, fb))
            for other in self._goals.values():
                if other.status not in TERMINAL:
                    other.preempted = other.cancel_requested = True
            self._goals[goal_id] = goal
        self._pending.put(goal)
        self._publish_status()
        return response(accepted=True, stamp=stamp)

    def _on_cancel(self, request: Any) -> Any:
        """action_msgs/srv/CancelGoal: a zero id means every goal, a non-zero stamp every goal
        accepted at or before it; both together cancel their union."""
        goal_id = _goal_id(request.goal_info.goal_id)
        before_s = stamp_to_s(request.goal_info.stamp)
        response = msg_class("action_msgs/srv/CancelGoal_Response")
        info = msg_class("action_msgs/msg/GoalInfo")
        canceling: list[Any] = []
        code = CancelReturn.ERROR_NONE
        with self._lock:
            if any(goal_id):
                target = self._goals.get(goal_id)
                if target is None:
                    code = CancelReturn.ERROR_UNKNOWN_GOAL_ID
                elif target.status in TERMINAL:
                    code = CancelReturn.ERROR_GOAL_TERMINATED
            chosen = [
                goal
                for gid, goal in self._goals.items()
                if (not any(goal_id) and before_s == 0.0)
                or gid == goal_id
                or (before_s > 0.0 and stamp_to_s(goal.stamp) <= before_s)
            ]
            for goal in chosen:
                if goal.status in (GoalStatus.ACCEPTED, GoalStatus.EXECUTING):
                    goal.status = GoalStatus.CANCELING
                    goal.cancel_requested = True
                    canceling.append(info(goal_id=_uuid(goal.goal_id), stamp=goal.stamp))
        if code == CancelReturn.ERROR_NONE and not canceling:
            code = (
                CancelReturn.ERROR_REJECTED
            )  # rclcpp: nothing was canceled, so the request as a whole is rejected
        if canceling:
            self._publish_status()
        return response(return_code=code, goals_canceling=canceling)

    def _on_get_result(self, request: Any, responder: Responder) -> None:
        goal_id = _goal_id(request.goal_id)
        with self._lock:
            goal = self._goals.get(goal_id)
            if goal is not None and goal.status not in TERMINAL:
                goal.waiters.append(responder)
                return
        if goal is None:
            responder.reply(
                self._result_response(GoalStatus.UNKNOWN, default_message(f"{self._type}_Result"))
            )
        else:
            responder.reply(self._result_response(goal.status, goal.result))

    def _result_response(self, status: int, result: Any) -> Any:
        return msg_class(f"{self._type}_GetResult_Response")(status=status, result=result)

    # -- execution ----------------------------------------------------------------------------------------
    def _run(self) -> None:
        while (goal := self._pending.get()) is not None:
            with self._lock:
                newer_waiting = not self._pending.empty()
                if goal.status == GoalStatus.CANCELING or goal.preempted or newer_waiting:
                    start = False
                else:
                    goal.status, start = GoalStatus.EXECUTING, True
            if not start:
                self._finish(
                    goal,
                    GoalStatus.CANCELED if goal.status == GoalStatus.CANCELING else GoalStatus.ABORTED,
                    None,
                )
                continue
            self._publish_status()
            try:
                status, result = self._execute(goal)
            except Exception:
                log.exception("executing a %s goal failed", self._type)
                status, result = GoalStatus.ABORTED, None
            if status not in TERMINAL:
                log.warning("execute returned non-terminal status %s; ending the goal ABORTED", status)
                status = GoalStatus.ABORTED
            if goal.preempted and status != GoalStatus.SUCCEEDED:
                status = GoalStatus.ABORTED
            self._finish(goal, status, result)

    def _finish(self, goal: ServerGoal, status: int, result: Any) -> None:
        result_type = f"{self._type}_Result"
        if result is not None and type(result) is not msg_class(result_type):
            log.error(
                "execute returned a %s, not a %s; ending the goal ABORTED", type(result).__name__, result_type
            )
            status, result = GoalStatus.ABORTED, None
        with self._lock:
            goal.status = status
            goal.result = result if result is not None else default_message(result_type)
            goal.ended_s = time.monotonic()
            waiters, goal.waiters = goal.waiters, []
            oldest_s = goal.ended_s - RESULT_TIMEOUT_S
            for gid in [gid for gid, g in self._goals.items() if g.ended_s and g.ended_s < oldest_s]:
                del self._goals[gid]
        for responder in waiters:
            responder.reply(self._result_response(status, goal.result))
        self._publish_status()

    def _publish_feedback(self, goal_id: bytes, feedback: Any) -> None:
        message = msg_class(self._feedback_type)(goal_id=_uuid(goal_id), feedback=feedback)
        self._feedback.publish(message)

    def _publish_status(self) -> None:
        status_msg = msg_class("action_msgs/msg/GoalStatus")
        info = msg_class("action_msgs/msg/GoalInfo")
        with self._lock:
            statuses = [
                status_msg(goal_info=info(goal_id=_uuid(g.goal_id), stamp=g.stamp), status=g.status)
                for g in self._goals.values()
            ]
        try:
            self._status.publish(msg_class("action_msgs/msg/GoalStatusArray")(status_list=statuses))
        except zenoh.ZError as exc:  # the node was closed under a finishing goal
            log.debug("status not published: %s", exc)

    def close(self) -> None:
        """Stop the worker after the running goal (the node undeclares the endpoints)."""
        with self._lock:
            for goal in self._goals.values():
                goal.cancel_requested = True
        self._pending.put(None)
        self._worker.join(timeout=5.0)


# -- client ---------------------------------------------------------------------------------------------------
@dataclass
class GoalHandle:
    """A goal the server accepted; ``status`` follows the server's status topic."""

    goal_id: bytes
    stamp: Any
    status: int = GoalStatus.ACCEPTED
    feedback_callbacks: list[Callable[[Any], None]] = field(default_factory=list)


class ActionClient:
    """Sends goals to, and follows, the action server on ``action_name``."""

    def __init__(self, node: Ros2Node, action_name: str, action_type: str) -> None:
        _check_action(action_type)
        self._node = node
        self._type = action_type
        self._base = f"{action_name}/_action"
        self._lock = threading.Lock()
        self._handles: dict[bytes, GoalHandle] = {}
        node.subscribe(f"{self._base}/feedback", action_part_type(action_type, "feedback"), self._on_feedback)
        node.subscribe(
            f"{self._base}/status", "action_msgs/msg/GoalStatusArray", self._on_status, qos=ACTION_STATUS_QOS
        )

    def send_goal(self, goal_msg: Any, timeout_s: float = 5.0) -> GoalHandle | None:
        """Send ``goal_msg`` under a fresh uuid4; the handle, or None if the server rejected it."""
        goal_id = uuid.uuid4().bytes
        handle = GoalHandle(goal_id, time_from_s(0.0))
        with self._lock:  # registered first: feedback may arrive before the response
            self._handles[goal_id] = handle
        request = msg_class(f"{self._type}_SendGoal_Request")(goal_id=_uuid(goal_id), goal=goal_msg)
        try:
            response = self._node.call(
                f"{self._base}/send_goal", f"{self._type}_SendGoal", request, timeout_s
            )
        except BaseException:
            with self._lock:
                self._handles.pop(goal_id, None)
            raise
        if not response.accepted:
            with self._lock:
                self._handles.pop(goal_id, None)
            return None
        handle.stamp = response.stamp
        return handle

    def get_result(self, handle: GoalHandle, timeout_s: float) -> tuple[int, Any]:
        """Wait for the goal to end: (terminal status, result message)."""
        request = msg_class(f"{self._type}_GetResult_Request")(goal_id=_uuid(handle.goal_id))
        response = self._node.call(f"{self._base}/get_result", f"{self._type}_GetResult", request, timeout_s)
        status = int(response.status)
        with self._lock:
            handle.status = status
            if status in TERMINAL:
                self._handles.pop(handle.goal_id, None)
        return status, response.result

    def cancel(self, handle: GoalHandle, timeout_s: float = 5.0) -> int:
        """Ask the server to cancel the goal; the CancelGoal return code (ERROR_NONE: it is canceling)."""
        info = msg_class("action_msgs/msg/GoalInfo")(goal_id=_uuid(handle.goal_id), stamp=time_from_s(0.0))
        request = msg_class("action_msgs/srv/CancelGoal_Request")(goal_info=info)
        response = self._node.call(
            f"{self._base}/cancel_goal", "action_msgs/srv/CancelGoal", request, timeout_s
        )
        return int(response.return_code)

    def on_feedback(self, handle: GoalHandle, callback: Callable[[Any], None]) -> None:
        """Call ``callback(feedback_msg)`` for each feedback of this goal (on Zenoh's thread: be quick)."""
        with self._lock:
            handle.feedback_callbacks.append(callback)

    def _on_feedback(self, message: Any) -> None:
        with self._lock:
            handle = self._handles.get(_goal_id(message.goal_id))
            callbacks = list(handle.feedback_callbacks) if handle is not None else []
        for callback in callbacks:
            callback(message.feedback)

    def _on_status(self, message: Any) -> None:
        with self._lock:
            for entry in message.status_list:
                handle = self._handles.get(_goal_id(entry.goal_info.goal_id))
                if handle is not None:
                    handle.status = int(entry.status)
