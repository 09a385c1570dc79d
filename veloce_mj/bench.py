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

Each figure is the median of ``repeats`` interleaved pairs (closed loop, then bare), the
ratio the median of the pairwise ratios with its range. Rows: every shipped scenario, and
the guide's plain PD (``examples/plain_pd.py``, docs/controllers.md) on the PD-FF case.
Also: the Charef filter step cost, the Pinocchio feed-forward precompute time and the PSO
throughput, from ``benchmarks/``.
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
from typing import Any

import numpy as np

from veloce_mj import PACKAGE_DIR
from veloce_mj.resources import scenario_dir

SCENARIO_DIR = scenario_dir()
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


def _median_spread(values) -> tuple[float, float, float]:
    v = np.asarray(values, dtype=float)
    return float(np.median(v)), float(v.min()), float(v.max())


def bench_scenario(s, quick: bool = False, repeats: int = 3, interpreted: bool = False) -> dict:
    """Figures of one scenario (see the module docstring), measured as interleaved pairs.

    Each repeat runs the closed loop (stepping loop + MCAP) and then bare physics on the same
    model and steps, back to back, and forms their ratio; the reported ratio is the median
    of those pairwise ratios with its range (``ratio_min``, ``ratio_max``), so that machine
    noise cannot pair a lucky minimum of one side with an unlucky one of the other. With
    ``interpreted`` the interpreted law (``fast_path = false``, the reference) is timed the
    same way (loop only).
    """
    from veloce_mj.simulation import WARNING_CHECK_PERIOD, simulate

    if quick:
        s = s.with_overrides({"duration": 1.0})
    result = simulate(s)  # warm-up: compile or load the kernels, fill the feed-forward cache
    steps = result.physics_steps
    chunk = max(1, int(round(WARNING_CHECK_PERIOD / result.control_period))) * int(
        round(result.control_period / result.timestep)
    )
    loops, logs, bares, ratios, interp = [], [], [], [], []
    slow = s.with_overrides({"simulation.fast_path": False}) if interpreted else None
    for _ in range(repeats):
        result = simulate(s)
        metrics = result.metrics()  # a consumer like the plots; `veloce run` computes it once
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            _write_log(result, Path(tmp) / "run.mcap", metrics)
            log = time.perf_counter() - t0
        bare = bare_step_time(s, steps, chunk, 1)
        loops.append(result.loop_time_s)
        logs.append(log)
        bares.append(bare)
        ratios.append((result.loop_time_s + log) / bare)
        if slow is not None:
            interp.append(simulate(slow).loop_time_s / bare_step_time(s, steps, chunk, 1))
    ratio, ratio_min, ratio_max = _median_spread(ratios)
    bare, loop, log = (float(np.median(x)) for x in (bares, loops, logs))
    closed = loop + log
    row = {
        "name": s.name,
        "controller": s["controller"]["name"],
        "physics_steps": steps,
        "control_period_s": result.control_period,
        "timestep_s": result.timestep,
        "compiled_path": result.compiled,
        "repeats": repeats,
        "bare_us_per_step": 1e6 * bare / steps,
        "closed_loop_us_per_step": 1e6 * closed / steps,
        "ratio": ratio,
        "ratio_min": ratio_min,
        "ratio_max": ratio_max,
        "realtime_factor": result.t[-1] / closed,
        "share_physics": bare / closed,
        "share_control_recording": max(loop - bare, 0.0) / closed,
        "share_logging": log / closed,
        "setup_s": result.setup_time_s,
        "status": result.status,
    }
    if interp:
        row["interpreted_ratio"], row["interpreted_ratio_min"], row["interpreted_ratio_max"] = (
            _median_spread(interp)
        )
    return row


def _write_log(result, path: Path, metrics: dict) -> None:
    from veloce_mj.logging import write_mcap

    write_mcap(result, path, metrics=metrics)


