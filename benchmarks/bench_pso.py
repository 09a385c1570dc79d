"""PSO tuning throughput: runs per minute of the 10.5 s MRAC-PD scenario on all cores.

Measures how fast :class:`~veloce_mj.design.tuning.tune.ScenarioCost` evaluations go through the
PSO's :class:`~veloce_mj.design.tuning.pso.ProcessPoolEvaluator` (one worker per core) and
extrapolates the full default PSO of thesis Table 5.1 (12 particles x 80 iterations = 960
runs). Two configurations of ``scenarios/mrac_pd_io.toml`` (falls back to ``pd_ff.toml``
when MRAC-PD is absent):

* ``shipped``: the scenario as it is (MRAC-PD: 0.1 ms control period and physics step, the
  converged setting of its notes);
* ``control_1ms``: ``--set simulation.control_period=1e-3 --set simulation.timestep=5e-4``
  (the model's own step), the setting ``veloce tune`` can search at.

Every timed run uses the thesis gains (Table 5.2) and completes the full 10.5 s: an upper
bound, since a diverging particle stops early. Two extrapolations of the 960 runs: from the
measured parallel wall time (``extrapolated_960_runs_s``: includes whatever else the
machine was doing; ``cores_obtained`` says how much of the cores the workers got) and from
the CPU time of one serial run shared over the cores (``dedicated_cores_960_runs_s``: the
figure for an otherwise idle machine, independent runs scaling perfectly). Where the time
goes: one serial run is profiled (cProfile) and split into the stepping loop (physics,
control law and recording, one compiled call per 50 ms chunk: ``ControlLoop.advance``) and
set-up (model, trajectory, feed-forward, result, the rest).

Run: ``python benchmarks/bench_pso.py [--quick] [--json]`` (full: about 3 minutes on
2 cores; quick: about 1 minute). ``bench_pso(quick=False) -> dict`` is the entry point for a
``veloce bench``.
"""

from __future__ import annotations

import argparse
import cProfile
import json
import math
import os
import pstats
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FULL_PSO_RUNS = 960  # Table 5.1: 12 particles x 80 iterations
GOAL_S = 600.0  # issue 8: the full default PSO in under 10 minutes on 2 cores
TABLE_5_2 = {"kp": 490.0, "kd": 16.0, "gamma1": 12e3, "gamma2": 8e3}
CONFIGS = {
    "shipped": {},
    "control_1ms": {"simulation.control_period": 1e-3, "simulation.timestep": 5e-4},
}


def _scenario() -> tuple[Path, list[str], np.ndarray]:
    mrac = ROOT / "scenarios" / "mrac_pd_io.toml"
    if mrac.exists():
        return mrac, list(TABLE_5_2), np.array(list(TABLE_5_2.values()))
    return ROOT / "scenarios" / "pd_ff.toml", ["kp", "kd"], np.array([600.0, 4.0])


def _breakdown(cost, x) -> dict:
    """Profile one serial run; seconds and shares by part (see the module docstring)."""
    prof = cProfile.Profile()
    start = time.perf_counter()
    prof.runcall(cost, x)
    total = time.perf_counter() - start
    st = pstats.Stats(prof).stats  # (file, line, name) -> (cc, nc, tottime, cumtime, callers)
    loop = 0.0
    for (file, _line, name), (_cc, _nc, _tt, ct, _callers) in st.items():
        if name == "advance" and Path(file).name == "control_loop.py":
            loop += ct
    parts = {"stepping_loop_s": loop, "setup_and_rest_s": max(total - loop, 0.0)}
    return {
        "profiled_run_s": total,
        **parts,
        "shares": {k[:-2]: v / total for k, v in parts.items()},
    }


