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
Full suite only: the hardware preset and the ODE plants (:data:`PLANT_ROWS`; their ratio is
against bare multibody physics on the same steps). Also: the Charef filter step cost, the
Pinocchio feed-forward precompute time and the PSO
throughput, from ``benchmarks/`` (:data:`EXTRA_BENCHMARKS`).

Run length: the scenario's own; 1 s with ``quick`` (:data:`QUICK_DURATION`); any length with
``duration`` (a smoke test of the suite). Argument parsing lives in ``veloce_mj/cli/bench.py``.
"""

from __future__ import annotations

import importlib.util
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, NamedTuple, TypedDict

import numpy as np
import numpy.typing as npt

from veloce_mj import PACKAGE_DIR, markdown
from veloce_mj.resources import scenario_dir

if TYPE_CHECKING:
    from veloce_mj.scenario import Scenario
    from veloce_mj.simulation import SimulationResult

SCENARIO_DIR = scenario_dir()
BENCH_DIR = PACKAGE_DIR.parent / "benchmarks"
#: Run length of every benched scenario with ``quick``, s.
QUICK_DURATION = 1.0
#: The guide's plain PD (docs/controllers.md), benched on the PD-FF scenario.
GUIDE_EXAMPLE = PACKAGE_DIR.parent / "examples" / "plain_pd.py"


class BenchRow(TypedDict, total=False):
    """One scenario's figures (a row of ``scenarios`` in the JSON; see the module docstring).

    Times per physics step in us, ``setup_s`` in s, shares in [0, 1] of the closed-loop
    time, ``peak_rss_mb`` in MB; ``ratio_min``/``ratio_max`` the range of the pairwise
    ratios; the ``interpreted_*`` fields only with ``interpreted``.
    """

    name: str
    controller: str
    physics_steps: int
    control_period_s: float
    timestep_s: float
    compiled_path: bool
    repeats: int
    bare_us_per_step: float
    closed_loop_us_per_step: float
    ratio: float
    ratio_min: float
    ratio_max: float
    realtime_factor: float
    share_physics: float
    share_control_recording: float
    share_logging: float
    setup_s: float
    status: str
    interpreted_ratio: float
    interpreted_ratio_min: float
    interpreted_ratio_max: float
    peak_rss_mb: float


class Case(NamedTuple):
    """One row to bench: the scenario, its file, the controller override and the
    environment of the peak-memory process (the guide's plug-in path)."""

    scenario: Scenario
    path: Path
    controller: str | None
    env: dict[str, str] | None
    overrides: dict[str, Any] | None = None  # applied to the file in the fresh process


def run_length(quick: bool, duration: float | None) -> float | None:
    """The shortened run length, s: ``duration`` if given, else :data:`QUICK_DURATION`
    with ``quick``, else None (the scenario's own)."""
    if duration is not None:
        return duration
    return QUICK_DURATION if quick else None


def bare_step_time(scenario: Scenario, n_steps: int, chunk: int, repeats: int = 3) -> float:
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
    return float(best)


def median_spread(values: npt.ArrayLike) -> tuple[float, float, float]:
    """Median, minimum and maximum of ``values``."""
    v = np.asarray(values, dtype=float)
    return float(np.median(v)), float(v.min()), float(v.max())


def _timed_log(result: SimulationResult) -> float:
    """Wall time (s) of writing the run's MCAP log (to a temporary folder)."""
    from veloce_mj.logging import write_mcap

    metrics = result.metrics()  # a consumer like the plots; `veloce run` computes it once
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_mcap(result, Path(tmp) / "run.mcap", metrics=metrics)
        return time.perf_counter() - t0


def bench_scenario(
    s: Scenario,
    quick: bool = False,
    repeats: int = 3,
    interpreted: bool = False,
    *,
    duration: float | None = None,
) -> BenchRow:
    """Figures of one scenario (see the module docstring), measured as interleaved pairs.

    Each repeat runs the closed loop (stepping loop + MCAP) and then bare physics on the same
    model and steps, back to back, and forms their ratio; the reported ratio is the median
    of those pairwise ratios with its range (``ratio_min``, ``ratio_max``), so that machine
    noise cannot pair a lucky minimum of one side with an unlucky one of the other. With
    ``interpreted`` the interpreted law (``fast_path = false``, the reference) is timed the
    same way (loop only). ``quick`` runs :data:`QUICK_DURATION` s, ``duration`` any length (s).
    """
    from veloce_mj.simulation import WARNING_CHECK_PERIOD, simulate

    length = run_length(quick, duration)
    if length is not None:
        s = s.with_overrides({"duration": length})
    result = simulate(s)  # warm-up: compile or load the kernels, fill the feed-forward cache
    _timed_log(result)  # warm-up of the MCAP writer (its first call sets itself up)
    steps = result.physics_steps
    # the engine's chunk: one compiled call per divergence check, in physics steps
    chunk = max(1, int(round(WARNING_CHECK_PERIOD / result.control_period))) * int(
        round(result.control_period / result.timestep)
    )
    loops, logs, bares, ratios, interp = [], [], [], [], []
    slow = s.with_overrides({"simulation.fast_path": False}) if interpreted else None
    for _ in range(repeats):
        result = simulate(s)
        log = _timed_log(result)
        bare = bare_step_time(s, steps, chunk, 1)
        loops.append(result.loop_time_s)
        logs.append(log)
        bares.append(bare)
        ratios.append((result.loop_time_s + log) / bare)
        if slow is not None:
            interp.append(simulate(slow).loop_time_s / bare_step_time(s, steps, chunk, 1))
    ratio, ratio_min, ratio_max = median_spread(ratios)
    bare, loop, log = (float(np.median(x)) for x in (bares, loops, logs))
    closed = loop + log
    row: BenchRow = {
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
        "realtime_factor": float(result.t[-1]) / closed,
        "share_physics": bare / closed,
        "share_control_recording": max(loop - bare, 0.0) / closed,
        "share_logging": log / closed,
        "setup_s": result.setup_time_s,
        "status": result.status,
    }
    if interp:
        row["interpreted_ratio"], row["interpreted_ratio_min"], row["interpreted_ratio_max"] = (
            median_spread(interp)
        )
    return row


def peak_memory_mb(
    path: Path,
    quick: bool,
    controller: str | None = None,
    env: dict[str, str] | None = None,
    *,
    duration: float | None = None,
    overrides: dict[str, Any] | None = None,
) -> float:
    """Peak resident memory (MB) of a fresh process running the scenario once (with
    ``controller`` instead of the file's, when given, and ``overrides``; run length as in
    :func:`bench_scenario`).

    Read from ``VmHWM`` in /proc (the high-water mark of this process image): ``ru_maxrss``
    would be wrong here, Linux carries it over from the parent across fork and exec.
    """
    length = run_length(quick, duration)
    over: dict[str, Any] = dict(overrides or {})
    if length is not None:
        over["duration"] = length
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


def _bench_module(name: str) -> ModuleType | None:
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


#: Extra benchmarks: JSON key -> (``benchmarks/`` module, function, its arguments as a
#: function of ``quick``).
EXTRA_BENCHMARKS: dict[str, tuple[str, str, Callable[[bool], dict[str, Any]]]] = {
    "fractional_filter": (
        "bench_fractional",
        "bench_filter_step",
        lambda quick: {"n_calls": 2000 if quick else 20000},
    ),
    "feedforward_precompute": (
        "bench_feedforward",
        "bench_feedforward",
        lambda quick: {"repeats": 1 if quick else 3},
    ),
    "pso_throughput": ("bench_pso", "bench_pso", lambda quick: {"quick": quick}),
}


def extra_benchmarks(quick: bool, skip: Iterable[str] = ()) -> dict[str, Any]:
    """Filter step cost, feed-forward precompute and PSO throughput (when present).

    Parameters
    ----------
    quick : bool
        The shortened variants.
    skip : iterable of str
        Keys of :data:`EXTRA_BENCHMARKS` not to run (their entry says ``skipped``).

    Returns
    -------
    dict
        Key -> the benchmark's dict, or ``{"skipped": why}``.
    """
    skipped = set(skip)
    unknown = skipped - set(EXTRA_BENCHMARKS)
    if unknown:
        raise ValueError(f"unknown extra benchmark(s) {sorted(unknown)}: {list(EXTRA_BENCHMARKS)}")
    out: dict[str, Any] = {}
    for key, (mod_name, func, kwargs) in EXTRA_BENCHMARKS.items():
        if key in skipped:
            out[key] = {"skipped": "not requested (--skip-extra)"}
            continue
        mod = _bench_module(mod_name)
        if mod is None or not hasattr(mod, func):
            out[key] = {"skipped": f"benchmarks/{mod_name}.py not found"}
            continue
        out[key] = getattr(mod, func)(**kwargs(quick))
    return out


def scenario_files(quick: bool) -> list[Path]:
    """The shipped scenario files benched (the first two with ``quick``)."""
    files = sorted(SCENARIO_DIR.glob("*.toml"))
    return files[:2] if quick else files


def bench_cases(quick: bool) -> list[Case]:
    """(scenario, path, controller override, environment) of every row."""
    from veloce_mj import controller as ctl
    from veloce_mj import scenario as sc

    ctl.load_plugins()
    cases = [Case(sc.load(p), p, None, None) for p in scenario_files(quick)]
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
        cases.append(Case(guide, base, "plain_pd", {"VELOCE_PLUGINS": str(GUIDE_EXAMPLE)}))
    if not quick:
        cases.extend(plant_cases())
    return cases


#: Rows of the plants and the hardware preset (full suite only): scenario stem, the row's
#: name, the overrides. The reduced plant (Pinocchio per physics step) runs 1 s.
PLANT_ROWS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("pd_ff", "pd_ff (hardware)", {"plant.preset": "hardware"}),
    ("mrac_pd_io", "mrac_pd_io (hardware)", {"plant.preset": "hardware"}),
    ("l1_ff_io", "l1_ff_io (hardware)", {"plant.preset": "hardware"}),
    ("pd_ff", "pd_ff (analytical plant)", {"plant.model": "analytical"}),
    ("l1_ff_io", "l1_ff_io (analytical plant)", {"plant.model": "analytical"}),
    ("pd_ff", "pd_ff (reduced plant, 1 s)", {"plant.model": "reduced", "duration": 1.0}),
)