def peak_memory_mb(
    path: Path, quick: bool, controller: str | None = None, env: dict | None = None
) -> float:
    """Peak resident memory (MB) of a fresh process running the scenario once (with
    ``controller`` instead of the file's, when given).

    Read from ``VmHWM`` in /proc (the high-water mark of this process image): ``ru_maxrss``
    would be wrong here, Linux carries it over from the parent across fork and exec.
    """
    over: dict[str, Any] = {"duration": 1.0} if quick else {}
    if controller:
        over["controller.name"] = controller
    code = (
        "import sys; from veloce_mj import scenario as sc; "
        "from veloce_mj.simulation import simulate; s = sc.load(sys.argv[1]); "
        f"s = s.with_overrides({over!r}); simulate(s); "
        "print([ln.split()[1] for ln in open('/proc/self/status') "
        "if ln.startswith('VmHWM')][0])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(path)],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, **(env or {})},
    )
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def _bench_module(name: str):
    """Import ``benchmarks/<name>.py`` from a source checkout, or None."""
    file = BENCH_DIR / f"{name}.py"
    if not file.is_file():
        return None
    spec = importlib.util.spec_from_file_location(f"_veloce_bench_{name}", file)
    if spec is None or spec.loader is None:
        return None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def extra_benchmarks(quick: bool) -> dict:
    """Filter step cost, feed-forward precompute and PSO throughput (when present)."""
    out = {}
    for key, mod_name, func, kwargs in (
        (
            "fractional_filter",
            "bench_fractional",
            "bench_filter_step",
            {"n_calls": 2000 if quick else 20000},
        ),
        (
            "feedforward_precompute",
            "bench_feedforward",
            "bench_feedforward",
            {"repeats": 1 if quick else 3},
        ),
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


#: The guide's plain PD (docs/controllers.md), benched on the PD-FF scenario.
GUIDE_EXAMPLE = PACKAGE_DIR.parent / "examples" / "plain_pd.py"


def bench_cases(quick: bool) -> list[tuple]:
    """(scenario, path, controller override, environment) of every row."""
    from veloce_mj import controller as ctl
    from veloce_mj import scenario as sc

    ctl.load_plugins()
    cases: list[tuple] = [(sc.load(p), p, None, None) for p in scenario_files(quick)]
    base = SCENARIO_DIR / "pd_ff.toml"
    if GUIDE_EXAMPLE.is_file() and base.is_file():
        ctl.load_plugin(str(GUIDE_EXAMPLE))
        guide = sc.load(base).with_overrides(
            {
                "name": "plain_pd (guide)",
                "controller.name": "plain_pd",
                "controller.params": {"kp": 600.0, "kd": 4.0},
            }
        )
        cases.append((guide, base, "plain_pd", {"VELOCE_PLUGINS": str(GUIDE_EXAMPLE)}))
    return cases


def run_suite(
    quick: bool = False, repeats: int | None = None, progress=None, interpreted: bool = False
) -> dict:
    """The whole suite as a JSON-ready dict with a ``scenarios`` list."""
    repeats = repeats or (1 if quick else 3)
    rows = []
    cases = bench_cases(quick)
    for i, (scn, path, controller, env) in enumerate(cases):
        if progress:
            progress(f"[{i + 1}/{len(cases)}] {scn.name}")
        row = bench_scenario(scn, quick=quick, repeats=repeats, interpreted=interpreted)
        row["peak_rss_mb"] = peak_memory_mb(path, quick, controller, env)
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
    interp = any("interpreted_ratio" in r for r in report["scenarios"])
    head = (
        "| scenario | bare us/step | closed loop us/step | ratio (median [range]) | "
        + ("interpreted ratio | " if interp else "")
        + "real-time x | physics | control+rec | logging | setup s | peak MB |\n"
        + "|---" * (11 if interp else 10)
        + "|"
    )
    lines = [head]
    for r in report["scenarios"]:
        extra = (
            (
                f"{r['interpreted_ratio']:.2f} [{r['interpreted_ratio_min']:.2f}-"
                f"{r['interpreted_ratio_max']:.2f}] | "
            )
            if interp
            else ""
        )
        lines.append(
            f"| {r['name']} | {r['bare_us_per_step']:.1f} | {r['closed_loop_us_per_step']:.1f} | "
            f"{r['ratio']:.3f} [{r['ratio_min']:.3f}-{r['ratio_max']:.3f}] | {extra}"
            f"{r['realtime_factor']:.1f} | {100 * r['share_physics']:.0f} % | "
            f"{100 * r['share_control_recording']:.0f} % | {100 * r['share_logging']:.0f} % | "
            f"{r['setup_s']:.2f} | {r.get('peak_rss_mb', float('nan')):.0f} |"
        )
    return "\n".join(lines)


def main() -> None:  # python -m veloce_mj.bench [--quick]
    report = run_suite(quick="--quick" in sys.argv)
    print(json.dumps(report, indent=2, default=float))


if __name__ == "__main__":
    main()
