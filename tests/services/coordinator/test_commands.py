"""The ActionBook: action ids, results, deadlines and the order of outgoing commands."""

from __future__ import annotations

from sage.services.coordinator.commands import ActionBook, CancelCommand, GotoCommand, MemoryQueryCommand


def test_results_deadlines_and_cancellation():
    book = ActionBook(prefix="task7")
    goto = book.goto(1.0, 2.0, 0.5, now_s=10.0, timeout_s=5.0, nav_timeout_s=4.0)
    spin = book.spin(0.3, now_s=10.0, timeout_s=1.0, nav_timeout_s=0.5)
    assert (goto, spin) == ("task7/1", "task7/2")
    assert book.poll(goto, 11.0) is None
    assert book.receive(goto, "succeeded", "arrived")
    assert book.poll(goto, 11.0) == ("succeeded", "arrived")
    assert not book.receive(goto, "failed", "late duplicate")
    # No reply past the deadline: reported as a timeout, and the action is cancelled.
    assert book.poll(spin, 11.5) == ("timeout", "no reply to spin within its deadline")
    assert book.take()[0] == CancelCommand(spin)


def test_cancellations_go_out_first():
    book = ActionBook(prefix="t")
    old = book.goto(0.0, 0.0, 0.0, 0.0, 10.0, 8.0)
    book.take()
    book.emit(MemoryQueryCommand("bed", 10))
    book.goto(1.0, 1.0, 0.0, 1.0, 10.0, 8.0)
    book.cancel(old)
    book.cancel(old)  # already cancelled: nothing more to send
    out = book.take()
    assert isinstance(out[0], CancelCommand) and out[0].action_id == old
    assert [type(c) for c in out[1:]] == [MemoryQueryCommand, GotoCommand]
    assert book.pending_ids == ["t/2"]
    book.cancel_all()
    assert book.take() == [CancelCommand("t/2")] and book.pending_ids == []


def test_path_length_counts_every_action_of_the_task_including_cancelled_ones():
    book = ActionBook()
    book.start_task("t1")
    first = book.goto(1.0, 0.0, 0.0, now_s=0.0, timeout_s=10.0, nav_timeout_s=8.0)
    second = book.goto(2.0, 0.0, 0.0, now_s=1.0, timeout_s=10.0, nav_timeout_s=8.0)
    assert not book.settled
    assert book.receive(first, "succeeded", "arrived", path_length_m=1.5)
    book.cancel(second)  # the core no longer waits for it ...
    assert not book.settled  # ... but its reply still tells how far the base drove
    assert not book.receive(second, "canceled", "preempted", path_length_m=0.25)
    assert book.settled and book.path_length_m == 1.75
    assert not book.receive(second, "canceled", "duplicate", path_length_m=9.0)
    assert book.path_length_m == 1.75
    book.start_task("t2")  # a new task starts from zero and ignores the old task's stragglers
    assert book.path_length_m == 0.0 and book.settled
    assert not book.receive(first, "succeeded", "late", path_length_m=3.0)
    assert book.path_length_m == 0.0
