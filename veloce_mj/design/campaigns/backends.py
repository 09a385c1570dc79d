"""Where campaign runs execute: a local process pool, or Ray tasks.

Both run :func:`veloce_mj.design.campaigns.task.execute` on each job, keep at most
``2 x workers`` runs in flight and hand each row over as it finishes (``on_row``), so memory
does not grow with the campaign. ``"process"`` is the shared
:class:`~veloce_mj.design.worker_pool.WorkerPool` on this machine; ``"ray"`` submits the
same function as Ray tasks (``ray.init()`` locally, or ``address=`` an existing cluster;
optional extra ``veloce-mj[ray]``, imported only then). On a cluster every node needs
veloce-mj installed (e.g. a Ray ``runtime_env``).
"""

from __future__ import annotations

import importlib
import itertools
import re
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any, TypeVar

from veloce_mj.design.campaigns.task import Job, Row, execute
from veloce_mj.design.worker_pool import WorkerPool
from veloce_mj.errors import OutputError, ParameterError

BACKENDS = ("process", "ray")

OnRow = Callable[[Row], None]


T = TypeVar("T")
R = TypeVar("R")


def run_process(jobs: Sequence[Job], workers: int, on_row: OnRow) -> None:
    """Run the jobs on a local process pool of ``workers`` processes."""
    with WorkerPool(workers) as pool:
        pool.stream(execute, jobs, on_row, window=2 * workers)


def import_ray() -> ModuleType:
    """The ``ray`` package (an optional extra).

    Raises
    ------
    ParameterError
        Ray is not installed.
    """
    try:
        return importlib.import_module("ray")
    except ImportError:
        raise ParameterError(
            "--backend ray needs the optional extra: pip install 'veloce-mj[ray]'"
        ) from None


#: What ``--ray-address`` accepts: Ray's own words, or ``[ray://]host:port``.
_RAY_ADDRESS = re.compile(r"^(auto|local|(ray://)?[A-Za-z0-9.\-_]+:\d{1,5})$")


def check_ray_address(address: str | None) -> None:
    """Refuse a ``--ray-address`` that names no cluster (before any work).

    Raises
    ------
    ParameterError
        Not ``auto``, ``local`` or ``[ray://]host:port``.
    """
    if address is not None and not _RAY_ADDRESS.match(address):
        raise ParameterError(
            f"--ray-address: expected auto, local or [ray://]host:port, got {address!r}"
        )


def ray_cluster_cpus(default: int) -> int:
    """CPUs of the Ray cluster this process is connected to, else ``default``."""
    ray = import_ray()
    if ray.is_initialized():
        return int(ray.cluster_resources().get("CPU", default))
    return default


def run_ray(jobs: Sequence[Job], workers: int, on_row: OnRow, address: str | None) -> None:
    """Run the campaign's jobs as Ray tasks (:func:`run_on_ray` of :func:`execute`)."""
    run_on_ray(execute, jobs, workers, on_row, address)


def run_on_ray(
    fn: Callable[[T], R],
    items: Sequence[T],
    workers: int,
    on_result: Callable[[R], None],
    address: str | None = None,
) -> None:
    """``fn`` on every item as Ray tasks, ``2 x workers`` in flight, ``on_result`` called
    as each finishes (the campaigns' and the report's Ray backend).

    Starts Ray (locally with ``workers`` CPUs, or connected to ``address``) unless this
    process already did, and shuts it down afterwards only if it started it here.
    """
    ray = import_ray()
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address is None:
            kwargs["num_cpus"] = workers
        try:
            ray.init(address=address, **kwargs)
        except (ValueError, ConnectionError, RuntimeError, TimeoutError) as exc:
            where = f"the Ray cluster at {address}" if address else "a local Ray instance"
            raise OutputError(f"cannot start or reach {where}: {exc}") from None
        started = True
    pending: list[Any] = []
    try:
        remote = ray.remote(num_cpus=1, max_retries=2)(fn)
        it = iter(items)
        pending = [remote.remote(item) for item in itertools.islice(it, 2 * workers)]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                on_result(ray.get(ref))
            pending += [remote.remote(item) for item in itertools.islice(it, len(ready))]
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()
