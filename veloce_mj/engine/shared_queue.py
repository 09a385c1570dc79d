"""Independent tasks shared between this process and a forked copy of it through one queue.

Some single-threaded work of a run splits into independent tasks of uneven length: a cold
start's kernels (:mod:`veloce_mj.engine.split_compile`), a run's plots
(:mod:`veloce_mj.outputs.plot_worker`). :func:`share_out` puts the tasks' indices in a queue
(a pipe filled before the fork: each one-byte read takes one index, so each task goes to one
process) from which this process and a forked copy of it
(:class:`~veloce_mj.engine.forked.ForkedValue`) take them: whichever is free first takes the
next, however long each task turns out to be. This is list scheduling: with the tasks given
longest first, the two finish within about one task of each other, where a split fixed
beforehand from an estimate of each task's cost leaves one waiting for the other whenever
the estimate is off. This process takes the first task before the copy starts. The copy may
wait for a condition before it takes any (``copy_waits``: the plot worker's copy waits until
the run asks for its plots, so that it never competes with a simulating run for the
cores, and then joins at once, mid-task of this process).

What the copy computes comes back pickled. A task the copy took and gave nothing for (it
raised, it was killed) is in neither of the results: the caller decides what becomes of it.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from itertools import chain
from typing import Any

from veloce_mj.engine.forked import ForkedValue

__all__ = ["QUEUE_LIMIT", "share_out"]

#: The most tasks one queue holds (one byte per index).
QUEUE_LIMIT = 255


def share_out(
    count: int,
    here: Callable[[int], Any],
    there: Callable[[int], Any],
    *,
    fork: bool = True,
    copy_waits: Callable[[], object] | None = None,
    keep_signals: bool = False,
) -> tuple[dict[int, Any], dict[int, Any]]:
    """Run tasks ``0 .. count - 1``, each once, shared with a forked copy (module docstring).

    Parameters
    ----------
    count : int
        Number of tasks, at most :data:`QUEUE_LIMIT`; they are taken in index order (give
        the longest first).
    here : callable
        ``here(i)`` runs task ``i`` in this process; its value is returned.
    there : callable
        ``there(i)`` runs task ``i`` in the copy; its value (picklable) is sent back.
    fork : bool, optional
        Share with a copy (when the platform forks and there are two tasks or more);
        False: this process runs every task.
    copy_waits : callable, optional
        Called in the copy before it takes its first task (it blocks until the copy may
        start).
    keep_signals : bool, optional
        The copy keeps this process's SIGINT and SIGTERM dispositions (default: their
        default actions), as :class:`~veloce_mj.engine.forked.ForkedValue`.

    Returns
    -------
    tuple of dict
        ``(done here, done there)``: index -> value. An index in neither: the copy took
        the task and gave no value.

    Raises
    ------
    ValueError
        ``count`` is negative or above :data:`QUEUE_LIMIT`.
    """
    if not 0 <= count <= QUEUE_LIMIT:
        raise ValueError(f"share_out: count must be 0 to {QUEUE_LIMIT}, got {count}")
    read, write = os.pipe()
    try:
        os.write(write, bytes(range(count)))  # far below a pipe's buffer
    finally:
        os.close(write)  # an empty queue then reads as its end
    try:
        taken = _taken(read)
        first = next(taken, None)  # this process's first task, taken before the copy starts

        def copy() -> dict[int, Any]:
            if copy_waits is not None:
                copy_waits()
            return {i: there(i) for i in _taken(read)}

        job = ForkedValue(copy, fork=fork and count > 1, fallback=dict, keep_signals=keep_signals)
        try:
            mine = {i: here(i) for i in chain(() if first is None else (first,), taken)}
            theirs: dict[int, Any] = job.result()
        except BaseException:
            job.cancel()
            raise
    finally:
        os.close(read)
    return mine, theirs


def _taken(queue: int) -> Iterator[int]:
    """The indices this process takes from the queue, one read each, until it is empty."""
    while index := os.read(queue, 1):
        yield index[0]
