"""A process pool shared by the PSO evaluator and the campaigns, started on first use.

:meth:`WorkerPool.map` runs one batch and keeps its order (a PSO iteration: costs in the
particles' order, so serial and parallel searches agree bitwise); :meth:`WorkerPool.stream`
runs a long list with a bounded number of tasks in flight and hands each result over as it
finishes (a campaign: memory does not grow with the number of runs). The pool lives until
:meth:`WorkerPool.close` (or the end of a ``with`` block), so worker start-up and imports
are paid once. Tasks and their arguments must be picklable (module-level functions, or
instances of module-level classes).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from types import TracebackType
from typing import TypeVar

from veloce_mj.errors import ParameterError
from veloce_mj.interrupts import blocked_for_children, unblock

T = TypeVar("T")
R = TypeVar("R")


class WorkerPool:
    """A ``concurrent.futures`` process pool started at the first task.

    Parameters
    ----------
    max_workers : int or None, optional
        Worker processes (None: ``os.cpu_count()``).
    mp_context : BaseContext or None, optional
        A ``multiprocessing`` context (None: the platform's).
    """

    def __init__(self, max_workers: int | None = None, mp_context: BaseContext | None = None):
        if max_workers is not None and max_workers < 1:
            raise ParameterError(f"max_workers must be >= 1, got {max_workers}")
        self.max_workers = max_workers
        self._mp_context = mp_context
        self._executor: ProcessPoolExecutor | None = None

    def _pool(self) -> ProcessPoolExecutor:
        if self._executor is None:
            self._executor = ProcessPoolExecutor(
                self.max_workers, mp_context=self._mp_context, initializer=ignore_sigint
            )
        return self._executor

    def map(self, fn: Callable[[T], R], items: Sequence[T]) -> list[R]:
        """``[fn(item) for item in items]`` computed in the workers, in the items' order.

        On any exception (Ctrl-C included) the workers are stopped (:meth:`terminate`)."""
        try:
            with blocked_for_children():  # the workers start in the first submission
                results = self._pool().map(fn, items)
            return list(results)
        except BaseException:
            self.terminate()
            raise

    def stream(
        self, fn: Callable[[T], R], items: Iterable[T], on_result: Callable[[R], None], window: int
    ) -> None:
        """Run ``fn`` on every item, at most ``window`` at a time, calling ``on_result`` as
        each finishes (in completion order).

        On any exception (Ctrl-C included) the tasks not started are cancelled, the pool
        is shut down without waiting and the exception propagates.
        """
        pool = self._pool()
        it = iter(items)
        pending: set[Future[R]] = set()

        def submit(count: int) -> set[Future[R]]:
            with blocked_for_children():  # workers start (or restart) in a submission
                return {pool.submit(fn, item) for item in itertools.islice(it, count)}

        try:
            pending = submit(window)
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    on_result(fut.result())
                pending |= submit(len(finished))
        except BaseException:
            for fut in pending:
                fut.cancel()
            self.terminate()
            raise

    def close(self) -> None:
        """Shut the pool down, waiting for running tasks (a later task starts a new one)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def terminate(self, grace: float = 5.0) -> None:
        """Stop now: cancel what has not started, terminate the workers (SIGTERM, then SIGKILL
        after ``grace`` s) and join them, so that no process is left behind and the
        interpreter's exit does not wait on a pool stuck mid-task (a Ctrl-C used to leave
        ``veloce tune`` hanging there)."""
        executor, self._executor = self._executor, None
        if executor is None:
            return
        # the worker processes: concurrent.futures keeps them in this (private) mapping
        processes = list((getattr(executor, "_processes", None) or {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()
        for proc in processes:
            proc.join(grace)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc_type is None:
            self.close()
        else:  # an error or Ctrl-C: do not wait for the running tasks
            self.terminate()


def ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (it stops the workers), so a
    worker never dies half-way through a task on its own KeyboardInterrupt; SIGTERM gets its
    default action back (a forked worker would inherit the CLI's handler, and the parent's
    :meth:`WorkerPool.terminate` must end it at once). The worker started with both signals
    blocked (:func:`~veloce_mj.interrupts.blocked_for_children`): unblocked once set."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    unblock()
