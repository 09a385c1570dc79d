"""Do tuning and report workers reuse the compiled code and the feed-forward of a first run?

``veloce tune`` runs the starting point in its own process (``initial_cost``) before it
starts the PSO's process pool (:class:`veloce_mj.design.tuning.pso.ProcessPoolEvaluator`, the
platform's default start method: ``fork`` on Linux with Python < 3.14), so its workers could
inherit the compiled stepping loop and the memoized feed-forward
(:func:`veloce_mj.engine.simulation.cached_feedforward`). ``veloce report`` spreads its tasks over
``spawn`` workers (:func:`veloce_mj.report.runner.run_tasks`): fresh interpreters, which load
the compiled code from numba's on-disk cache and compute the feed-forward again unless an
on-disk cache serves it.

This script checks both the way they do it, for the default PSO's scenario
(``scenarios/mrac_pd_io.toml``, Table 5.2 gains; MRAC-PD has no feed-forward) and PD-FF
(model-based feed-forward): a first run in this process, then a pool of the same kind
(the PSO's :class:`~veloce_mj.design.worker_pool.WorkerPool` with the default context, and a
``spawn`` pool like the report's) runs the same scenario :data:`TASKS_PER_WORKER` times per
worker. Each task reports its worker's pid, how many feed-forward entries and compiled
kernels (the per-process memo of
:func:`veloce_mj.jit.compiled`) that worker held before it ran, and the run's
set-up (model, trajectory, feed-forward) and loop (compile or cache load + stepping) times.
A worker reuses the first run when its first task's set-up and loop times equal its later
tasks'.

Usage: ``python benchmarks/check_worker_reuse.py [--json]``.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
#: Scenario -> its gains: the default PSO's (MRAC-PD, Table 5.2; no feed-forward) and PD-FF
#: (model-based feed-forward, the memoized precompute).
SCENARIOS = {
    "mrac_pd_io": {"kp": 490.0, "kd": 16.0, "gamma1": 12e3, "gamma2": 8e3},
    "pd_ff": {"kp": 600.0, "kd": 4.0},
}
TASKS_PER_WORKER = 4


def probe(task: tuple[str, int]) -> dict[str, Any]:
    """One task (scenario stem, index): simulate the scenario in this worker and say what
    it found there (feed-forward entries and compiled kernels held before it ran)."""
    from veloce_mj import jit as kernel
    from veloce_mj.design.scenario_task import register_controllers
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine import simulation

    stem, index = task
    ff_entries = len(simulation._FF_CACHE)  # noqa: SLF001 - what this check is about
    kernels = len(kernel._COMPILED)  # noqa: SLF001 - the per-process memo of dispatchers
    register_controllers()
    s = sc.load(ROOT / "scenarios" / f"{stem}.toml").with_overrides(
        {f"controller.params.{k}": v for k, v in SCENARIOS[stem].items()}
    )
    t0 = time.perf_counter()
    r = simulation.simulate(s)
    return {
        "scenario": stem,
        "task": index,
        "pid": os.getpid(),
        "ff_entries_before": ff_entries,
        "compiled_kernels_before": kernels,
        "wall_s": time.perf_counter() - t0,
        "setup_s": r.setup_time_s,
        "loop_s": r.loop_time_s,
    }


def _per_worker(tasks: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per worker: its first task and the median of its later ones."""
    out = []
    for pid in sorted({t["pid"] for t in tasks}):
        mine = sorted((t for t in tasks if t["pid"] == pid), key=lambda t: t["task"])
        later = mine[1:]
        out.append(
            {
                "pid": pid,
                "tasks": len(mine),
                "first": mine[0],
                "later_setup_s": sorted(t["setup_s"] for t in later)[len(later) // 2]
                if later
                else None,
                "later_loop_s": sorted(t["loop_s"] for t in later)[len(later) // 2]
                if later
                else None,
            }
        )
    return out


def check(stem: str, workers: int = 2) -> dict[str, Any]:
    """For one scenario: the first run here, then a default-context pool (the PSO's) and a
    spawn pool (the report's), :data:`TASKS_PER_WORKER` tasks per worker each; returns
    every task and the per-worker summary."""
    from veloce_mj.design.worker_pool import WorkerPool

    first = probe((stem, -1))  # what `veloce tune` does before its pool: the start's run
    again = probe((stem, -2))
    tasks = [(stem, i) for i in range(TASKS_PER_WORKER * workers)]
    with WorkerPool(workers) as pool:  # the PSO's pool, default start method
        pso_tasks = pool.map(probe, tasks)
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as spawn_pool:
        spawn_tasks = list(spawn_pool.map(probe, tasks))
    return {
        "scenario": stem,
        "start_method_default": multiprocessing.get_start_method(),
        "first_run_here": first,
        "second_run_here": again,
        "pso_pool": {"tasks": pso_tasks, "workers": _per_worker(pso_tasks)},
        "spawn_pool": {"tasks": spawn_tasks, "workers": _per_worker(spawn_tasks)},
        "load_average": list(os.getloadavg()),
    }


def main() -> int:
    results = [check(stem) for stem in SCENARIOS]
    if "--json" in sys.argv:
        print(json.dumps(results, indent=1))
        return 0
    for res in results:
        _print(res)
    return 0


def _print(res: dict[str, Any]) -> None:
    """One scenario's check as text."""
    f, a = res["first_run_here"], res["second_run_here"]
    print(f"{res['scenario']}; default start method: {res['start_method_default']}")
    print(
        f"this process: first run set-up {f['setup_s']:.2f} s, loop {f['loop_s']:.2f} s; "
        f"second {a['setup_s']:.2f} s, {a['loop_s']:.2f} s"
    )
    for name in ("pso_pool", "spawn_pool"):
        for w in res[name]["workers"]:
            t = w["first"]
            print(
                f"{name} worker {w['pid']}: first task found {t['ff_entries_before']} "
                f"feed-forward entries, {t['compiled_kernels_before']} compiled kernels; "
                f"set-up {t['setup_s']:.2f} s, loop {t['loop_s']:.2f} s; "
                f"later tasks (median) set-up {w['later_setup_s']:.2f} s, "
                f"loop {w['later_loop_s']:.2f} s"
            )


if __name__ == "__main__":
    sys.exit(main())
