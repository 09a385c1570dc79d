"""``run_report``: the whole report end to end (plan the runs, run them, write the document)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from .document import write_report
from .runner import Progress, TaskResult, run_tasks
from .study import build_tasks


def run_report(
    out_dir: str | Path,
    quick: bool = False,
    jobs: int | None = None,
    progress: Progress | None = None,
    *,
    duration: float | None = None,
    case_plots: bool = True,
) -> tuple[Path, dict[str, TaskResult]]:
    """Run every task and write the report.

    Parameters
    ----------
    out_dir : str or Path
        The report's folder (created).
    quick : bool
        Shortened runs (:data:`~veloce_mj.report.study.QUICK_DURATION`; CI).
    jobs : int, optional
        Worker processes; default: the number of cores, at most 8.
    progress : callable (done, total, result), optional
        Called after each task.
    duration : float, optional
        Every run ends at this time, s (a smoke test; overrides ``quick``'s length).
    case_plots : bool
        Write the plots of every case (the slow part of a short report).

    Returns
    -------
    tuple
        The path of ``report.md`` and the results of every task (key -> result with
        ``status`` "completed", "diverged", "interrupted" or "error").
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if jobs is None:
        jobs = max(1, min(os.cpu_count() or 1, 8))
    t0 = time.perf_counter()
    tasks = build_tasks(out, quick, duration=duration, case_plots=case_plots)
    results = run_tasks(tasks, jobs=jobs, progress=progress)
    wall_s = time.perf_counter() - t0
    path = write_report(results, out, quick, wall_s, duration=duration, case_plots=case_plots)
    return path, results