def _measure(path: Path, params, x, overrides: dict, n_runs: int, workers: int) -> dict:
    from veloce_mj.design.tuning import pso
    from veloce_mj.design.tuning.tune import ScenarioCost

    cost = ScenarioCost(path, params, overrides=overrides)
    J = cost(x)  # first run in this process: imports and caches
    serial = cpu = math.inf
    for _ in range(2):
        t0, c0 = time.perf_counter(), time.process_time()
        cost(x)
        serial = min(serial, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    breakdown = _breakdown(cost, x)
    before = os.times()
    with pso.ProcessPoolEvaluator(cost, workers) as ev:
        t0 = time.perf_counter()
        ev(np.tile(x, (workers, 1)))  # start the pool, warm each worker
        warm = time.perf_counter() - t0
        t0 = time.perf_counter()
        costs = ev(np.tile(x, (n_runs, 1)))
        elapsed = time.perf_counter() - t0
    after = os.times()  # the workers have exited: their CPU time is counted now
    worker_cpu = (
        after.children_user + after.children_system - before.children_user - before.children_system
    )
    per_min = 60.0 * n_runs / elapsed
    extrapolated = FULL_PSO_RUNS * elapsed / n_runs + warm
    dedicated = FULL_PSO_RUNS * cpu / workers + warm
    return {
        "overrides": overrides,
        "J_table_5_2": J,
        "all_equal": bool(np.all(costs == J)),
        "serial_run_s": serial,
        "serial_run_cpu_s": cpu,
        "timed_runs": n_runs,
        "workers": workers,
        "parallel_elapsed_s": elapsed,
        "runs_per_minute": per_min,
        "parallel_speedup": serial * n_runs / elapsed,
        "pool_start_s": warm,
        "cores_obtained": worker_cpu / (warm + elapsed),
        "extrapolated_960_runs_s": extrapolated,
        "extrapolated_960_runs_min": extrapolated / 60.0,
        "meets_10_min_goal": extrapolated < GOAL_S,
        "dedicated_cores_960_runs_s": dedicated,
        "dedicated_cores_960_runs_min": dedicated / 60.0,
        "where_time_goes": breakdown,
    }


def bench_pso(quick: bool = False) -> dict:
    """Throughput of PSO evaluations of the 10.5 s MRAC-PD scenario on all cores.

    Parameters
    ----------
    quick
        time one run per worker per configuration instead of one PSO iteration
        (12 runs).

    Returns
    -------
    dict
        ``scenario``, ``cpu_count``, ``load_average_before`` (1, 5, 15 min: other
        work on the machine skews the figures), and per configuration (``shipped``,
        ``control_1ms``): runs per minute, serial run time, parallel speed-up, the
        extrapolated time of the 960-run default PSO (s, min) and whether it meets the
        10-minute goal, and the time split of one run.
    """
    from veloce_mj.design.tuning.tune import register_controllers

    register_controllers()
    path, params, x = _scenario()
    workers = os.cpu_count() or 1
    out = {
        "scenario": str(path.relative_to(ROOT)),
        "params": dict(zip(params, x.tolist(), strict=True)),
        "cpu_count": workers,
        "quick": quick,
        "load_average_before": list(os.getloadavg()),
        "configs": {},
    }
    for name, ov in CONFIGS.items():
        n = workers if quick else 12
        out["configs"][name] = _measure(path, params, x, ov, n, workers)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer timed runs")
    ap.add_argument("--json", action="store_true", help="print the full result as JSON")
    args = ap.parse_args()
    res = bench_pso(quick=args.quick)
    if args.json:
        print(json.dumps(res, indent=2))
        return
    print(f"{res['scenario']} on {res['cpu_count']} cores")
    for name, r in res["configs"].items():
        sh = r["where_time_goes"]["shares"]
        print(
            f"  {name:12s} {r['runs_per_minute']:6.1f} runs/min (serial run "
            f"{r['serial_run_s']:.2f} s, speed-up x{r['parallel_speedup']:.2f}, "
            f"{r['cores_obtained']:.2f} cores obtained); 960 runs ~ "
            f"{r['extrapolated_960_runs_min']:.1f} min measured "
            f"({'meets' if r['meets_10_min_goal'] else 'misses'} the 10 min goal), "
            f"{r['dedicated_cores_960_runs_min']:.1f} min on idle cores; time: "
            + ", ".join(f"{k} {100 * v:.0f} %" for k, v in sh.items())
        )


if __name__ == "__main__":
    main()
