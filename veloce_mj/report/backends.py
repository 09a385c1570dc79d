"""Where the report's runs execute: in this process, a local process pool, or Ray tasks.

The same two backends as ``veloce sweep`` (:mod:`veloce_mj.design.campaigns.backends`):
``"process"`` is the shared :class:`~veloce_mj.design.worker_pool.WorkerPool` (``spawn``
workers, started once, at most ``2 x workers`` tasks in flight); ``"ray"`` submits the same
function as Ray tasks (``ray.init()`` locally with ``workers`` CPUs, or connected to
``address``, an existing cluster; the optional extra ``veloce-mj[ray]``, imported only then).
Both hand each result over as it finishes. The functions here are generic (a picklable
module-level ``fn`` over picklable items); :func:`veloce_mj.report.runner.run_tasks` uses
them with :func:`~veloce_mj.report.runner.run_task`, which never raises for a failing run.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import TypeVar

from veloce_mj.design.campaigns.backends import BACKENDS, run_on_ray
from veloce_mj.design.worker_pool import WorkerPool
from veloce_mj.errors import ParameterError

T = TypeVar("T")
R = TypeVar("R")

__all__ = ["BACKENDS", "check_backend", "run_in_process", "run_on_pool", "run_on_ray"]


def check_backend(backend: str) -> None:
    """Raise :class:`ParameterError` unless ``backend`` is one of :data:`BACKENDS`."""
    if backend not in BACKENDS:
        raise ParameterError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")


def run_in_process(
    fn: Callable[[T], R], items: Sequence[T], on_result: Callable[[R], None]
) -> None:
    """``fn`` on every item, in order, in this process."""
    for item in items:
        on_result(fn(item))


def run_on_pool(
    fn: Callable[[T], R], items: Sequence[T], workers: int, on_result: Callable[[R], None]
) -> str | None:
    """``fn`` on every item on a ``spawn`` process pool of ``workers`` processes.

    ``spawn``: a fresh interpreter per worker (forking a process that may already run BLAS or
    numba threads is unsafe), and the same start method on every platform.

    Returns
    -------
    str or None
        None normally; the error message when a worker process died (not a Python exception
        of a run): the items whose results did not come back are then the caller's to report.
    """
    ctx = multiprocessing.get_context("spawn")
    try:
        with WorkerPool(workers, mp_context=ctx) as pool:
            pool.stream(fn, items, on_result, window=2 * workers)
    except BrokenProcessPool as exc:
        return f"{type(exc).__name__}: {exc}"
    return None