def plant_cases() -> list[Case]:
    """The :data:`PLANT_ROWS` cases. Their ratio is against bare *multibody* physics on the
    same steps: below 1 means the plant is cheaper than MuJoCo's closed chain."""
    from veloce_mj import scenario as sc

    out = []
    for stem, name, overrides in PLANT_ROWS:
        path = SCENARIO_DIR / f"{stem}.toml"
        if path.is_file():
            scenario = sc.load(path).with_overrides({"name": name, **overrides})
            out.append(Case(scenario, path, None, None, overrides))
    return out


def run_suite(
    quick: bool = False,
    repeats: int | None = None,
    progress: Callable[[str], None] | None = None,
    interpreted: bool = False,
    *,
    duration: float | None = None,
    skip_extra: Sequence[str] = (),
) -> dict[str, Any]:
    """The whole suite as a JSON-ready dict with a ``scenarios`` list.

    Parameters
    ----------
    quick : bool
        Two scenarios (and the guide's), :data:`QUICK_DURATION` s each, one repeat.
    repeats : int, optional
        Interleaved pairs per row (default 3, quick 1).
    progress : callable (message), optional
        Called before each row.
    interpreted : bool
        Also time the interpreted law.
    duration : float, optional
        Run length of every row, s (overrides ``quick``'s).
    skip_extra : sequence of str
        Extra benchmarks not to run (:func:`extra_benchmarks`).

    Returns
    -------
    dict
        ``quick``, ``duration_s`` (the ``duration`` asked for, or None), ``scenarios`` (one
        :class:`BenchRow` each), ``extra``, ``peak_rss_mb_this_process`` (MB) and
        ``machine_load_average``.
    """
    repeats = repeats or (1 if quick else 3)
    rows: list[BenchRow] = []
    cases = bench_cases(quick)
    for i, case in enumerate(cases):
        if progress:
            progress(f"[{i + 1}/{len(cases)}] {case.scenario.name}")
        row = bench_scenario(
            case.scenario, quick=quick, repeats=repeats, interpreted=interpreted, duration=duration
        )
        row["peak_rss_mb"] = peak_memory_mb(
            case.path, quick, case.controller, case.env, duration=duration, overrides=case.overrides
        )
        rows.append(row)
    return {
        "quick": quick,
        "duration_s": duration,
        "scenarios": rows,
        "extra": extra_benchmarks(quick, skip_extra),
        "peak_rss_mb_this_process": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "machine_load_average": list(os.getloadavg()),
    }


