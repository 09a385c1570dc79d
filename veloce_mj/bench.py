"""Benchmark suite behind ``veloce bench``: the closed loop against bare physics.

For each shipped scenario, in one process and side by side (so machine noise cancels):

* ``bare_us_per_step``: ``mj_step`` on the same model, same timestep, same number of steps,
  same chunking, no callback (the physical limit);
* ``closed_loop_us_per_step``: the run's stepping loop (physics + control callback with the
  controller and its fractional filters + recording) plus writing the MCAP log at the
  default rate, divided by the number of physics steps;
* ``ratio`` = closed loop / bare (the speed goal: <= 1.25), ``realtime_factor`` (simulated
  time / wall time of the closed loop);
* shares of the closed-loop time: physics (the bare time), control + recording (loop minus
  bare), logging (MCAP write); and ``setup_s`` (model load, trajectory, feed-forward: done
  once per run and memoized per process, reported apart from the per-step figures);
* ``peak_rss_mb``: peak resident memory of a fresh process that runs the scenario once.

Each figure is the best of ``repeats`` runs. Also: the Charef filter step cost, the
Pinocchio feed-forward precompute time and the PSO throughput, from ``benchmarks/``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from veloce_mj import PACKAGE_DIR

SCENARIO_DIR = PACKAGE_DIR.parent / "scenarios"
BENCH_DIR = PACKAGE_DIR.parent / "benchmarks"


def bare_step_time(scenario, n_steps: int, chunk: int, repeats: int = 3) -> float:
    """Best wall time (s) of ``n_steps`` bare ``mj_step`` calls in chunks of ``chunk``."""
    import mujoco

    from veloce_mj.model import VeloceModel
    from veloce_mj.simulation import build_trajectory

    vm = VeloceModel()
    if scenario["simulation"]["timestep"] is not None:
        vm.mj.opt.timestep = scenario["simulation"]["timestep"]
    X0 = build_trajectory(scenario.with_overrides({"duration": 0.01}), 1e-3).X[0]
    best = np.inf
    for _ in range(repeats):
        d = vm.make_data(X0)
        left = n_steps
        t0 = time.perf_counter()
        while left > 0:
            n = min(chunk, left)
            mujoco.mj_step(vm.mj, d, nstep=n)
            left -= n
        best = min(best, time.perf_counter() - t0)
    return best


def bench_scenario(path: Path, quick: bool = False, repeats: int = 3) -> dict:
    """Figures of one scenario (see the module docstring)."""
    import controllers  # noqa: F401
    from veloce_mj import scenario as sc
    from veloce_mj.simulation import WARNING_CHECK_PERIOD, simulate

    s = sc.load(path)
    if quick:
        s = s.with_overrides({"duration": 1.0})
    simulate(s)  # warm-up: compile kernels, fill the feed-forward cache
    best_loop, best_log, result = np.inf, np.inf, None
    for _ in range(repeats):
        result = simulate(s)
        best_loop = min(best_loop, result.loop_time_s)
        metrics = result.metrics()  # a consumer like the plots; `veloce run` computes it once
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            _write_log(result, Path(tmp) / "run.mcap", metrics)
            best_log = min(best_log, time.perf_counter() - t0)
    steps = result.physics_steps
    chunk = max(1, int(round(WARNING_CHECK_PERIOD / result.control_period))) * int(
        round(result.control_period / result.timestep))
    bare = bare_step_time(s, steps, chunk, repeats)
    closed = best_loop + best_log
    return {
        "name": s.name,
        "physics_steps": steps,
        "control_period_s": result.control_period,
        "timestep_s": result.timestep,
        "compiled_path": result.compiled,
        "bare_us_per_step": 1e6 * bare / steps,
        "closed_loop_us_per_step": 1e6 * closed / steps,
        "ratio": closed / bare,
        "realtime_factor": result.t[-1] / closed,
        "share_physics": bare / closed,
        "share_control_recording": max(best_loop - bare, 0.0) / closed,
        "share_logging": best_log / closed,
        "setup_s": result.setup_time_s,
        "status": result.status,
    }


def _write_log(result, path: Path, metrics: dict) -> None:
    from veloce_mj.logging import write_mcap

    write_mcap(result, path, metrics=metrics)


def peak_memory_mb(path: Path, quick: bool) -> float:
    """Peak resident memory (MB) of a fresh process running the scenario once.

    Read from ``VmHWM`` in /proc (the high-water mark of this process image): ``ru_maxrss``
    would be wrong here, Linux carries it over from the parent across fork and exec.
    """
    code = ("import sys, controllers; from veloce_mj import scenario as sc; "
            "from veloce_mj.simulation import simulate; s = sc.load(sys.argv[1]); "
            f"s = s.with_overrides({{'duration': 1.0}}) if {quick} else s; simulate(s); "
            "print([ln.split()[1] for ln in open('/proc/self/status') "
            "if ln.startswith('VmHWM')][0])")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True,
                         text=True, check=True)
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def _bench_module(name: str):
    """Import ``benchmarks/<name>.py`` from a source checkout, or None."""
    file = BENCH_DIR / f"{name}.py"
    if not file.is_file():
        return None
    spec = importlib.util.spec_from_file_location(f"_veloce_bench_{name}", file)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def extra_benchmarks(quick: bool) -> dict:
    """Filter step cost, feed-forward precompute and PSO throughput (when present)."""
    out = {}
    for key, mod_name, func, kwargs in (
        ("fractional_filter", "bench_fractional", "bench_filter_step",
         {"n_calls": 2000 if quick else 20000}),
        ("feedforward_precompute", "bench_feedforward", "bench_feedforward",
         {"repeats": 1 if quick else 3}),
        ("pso_throughput", "bench_pso", "bench_pso", {"quick": quick}),
    ):
        mod = _bench_module(mod_name)
        if mod is None or not hasattr(mod, func):
            out[key] = {"skipped": f"benchmarks/{mod_name}.py not found"}
            continue
        out[key] = getattr(mod, func)(**kwargs)
    return out


def scenario_files(quick: bool) -> list[Path]:
    files = sorted(SCENARIO_DIR.glob("*.toml"))
    return files[:2] if quick else files


def run_suite(quick: bool = False, repeats: int | None = None, progress=None) -> dict:
    """The whole suite as a JSON-ready dict with a ``scenarios`` list."""
    repeats = repeats or (1 if quick else 3)
    rows = []
    files = scenario_files(quick)
    for i, path in enumerate(files):
        if progress:
            progress(f"[{i + 1}/{len(files)}] {path.name}")
        row = bench_scenario(path, quick=quick, repeats=repeats)
        row["peak_rss_mb"] = peak_memory_mb(path, quick)
        rows.append(row)
    return {
        "quick": quick,
        "scenarios": rows,
        "extra": extra_benchmarks(quick),
        "peak_rss_mb_this_process": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "machine_load_average": list(os.getloadavg()),
    }


def markdown_table(report: dict) -> str:
    """The per-scenario figures as a Markdown table."""
    head = ("| scenario | bare us/step | closed loop us/step | ratio | real-time x | physics | "
            "control+rec | logging | setup s | peak MB |\n" + "|---" * 10 + "|")
    lines = [head]
    for r in report["scenarios"]:
        lines.append(
            f"| {r['name']} | {r['bare_us_per_step']:.1f} | {r['closed_loop_us_per_step']:.1f} | "
            f"{r['ratio']:.3f} | {r['realtime_factor']:.1f} | {100 * r['share_physics']:.0f} % | "
            f"{100 * r['share_control_recording']:.0f} % | {100 * r['share_logging']:.0f} % | "
            f"{r['setup_s']:.2f} | {r.get('peak_rss_mb', float('nan')):.0f} |")
    return "\n".join(lines)


def main() -> None:  # python -m veloce_mj.bench [--quick]
    report = run_suite(quick="--quick" in sys.argv)
    print(json.dumps(report, indent=2, default=float))


if __name__ == "__main__":
    main()
