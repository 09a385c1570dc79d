"""The reports end to end (plan the runs, run them, write the document): ``run_report`` (the
single-plant report, ``veloce report``) and ``run_comparison`` (the Monte-Carlo comparison,
``veloce report --plant ... --seeds N``)."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

from .document import write_report
from .runner import Progress, TaskResult, run_tasks
from .study import build_tasks

if TYPE_CHECKING:
    from .findings import Findings
    from .montecarlo import StudyOptions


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


def run_comparison(
    out_dir: str | Path,
    options: StudyOptions,
    jobs: int | None = None,
    progress: Progress | None = None,
    *,
    backend: str = "process",
    ray_address: str | None = None,
) -> tuple[Path, dict[str, TaskResult], Findings]:
    """The Monte-Carlo comparison end to end (``veloce report --plant ... --seeds N``).

    Parameters
    ----------
    out_dir : str or Path
        The report's folder (created).
    options : StudyOptions
        Plants, seeds, run length, parts.
    jobs : int, optional
        Parallel runs; default: the number of cores, at most 8.
    progress : callable (done, total, result), optional
        Called after each run.
    backend : {"process", "ray"}
        Where the runs execute (:func:`~veloce_mj.report.runner.run_tasks`).
    ray_address : str, optional
        A Ray cluster to connect to (``backend="ray"``).

    Returns
    -------
    tuple
        The path of ``report.md``, every run's result, and the findings.
    """
    from .backends import check_backend
    from .findings import collect
    from .montecarlo import StudyPlan, build_tasks
    from .montecarlo_document import write_comparison

    check_backend(backend)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if jobs is None:
        jobs = max(1, min(os.cpu_count() or 1, 8))
    t0 = time.perf_counter()
    plan = StudyPlan(options)
    tasks = build_tasks(plan, out)
    results = run_tasks(
        tasks, jobs=jobs, progress=progress, backend=backend, ray_address=ray_address
    )
    found = collect(plan, results)
    wall_s = time.perf_counter() - t0
    path = write_comparison(plan, results, found, out, wall_s=wall_s, backend=backend, jobs=jobs)
    return path, results, found


def rewrite_comparison(out_dir: str | Path) -> Path:
    """Write a comparison's ``report.md`` (and figures) again from its ``report.json`` and
    ``arrays.npz``, without running anything (after a change of the document's code).

    Returns
    -------
    Path
        ``out_dir/report.md``.
    """
    from .findings import collect
    from .montecarlo import StudyOptions, StudyPlan
    from .montecarlo_document import load_results, write_comparison

    out = Path(out_dir)
    doc, results = load_results(out)
    o = doc["options"]
    options = StudyOptions(
        plants=tuple(o["plants"]),
        seeds=int(o["seeds"]),
        quick=bool(o["quick"]),
        duration=o["duration"],
        case_plots=bool(o.get("case_plots", True)),
        parts=tuple(o["parts"]),
        cases=tuple(o["cases"]) if o.get("cases") else None,
    )
    seeded = {name: bool(c["seed_dependent"]) for name, c in doc["conditions"].items()}
    plan = StudyPlan(options, seeded)
    found = collect(plan, results)
    return write_comparison(
        plan,
        results,
        found,
        out,
        wall_s=float(doc["wall_s"]),
        backend=doc["backend"],
        jobs=doc["jobs"],
    )
