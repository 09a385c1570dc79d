"""veloce_mj.engine.shared_queue: tasks taken from one queue by this process and a forked
copy. Every task runs once, on one side; this process takes the first; the copy waits for
its condition and then joins mid-task; a copy that fails leaves the tasks it took in neither
result; the count is bounded. Exact checks (sets of indices, values)."""

from __future__ import annotations

import os
import select

import pytest

from veloce_mj.engine.forked import can_fork
from veloce_mj.engine.shared_queue import QUEUE_LIMIT, share_out

forks = pytest.mark.skipif(not can_fork(), reason="the platform does not fork (Linux only)")


class _Signal:
    """A one-way signal through a pipe, across a fork: :meth:`give` in one process,
    :meth:`wait` in the other (at most 60 s, then it fails)."""

    def __init__(self) -> None:
        self.read, self.write = os.pipe()

    def give(self) -> None:
        os.write(self.write, b"x")

    def wait(self) -> None:
        ready, _, _ = select.select([self.read], [], [], 60.0)
        assert ready, "no signal within 60 s"

    def close(self) -> None:
        os.close(self.read)
        os.close(self.write)


@forks
def test_every_task_runs_once_and_this_process_takes_the_first():
    """40 tasks; the first one here waits until the copy has run one, so both sides run
    some: the two results' indices are 0-39 without repeats, each value its task's."""
    copy_ran = _Signal()

    def here(i: int) -> str:
        if i == 0:
            copy_ran.wait()
        return f"here {i}"

    def there(i: int) -> str:
        copy_ran.give()
        return f"there {i}"

    try:
        mine, theirs = share_out(40, here, there)
    finally:
        copy_ran.close()
    assert 0 in mine and theirs
    assert sorted([*mine, *theirs]) == list(range(40))
    assert all(v == f"here {i}" for i, v in mine.items())
    assert all(v == f"there {i}" for i, v in theirs.items())


@forks
def test_the_copy_takes_nothing_before_it_may_start_then_joins_at_once():
    """The copy waits for a signal this process gives in its third task, and this task
    waits until the copy has run one: the first three are here, the copy's start at once
    (mid-task of this process), every task run once."""
    may_start, copy_ran = _Signal(), _Signal()

    def here(i: int) -> int:
        if i == 2:
            may_start.give()
            copy_ran.wait()
        return i

    def there(i: int) -> int:
        copy_ran.give()
        return -i

    try:
        mine, theirs = share_out(8, here, there, copy_waits=may_start.wait)
    finally:
        may_start.close()
        copy_ran.close()
    assert {0, 1, 2} <= set(mine) and theirs and min(theirs) > 2
    assert sorted([*mine, *theirs]) == list(range(8))
    assert all(v == -i for i, v in theirs.items())


@forks
def test_the_tasks_a_failed_copy_took_are_in_neither_result():
    """A copy that raises on its first task: that task is in neither result, every other
    one ran here."""
    copy_ran = _Signal()

    def here(i: int) -> int:
        if i == 0:
            copy_ran.wait()
        return i

    def there(i: int) -> int:
        copy_ran.give()
        raise RuntimeError("a copy's failure")

    try:
        mine, theirs = share_out(6, here, there)
    finally:
        copy_ran.close()
    assert theirs == {}
    assert len(mine) == 5 and set(mine) < set(range(6)) and 0 in mine


def test_without_a_fork_this_process_runs_every_task():
    parent = os.getpid()
    mine, theirs = share_out(5, lambda i: (i, os.getpid()), lambda i: None, fork=False)
    assert mine == {i: (i, parent) for i in range(5)} and theirs == {}


@forks
def test_an_error_here_is_raised_and_the_copy_is_killed_and_reaped():
    """An error in this process's task, raised while the copy is in one of its own: it is
    raised here, and the copy (its pid sent through a pipe) is gone."""
    read, write = os.pipe()

    def here(i: int) -> int:
        ready, _, _ = select.select([read], [], [], 60.0)
        assert ready, "the copy took no task"
        raise ValueError("task failed here")

    def there(i: int) -> int:
        os.write(write, str(os.getpid()).encode())
        select.select([], [], [], 60.0)  # busy in its task until killed
        return i

    try:
        with pytest.raises(ValueError, match="task failed here"):
            share_out(3, here, there)
        copy = int(os.read(read, 64))
    finally:
        os.close(read)
        os.close(write)
    with pytest.raises(ProcessLookupError):
        os.kill(copy, 0)  # killed and reaped: no such process


@pytest.mark.parametrize("count", [-1, QUEUE_LIMIT + 1])
def test_a_count_outside_the_queue_is_refused(count):
    with pytest.raises(ValueError, match=f"0 to {QUEUE_LIMIT}, got {count}"):
        share_out(count, lambda i: i, lambda i: i)


def test_no_task_runs_nothing():
    assert share_out(0, lambda i: i, lambda i: i) == ({}, {})
