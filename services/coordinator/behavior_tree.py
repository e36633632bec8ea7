"""A small behavior-tree engine: trees as data, thin leaves, ticked with a blackboard.

The thesis' tree (appendix A, Figure 26) is a BehaviorTree.CPP tree; this engine has the node kinds it
uses, with the same semantics:

* :class:`Sequence` / :class:`Fallback` remember their running child and resume it on the next tick;
* :class:`ReactiveSequence` / :class:`ReactiveFallback` re-tick their children from the first every
  tick, halting a later child that was running when an earlier one takes over (that is how a detection
  preempts exploration);
* :class:`RepeatUntil` keeps ticking its child until a success or failure predicate holds (the thesis'
  ``KeepRunningUntilObjectFound``);
* leaves: :class:`Condition` (a predicate), :class:`SyncAction` (done in one tick) and
  :class:`StatefulAction` (``on_start`` / ``on_running`` / ``on_halted``, for anything that waits).

Halting a node halts its running descendants, so a preempted navigation leaf gets to cancel its goal.
:func:`render` prints a tree with each node's last status.
"""

from __future__ import annotations

import enum
from abc import ABC, abstractmethod
from collections.abc import Callable
from collections.abc import Sequence as Seq
from typing import ClassVar, Generic, TypeVar

B = TypeVar("B")


class Status(enum.Enum):
    """What a tick returns (BehaviorTree.CPP semantics)."""

    SUCCESS = "success"
    FAILURE = "failure"
    RUNNING = "running"


class Node(ABC, Generic[B]):
    """A tree node; ``tick`` returns its status, ``halt`` stops it if it is running."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.last_status: Status | None = None
        self.running = False

    @property
    def children(self) -> Seq[Node[B]]:
        return ()

    def tick(self, bb: B) -> Status:
        status = self._tick(bb)
        self.running = status is Status.RUNNING
        self.last_status = status
        return status

    def halt(self, bb: B) -> None:
        if self.running:
            self._halt(bb)
            self.running = False
            self.last_status = None

    @abstractmethod
    def _tick(self, bb: B) -> Status: ...

    def _halt(self, bb: B) -> None:
        for child in self.children:
            child.halt(bb)


class _Composite(Node[B]):
    def __init__(self, name: str, children: Seq[Node[B]]) -> None:
        super().__init__(name)
        if not children:
            raise ValueError(f"{type(self).__name__} {name!r} needs at least one child")
        self._children = list(children)

    @property
    def children(self) -> Seq[Node[B]]:
        return self._children

    def _halt_after(self, bb: B, index: int) -> None:
        for child in self._children[index + 1 :]:
            child.halt(bb)


class _Ordered(_Composite[B]):
    """Ticks children in order, resuming the running one, until one returns ``decisive``."""

    decisive: ClassVar[Status]
    exhausted: ClassVar[Status]

    def __init__(self, name: str, children: Seq[Node[B]]) -> None:
        super().__init__(name, children)
        self._index = 0

    def _tick(self, bb: B) -> Status:
        while self._index < len(self._children):
            status = self._children[self._index].tick(bb)
            if status is Status.RUNNING:
                return status
            if status is self.decisive:
                self._index = 0
                return status
            self._index += 1
        self._index = 0
        return self.exhausted

    def _halt(self, bb: B) -> None:
        super()._halt(bb)
        self._index = 0


class Sequence(_Ordered[B]):
    """Ticks children in order, resuming the running one; fails at the first failure."""

    decisive = Status.FAILURE
    exhausted = Status.SUCCESS


class Fallback(_Ordered[B]):
    """Tries children in order, resuming the running one; succeeds at the first success."""

    decisive = Status.SUCCESS
    exhausted = Status.FAILURE


class _Reactive(_Composite[B]):
    """Ticks every child from the first on each tick while they return ``passing``; halts the rest."""

    passing: ClassVar[Status]

    def _tick(self, bb: B) -> Status:
        for i, child in enumerate(self._children):
            status = child.tick(bb)
            if status is not self.passing:
                self._halt_after(bb, i)
                return status
        return self.passing


class ReactiveSequence(_Reactive[B]):
    """Ticks every child from the first on each tick; a failing (or running) child halts the rest."""

    passing = Status.SUCCESS


class ReactiveFallback(_Reactive[B]):
    """Tries every child from the first on each tick; a child that succeeds or runs halts the later ones."""

    passing = Status.FAILURE


class Decorator(Node[B]):
    """A node with exactly one child."""

    def __init__(self, name: str, child: Node[B]) -> None:
        super().__init__(name)
        self.child = child

    @property
    def children(self) -> Seq[Node[B]]:
        return (self.child,)


class RepeatUntil(Decorator[B]):
    """Re-ticks its child until ``success_when`` (SUCCESS) or ``failure_when`` (FAILURE) holds."""

    def __init__(
        self, name: str, child: Node[B], success_when: Callable[[B], bool], failure_when: Callable[[B], bool]
    ) -> None:
        super().__init__(name, child)
        self._success_when = success_when
        self._failure_when = failure_when

    def _tick(self, bb: B) -> Status:
        self.child.tick(bb)
        if self._success_when(bb):
            self.child.halt(bb)
            return Status.SUCCESS
        if self._failure_when(bb):
            self.child.halt(bb)
            return Status.FAILURE
        return Status.RUNNING


class Condition(Node[B]):
    """A leaf that checks a predicate: SUCCESS when it holds, FAILURE otherwise; never RUNNING."""

    def __init__(self, name: str, predicate: Callable[[B], bool]) -> None:
        super().__init__(name)
        self._predicate = predicate

    def _tick(self, bb: B) -> Status:
        return Status.SUCCESS if self._predicate(bb) else Status.FAILURE


class SyncAction(Node[B]):
    """A leaf that does its work within one tick and returns SUCCESS or FAILURE."""

    def __init__(self, name: str, action: Callable[[B], bool]) -> None:
        super().__init__(name)
        self._action = action

    def _tick(self, bb: B) -> Status:
        return Status.SUCCESS if self._action(bb) else Status.FAILURE


class StatefulAction(Node[B]):
    """A leaf that spans ticks: ``on_start`` once, then ``on_running`` until it stops running."""

    def _tick(self, bb: B) -> Status:
        return self.on_running(bb) if self.running else self.on_start(bb)

    def _halt(self, bb: B) -> None:
        self.on_halted(bb)

    @abstractmethod
    def on_start(self, bb: B) -> Status: ...

    @abstractmethod
    def on_running(self, bb: B) -> Status: ...

    def on_halted(self, bb: B) -> None:
        """Called when a running action is preempted; release what it holds (e.g. cancel a goal)."""


def running_leaf(node: Node[B]) -> Node[B] | None:
    """The deepest running node under ``node`` (the leaf doing the work right now), if any."""
    if not node.running:
        return None
    for child in node.children:
        leaf = running_leaf(child)
        if leaf is not None:
            return leaf
    return node


def render(node: Node[B], depth: int = 0) -> str:
    """The tree as indented text, one node per line with its kind and last status ("-": idle or halted)."""
    status = node.last_status.value if node.last_status is not None else "-"
    lines = [f"{'  ' * depth}{type(node).__name__} '{node.name}' [{status}]"]
    lines += [render(child, depth + 1) for child in node.children]
    return "\n".join(lines)
