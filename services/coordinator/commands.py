"""What the coordinator core asks the outside world to do, and how it keeps track of the answers.

``CoordinatorCore.tick`` returns a list of commands; :func:`sage.services.coordinator.ports.dispatch`
hands each to the run mode's :class:`~sage.services.coordinator.ports.WorldPort` (the Zenoh adapter or the
synchronous runner): navigation requests go to ``nav/goto`` and ``nav/spin`` and their outcome comes back
through ``on_action_result``; memory queries go to ``memory/query`` and come back through
``on_memory_nodes``. :class:`ActionBook` is the core's side of that conversation: ids, deadlines, received
results, and the motion each action reports (a task's path length is the sum of what its actions report,
cancelled ones included, so both run modes measure a query the same way).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Literal

log = logging.getLogger(__name__)

ActionState = Literal["succeeded", "failed", "timeout", "canceled"]
ACTION_STATES: tuple[ActionState, ...] = ("succeeded", "failed", "timeout", "canceled")


@dataclass(frozen=True)
class GotoCommand:
    """Navigate the base to a pose in the map frame (``nav/goto``) within the navigation's time limit."""

    action_id: str
    x_m: float
    y_m: float
    yaw_rad: float
    nav_timeout_s: float


@dataclass(frozen=True)
class SpinCommand:
    """Turn in place by a relative angle, counter-clockwise positive (``nav/spin``)."""

    action_id: str
    angle_rad: float
    nav_timeout_s: float


@dataclass(frozen=True)
class CancelCommand:
    """Cancel a navigation request that is still running."""

    action_id: str


@dataclass(frozen=True)
class MemoryQueryCommand:
    """Ask the memory for its best nodes for a prompt (``memory/query``); answered by ``on_memory_nodes``."""

    prompt: str
    top_k: int


@dataclass(frozen=True)
class PublishPromptCommand:
    """Publish the task's prompts on ``task/prompt`` (latest kept for late joiners)."""

    task_id: str
    prompt: str
    zero_shot_prompt: str | None


@dataclass(frozen=True)
class CaptureCommand:
    """Save the current camera image (with the detector's overlay) as evidence of a confirmed target."""

    task_id: str
    prompt: str
    target_xyz: tuple[float, float, float]
    score: float


Command = (
    GotoCommand | SpinCommand | CancelCommand | MemoryQueryCommand | PublishPromptCommand | CaptureCommand
)


@dataclass
class _Pending:
    kind: Literal["goto", "spin"]
    deadline_s: float


@dataclass
class ActionBook:
    """Outgoing commands of one tick, pending navigation actions and their results."""

    prefix: str = "action"
    outbox: list[Command] = field(default_factory=list)
    path_length_m: float = 0.0
    """Motion reported by the results of this task's actions so far (``NavResult.path_length_m``)."""
    _pending: dict[str, _Pending] = field(default_factory=dict)
    _results: dict[str, tuple[ActionState, str]] = field(default_factory=dict)
    _unanswered: set[str] = field(default_factory=set)
    _counter: int = 0

    def start_task(self, prefix: str) -> None:
        """Ids of a new task start with ``prefix``; its path length starts at zero."""
        self.prefix = prefix
        self.path_length_m = 0.0
        self._unanswered.clear()

    @property
    def settled(self) -> bool:
        """Every action sent in this task has reported how it ended (cancelled ones too)."""
        return not self._unanswered

    def _new_id(self) -> str:
        self._counter += 1
        action_id = f"{self.prefix}/{self._counter}"
        self._unanswered.add(action_id)
        return action_id

    def goto(
        self, x_m: float, y_m: float, yaw_rad: float, now_s: float, timeout_s: float, nav_timeout_s: float
    ) -> str:
        """Send a goto the navigation gives up after ``nav_timeout_s``; a result is expected before
        ``now_s + timeout_s`` (else the core cancels it and counts a timeout)."""
        action_id = self._new_id()
        self.outbox.append(GotoCommand(action_id, x_m, y_m, yaw_rad, nav_timeout_s))
        self._pending[action_id] = _Pending("goto", now_s + timeout_s)
        return action_id

    def spin(self, angle_rad: float, now_s: float, timeout_s: float, nav_timeout_s: float) -> str:
        """Send a relative spin (see :meth:`goto` for the two time limits)."""
        action_id = self._new_id()
        self.outbox.append(SpinCommand(action_id, angle_rad, nav_timeout_s))
        self._pending[action_id] = _Pending("spin", now_s + timeout_s)
        return action_id

    def emit(self, command: Command) -> None:
        """Send a command that expects no result (memory query, prompt, capture)."""
        self.outbox.append(command)

    def receive(self, action_id: str, state: ActionState, reason: str, path_length_m: float = 0.0) -> bool:
        """Record the outcome of a pending action; False (and ignored) for unknown or finished ids.

        The motion an action of this task reports counts towards the task's path even when the core no
        longer waits for it (cancelled, timed out), since the base did move.
        """
        if action_id in self._unanswered:
            self._unanswered.discard(action_id)
            self.path_length_m += path_length_m
        if action_id not in self._pending:
            log.debug("ignoring result %s for unknown or finished action %s", state, action_id)
            return False
        del self._pending[action_id]
        self._results[action_id] = (state, reason)
        return True

    def poll(self, action_id: str, now_s: float) -> tuple[ActionState, str] | None:
        """The action's outcome once known; past its deadline it is cancelled and reported as a timeout."""
        if action_id in self._results:
            return self._results.pop(action_id)
        pending = self._pending.get(action_id)
        if pending is None:
            return ("canceled", "unknown action")
        if now_s > pending.deadline_s:
            del self._pending[action_id]
            self.outbox.append(CancelCommand(action_id))
            return ("timeout", f"no reply to {pending.kind} within its deadline")
        return None

    def cancel(self, action_id: str) -> None:
        """Cancel a still-pending action (halted leaf); nothing to do once it has finished."""
        self._results.pop(action_id, None)
        if self._pending.pop(action_id, None) is not None:
            self.outbox.append(CancelCommand(action_id))

    def cancel_all(self) -> None:
        """Cancel every pending action and forget unread results (end of a task)."""
        for action_id in list(self._pending):
            self.cancel(action_id)
        self._results.clear()

    def take(self) -> list[Command]:
        """This tick's commands, cancellations first so that a new goal is never cancelled by mistake."""
        out, self.outbox = self.outbox, []
        return [c for c in out if isinstance(c, CancelCommand)] + [
            c for c in out if not isinstance(c, CancelCommand)
        ]

    @property
    def pending_ids(self) -> list[str]:
        """Actions sent and not answered yet."""
        return list(self._pending)
