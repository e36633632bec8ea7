"""The behavior-tree engine: memory and reactive composites, preemption by halting, repeat-until."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from sage.services.coordinator.behavior_tree import (
    Condition,
    Fallback,
    ReactiveFallback,
    ReactiveSequence,
    RepeatUntil,
    Sequence,
    StatefulAction,
    Status,
    SyncAction,
    render,
    running_leaf,
)


@dataclass
class Board:
    flags: dict[str, bool] = field(default_factory=dict)
    log: list[str] = field(default_factory=list)


class Wait(StatefulAction[Board]):
    """Runs for ``ticks`` ticks, then succeeds; records start, halt and finish."""

    def __init__(self, name: str, ticks: int) -> None:
        super().__init__(name)
        self.ticks = ticks
        self.left = 0

    def on_start(self, bb: Board) -> Status:
        bb.log.append(f"start {self.name}")
        self.left = self.ticks
        return self.on_running(bb)

    def on_running(self, bb: Board) -> Status:
        self.left -= 1
        if self.left > 0:
            return Status.RUNNING
        bb.log.append(f"done {self.name}")
        return Status.SUCCESS

    def on_halted(self, bb: Board) -> None:
        bb.log.append(f"halt {self.name}")


def flag(name: str) -> Condition[Board]:
    return Condition(name, lambda bb: bb.flags.get(name, False))


def test_sequence_resumes_the_running_child_without_rechecking_earlier_ones():
    def note(b: Board) -> bool:
        b.log.append("after")
        return True

    bb = Board(flags={"go": True})
    tree = Sequence("s", [flag("go"), Wait("w", 3), SyncAction("after", note)])
    assert tree.tick(bb) is Status.RUNNING
    bb.flags["go"] = False  # a memory sequence does not look back
    assert tree.tick(bb) is Status.RUNNING
    assert tree.tick(bb) is Status.SUCCESS
    assert bb.log == ["start w", "done w", "after"]


def test_reactive_sequence_rechecks_and_halts_on_failure():
    bb = Board(flags={"ok": True})
    tree = ReactiveSequence("r", [flag("ok"), Wait("w", 5)])
    assert tree.tick(bb) is Status.RUNNING
    bb.flags["ok"] = False
    assert tree.tick(bb) is Status.FAILURE
    assert bb.log == ["start w", "halt w"]


def test_reactive_fallback_preempts_a_running_later_child():
    bb = Board()
    detect = Sequence("detect", [flag("seen"), Wait("approach", 3)])
    explore = Wait("explore", 10)
    tree = ReactiveFallback("detect or explore", [detect, explore])
    assert tree.tick(bb) is Status.RUNNING
    assert running_leaf(tree) is explore
    bb.flags["seen"] = True
    assert tree.tick(bb) is Status.RUNNING
    # The later child is halted after the earlier one has started (ActionBook.take then sends the
    # cancellation of the old goal before the new goal).
    assert bb.log == ["start explore", "start approach", "halt explore"]
    assert running_leaf(tree).name == "approach"  # type: ignore[union-attr]
    bb.flags["seen"] = False  # the running detection sequence is not re-checked from its condition
    assert tree.tick(bb) is Status.RUNNING
    assert tree.tick(bb) is Status.SUCCESS


def test_fallback_tries_in_order_and_remembers():
    bb = Board()
    tree = Fallback("f", [flag("a"), Wait("b", 2)])
    assert tree.tick(bb) is Status.RUNNING
    bb.flags["a"] = True
    assert tree.tick(bb) is Status.SUCCESS  # resumed b, did not re-check a
    assert bb.log == ["start b", "done b"]


def test_repeat_until_keeps_going_until_a_predicate_holds():
    bb = Board()
    count = {"n": 0}

    def step(b: Board) -> bool:
        count["n"] += 1
        b.flags["found"] = count["n"] == 3
        return count["n"] % 2 == 0  # failures and successes alike are repeated

    tree = RepeatUntil("until", SyncAction("step", step), lambda b: b.flags["found"], lambda b: False)
    assert [tree.tick(bb) for _ in range(3)] == [Status.RUNNING, Status.RUNNING, Status.SUCCESS]
    stop = RepeatUntil("until", Wait("w", 10), lambda b: False, lambda b: b.flags.get("stop", False))
    assert stop.tick(bb) is Status.RUNNING
    bb.flags["stop"] = True
    assert stop.tick(bb) is Status.FAILURE
    assert bb.log[-1] == "halt w"


def test_render_shows_kinds_and_last_status():
    bb = Board()
    tree = Sequence("root", [Wait("w", 2)])
    tree.tick(bb)
    assert render(tree).splitlines() == ["Sequence 'root' [running]", "  Wait 'w' [running]"]
    tree.halt(bb)
    assert render(tree).splitlines() == ["Sequence 'root' [-]", "  Wait 'w' [-]"]


def test_composites_need_children():
    with pytest.raises(ValueError, match="at least one child"):
        Sequence("empty", [])