def _spread(median: float, lo: float, hi: float, digits: int) -> str:
    """``median [lo-hi]`` with ``digits`` decimals (a ratio and its range)."""
    return f"{median:.{digits}f} [{lo:.{digits}f}-{hi:.{digits}f}]"


def markdown_table(report: dict[str, Any]) -> str:
    """The per-scenario figures of :func:`run_suite` as a Markdown table."""
    rows: list[BenchRow] = report["scenarios"]
    interp = any("interpreted_ratio" in r for r in rows)
    headers = ["scenario", "bare us/step", "closed loop us/step", "ratio (median [range])"]
    headers += ["interpreted ratio"] if interp else []
    headers += ["real-time x", "physics", "control+rec", "logging", "setup s", "peak MB"]
    body = []
    for r in rows:
        cells = [
            r["name"],
            f"{r['bare_us_per_step']:.1f}",
            f"{r['closed_loop_us_per_step']:.1f}",
            _spread(r["ratio"], r["ratio_min"], r["ratio_max"], 3),
        ]
        if interp:
            lo, hi = r["interpreted_ratio_min"], r["interpreted_ratio_max"]
            cells.append(_spread(r["interpreted_ratio"], lo, hi, 2))
        cells += [
            f"{r['realtime_factor']:.1f}",
            f"{100 * r['share_physics']:.0f} %",
            f"{100 * r['share_control_recording']:.0f} %",
            f"{100 * r['share_logging']:.0f} %",
            f"{r['setup_s']:.2f}",
            f"{r.get('peak_rss_mb', float('nan')):.0f}",
        ]
        body.append(cells)
    return "\n".join(markdown.table(headers, body))


def main() -> int:
    """``python -m veloce_mj.bench [options]``: the same as ``veloce bench --json [options]``."""
    from veloce_mj.cli import main as cli_main  # argv is parsed by the command line only

    return cli_main(["bench", "--json", *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
