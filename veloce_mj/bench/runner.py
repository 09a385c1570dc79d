"""Benchmark suite behind ``veloce bench``: the closed loop and whole runs against bare physics.

**Per-step table.** For each shipped scenario, in one process and pair by pair (closed loop,
then bare physics, back to back, so that machine noise cancels in each pair's ratio):

* ``bare_us_per_step``: ``mj_step`` on the same model, same timestep, same number of steps,
  same chunking, no callback (the physical limit);
* ``closed_loop_us_per_step``: the run's stepping loop (physics + control callback with the
  controller and its fractional filters + recording), plus the run's metrics and writing the
  MCAP log at the default rate (what ``veloce run`` pays for its log: the MCAP carries the
  metrics), divided by the number of physics steps;
* ``second_run_ratio``: the whole ``simulate()`` of the scenario called again in the same
  process (set-up included: what a notebook or a campaign worker pays for each run after
  its first) plus its metrics, over the bare steps of the same pair (goal
  :data:`SECOND_RUN_GOAL`);
* ``ratio`` = closed loop / bare (the speed goal: <= 1.25), ``realtime_factor`` (simulated
  time / wall time of the closed loop);
* shares of the closed-loop time: physics (the bare time), control + recording (loop minus
  bare), metrics, logging (MCAP write); and ``setup_s`` (model load, trajectory,
  feed-forward: done once per run and memoized per process, reported apart from the
  per-step figures);
* ``peak_rss_mb``: peak resident memory of a fresh process that runs the scenario once.

Each figure is the median of ``repeats`` pairs (:data:`PAIRS`, :data:`QUICK_PAIRS` with
``quick``), the ratio the median of the pairwise ratios with its range. Rows: every shipped
scenario, and the guide's plain PD (``examples/plain_pd.py``, docs/controllers.md) on the
PD-FF case. Full suite only: the hardware preset and the ODE plants (:data:`PLANT_ROWS`;
their ratio is against bare multibody physics on the same steps, so below 1 is possible).

**Measurement faults.** A closed loop that steps the multibody model contains the physics of
the same steps: its ratio cannot be below 1, and one below :data:`FAULT_RATIO` says the two
sides of a pair did not get the same machine (another job took the cores). Such a median is
flagged (``measurement_fault`` in the JSON, ``fault`` in the table), not given as a result.

**Whole-process table** (:func:`process_table`, :mod:`veloce_mj.bench.process`): what a
user meets, fresh ``veloce run`` processes (cold, warm, warm without outputs) against a fresh
bare process stepping the same model the same steps, with the numba floor beside them.

Also: the Charef filter step cost, the Pinocchio feed-forward precompute time and the PSO
throughput, from ``benchmarks/`` (:data:`EXTRA_BENCHMARKS`), and the load average before
and after the suite.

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

from veloce_mj.bench.goals import SECOND_RUN_GOAL, goals_markdown_table, speed_goals
from veloce_mj.bench.process import (
    BARE_PROCESS,
    FLOOR_PROCESS,
    LAUNCHER,
    PEAK_GOAL_MB,
    PROCESS_GOALS,
    PROCESS_PAIRS,
    PROCESS_SCENARIOS,
    QUICK_PROCESS_PAIRS,
    VARIANT_TITLES,
    VARIANTS,
    FloorFigures,
    PairFigures,
    ProcessRow,
    ProcessTime,
    StepPlan,
    Variant,
    VariantFigures,
    child_environment,
    floor_figures,
    floor_markdown_table,
    pairwise,
    process_markdown_table,
    process_row,
    process_table,
    run_has_no_cache_flag,
    step_plan,
    variant_figures,
)
from veloce_mj.bench.stats import (
    FAULT_RATIO,
    QUICK_DURATION,
    count_faults,
    engine_chunk,
    is_fault,
    median_spread,
    ratio_cell,
    run_length,
    spread_cell,
)
from veloce_mj.outputs import markdown
from veloce_mj.resources import package_dir, scenario_dir

#: The suite's names and the whole-process table's, re-exported (one import for both).
__all__ = [
    "BARE_PROCESS",
    "BENCH_DIR",
    "BenchRow",
    "Case",
    "EXTRA_BENCHMARKS",
    "FAULT_LEGEND",
    "FAULT_RATIO",
    "FLOOR_PROCESS",
    "FloorFigures",
    "GUIDE_EXAMPLE",
    "LAUNCHER",
    "PAIRS",
    "PEAK_GOAL_MB",
    "PLANT_ROWS",
    "PairFigures",
    "PROCESS_GOALS",
    "PROCESS_PAIRS",
    "PROCESS_SCENARIOS",
    "ProcessRow",
    "ProcessTime",
    "QUICK_DURATION",
    "QUICK_PAIRS",
    "QUICK_PROCESS_PAIRS",
    "SCENARIO_DIR",
    "StepPlan",
    "VARIANTS",
    "VARIANT_TITLES",
    "Variant",
    "VariantFigures",
    "bare_step_time",
    "bench_cases",
    "bench_scenario",
    "child_environment",
    "count_faults",
    "default_pairs",
    "engine_chunk",
    "extra_benchmarks",
    "floor_figures",
    "floor_markdown_table",
    "is_fault",
    "machine_info",
    "markdown_table",
    "measurement_faults",
    "median_spread",
    "pairwise",
    "peak_memory_mb",
    "performance_page",
    "plant_cases",
    "process_markdown_table",
    "process_row",
    "process_table",
    "ratio_cell",
    "run_has_no_cache_flag",
    "run_length",
    "run_suite",
    "scenario_files",
    "shortened",
    "spread_cell",
    "step_plan",
    "variant_figures",
]

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

SCENARIO_DIR = scenario_dir()
BENCH_DIR = package_dir().parent / "benchmarks"
#: The guide's plain PD (docs/controllers.md), benched on the PD-FF scenario.
GUIDE_EXAMPLE = package_dir().parent / "examples" / "plain_pd.py"
#: Interleaved pairs per row of the per-step table (``quick``: :data:`QUICK_PAIRS`).
PAIRS = 7
QUICK_PAIRS = 3


class BenchRow(TypedDict, total=False):
    """One scenario's figures (a row of ``scenarios`` in the JSON; see the module docstring).

    Times per physics step in us, ``setup_s`` in s, shares in [0, 1] of the closed-loop
    time, ``peak_rss_mb`` in MB; ``ratio_min``/``ratio_max`` the range of the pairwise
    ratios ``pair_ratios``; ``same_physics`` whether the closed loop steps the multibody
    model (only then can a ratio be a ``measurement_fault``; ``fault_pairs`` counts the
    pairs below :data:`FAULT_RATIO`); the ``interpreted_*`` fields only with
    ``interpreted``; ``second_run_ratio`` (with its range) the whole ``simulate()`` call
    again in the same process, set-up included, plus its metrics, over the bare steps of the
    same pair (:data:`SECOND_RUN_GOAL`).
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
    loop_us_per_step: float
    metrics_us_per_step: float
    logging_us_per_step: float
    ratio: float
    ratio_min: float
    ratio_max: float
    pair_ratios: list[float]
    same_physics: bool
    measurement_fault: bool
    fault_pairs: int
    realtime_factor: float
    share_physics: float
    share_control_recording: float
    share_metrics: float
    share_logging: float
    setup_s: float
    status: str
    interpreted_ratio: float
    interpreted_ratio_min: float
    interpreted_ratio_max: float
    second_run_ratio: float
    second_run_ratio_min: float
    second_run_ratio_max: float
    peak_rss_mb: float


class Case(NamedTuple):
    """One row to bench: the scenario, its file, the controller override and the
    environment of the peak-memory process (the guide's plug-in path)."""

    scenario: Scenario
    path: Path
    controller: str | None
    env: dict[str, str] | None
    overrides: dict[str, Any] | None = None  # applied to the file in the fresh process


def default_pairs(quick: bool, repeats: int | None = None) -> int:
    """Pairs per row of the per-step table.

    Parameters
    ----------
    quick : bool
        The suite's shortened variant.
    repeats : int, optional
        The number asked for (wins).

    Returns
    -------
    int
        ``repeats`` if given, else :data:`PAIRS` (:data:`QUICK_PAIRS` with ``quick``).
    """
    if repeats is not None:
        return repeats
    return QUICK_PAIRS if quick else PAIRS


def bare_step_time(scenario: Scenario, n_steps: int, chunk: int, repeats: int = 3) -> float:
    """Bare physics: the best wall time of ``n_steps`` ``mj_step`` calls.

    Parameters
    ----------
    scenario : Scenario
        Gives the model's timestep and the start pose (the trajectory's first).
    n_steps : int
        Physics steps.
    chunk : int
        Steps per ``mj_step`` call (the engine's chunk, :func:`engine_chunk`).
    repeats : int
        Timings taken; the best is returned.

    Returns
    -------
    float
        Wall time, s.
    """
    import mujoco

    from veloce_mj.engine.simulation import build_trajectory
    from veloce_mj.robot.model import VeloceModel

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


def _timed_outputs(result: SimulationResult) -> tuple[float, float]:
    """Wall times (s) of the run's metrics and of writing its MCAP log (to a temporary
    folder), as ``veloce run`` does them (the MCAP carries the metrics)."""
    from veloce_mj.outputs.mcap import write_mcap

    out = result.scenario["output"]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        metrics = result.metrics(out["metrics_window"])
        t1 = time.perf_counter()
        write_mcap(
            result, Path(tmp) / "run.mcap", metrics=metrics, log_every=out["log_every"] or None
        )
        return t1 - t0, time.perf_counter() - t1


def bench_scenario(
    s: Scenario,
    quick: bool = False,
    repeats: int = PAIRS,
    interpreted: bool = False,
    *,
    duration: float | None = None,
) -> BenchRow:
    """Figures of one scenario (see the module docstring), measured as interleaved pairs.

    Each repeat runs the closed loop (stepping loop + metrics + MCAP) and then bare physics
    on the same model and steps, back to back, and forms their ratio; the reported ratio is
    the median of those pairwise ratios with its range (``ratio_min``, ``ratio_max``), so
    that machine noise cannot pair a lucky minimum of one side with an unlucky one of the
    other.

    Parameters
    ----------
    s : Scenario
        The scenario benched.
    quick : bool
        Run :data:`QUICK_DURATION` s.
    repeats : int
        Interleaved pairs.
    interpreted : bool
        Also time the interpreted law (``fast_path = false``, the reference) the same way
        (loop only).
    duration : float, optional
        Run length, s (wins over ``quick``).

    Returns
    -------
    BenchRow
        The row's figures.
    """
    from veloce_mj.engine.simulation import end_batch_if_interrupted
    from veloce_mj.engine.simulation import simulate as simulate_once

    def simulate(scenario: Scenario) -> SimulationResult:
        return end_batch_if_interrupted(simulate_once(scenario))  # Ctrl-C ends the bench

    length = run_length(quick, duration)
    if length is not None:
        s = s.with_overrides({"duration": length})
    result = simulate(s)  # warm-up: compile or load the kernels, fill the feed-forward cache
    _timed_outputs(result)  # warm-up of the metrics and the MCAP writer (first-call set-up)
    steps = result.physics_steps
    chunk = engine_chunk(result.control_period, result.timestep)
    loops, mets, logs, bares, ratios, interp, seconds = [], [], [], [], [], [], []
    slow = s.with_overrides({"simulation.fast_path": False}) if interpreted else None
    for _ in range(repeats):
        start = time.perf_counter()
        result = simulate(s)
        whole = time.perf_counter() - start  # the whole call: what a second run costs
        met, log = _timed_outputs(result)
        bare = bare_step_time(s, steps, chunk, 1)
        seconds.append((whole + met) / bare)
        loops.append(result.loop_time_s)
        mets.append(met)
        logs.append(log)
        bares.append(bare)
        ratios.append((result.loop_time_s + met + log) / bare)
        if slow is not None:
            interp.append(simulate(slow).loop_time_s / bare_step_time(s, steps, chunk, 1))
    row = _row(s, result, steps, repeats, bares, loops, mets, logs, ratios)
    row["second_run_ratio"], row["second_run_ratio_min"], row["second_run_ratio_max"] = (
        median_spread(seconds)
    )
    if interp:
        row["interpreted_ratio"], row["interpreted_ratio_min"], row["interpreted_ratio_max"] = (
            median_spread(interp)
        )
    return row


def _row(
    s: Scenario,
    result: SimulationResult,
    steps: int,
    repeats: int,
    bares: Sequence[float],
    loops: Sequence[float],
    mets: Sequence[float],
    logs: Sequence[float],
    ratios: Sequence[float],
) -> BenchRow:
    """A :class:`BenchRow` from the per-pair times (s) and ratios of :func:`bench_scenario`."""
    ratio, ratio_min, ratio_max = median_spread(ratios)
    bare, loop, met, log = (float(np.median(x)) for x in (bares, loops, mets, logs))
    closed = loop + met + log
    same_physics = s["plant"]["model"] == "multibody"
    return {
        "name": s.name,
        "controller": s["controller"]["name"],
        "physics_steps": steps,
        "control_period_s": result.control_period,
        "timestep_s": result.timestep,
        "compiled_path": result.compiled,
        "repeats": repeats,
        "bare_us_per_step": 1e6 * bare / steps,
        "closed_loop_us_per_step": 1e6 * closed / steps,
        "loop_us_per_step": 1e6 * loop / steps,
        "metrics_us_per_step": 1e6 * met / steps,
        "logging_us_per_step": 1e6 * log / steps,
        "ratio": ratio,
        "ratio_min": ratio_min,
        "ratio_max": ratio_max,
        "pair_ratios": [float(r) for r in ratios],
        "same_physics": same_physics,
        "measurement_fault": same_physics and is_fault(ratio),
        "fault_pairs": count_faults(ratios) if same_physics else 0,
        "realtime_factor": float(result.t[-1]) / closed,
        "share_physics": bare / closed,
        "share_control_recording": max(loop - bare, 0.0) / closed,
        "share_metrics": met / closed,
        "share_logging": log / closed,
        "setup_s": result.setup_time_s,
        "status": result.status,
    }


def peak_memory_mb(
    path: Path,
    quick: bool,
    controller: str | None = None,
    env: dict[str, str] | None = None,
    *,
    duration: float | None = None,
    overrides: dict[str, Any] | None = None,
) -> float:
    """Peak resident memory of a fresh process running the scenario once.

    Read from ``VmHWM`` in /proc (the high-water mark of this process image): ``ru_maxrss``
    would be wrong here, Linux carries it over from the parent across fork and exec.

    Parameters
    ----------
    path : Path
        The scenario file.
    quick : bool
        Run length as in :func:`bench_scenario`.
    controller : str, optional
        A controller instead of the file's.
    env : dict, optional
        Environment variables added for the process (e.g. ``VELOCE_PLUGINS``).
    duration : float, optional
        Run length, s (wins over ``quick``).
    overrides : dict, optional
        Dotted-key overrides of the scenario.

    Returns
    -------
    float
        Peak resident memory, MB.
    """
    length = run_length(quick, duration)
    over: dict[str, Any] = dict(overrides or {})
    if length is not None:
        over["duration"] = length
    if controller:
        over["controller.name"] = controller
    code = (
        "import sys; from veloce_mj.engine import scenario as sc; "
        "from veloce_mj.engine.simulation import simulate; s = sc.load(sys.argv[1]); "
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


# --------------------------------------------------------------------- extra benchmarks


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


# --------------------------------------------------------------------- the suite


def scenario_files(quick: bool) -> list[Path]:
    """The shipped scenario files benched.

    Parameters
    ----------
    quick : bool
        The first two only.

    Returns
    -------
    list of Path
        The files, sorted by name.
    """
    files = sorted(SCENARIO_DIR.glob("*.toml"))
    return files[:2] if quick else files


def bench_cases(quick: bool) -> list[Case]:
    """Every row of the per-step table.

    Parameters
    ----------
    quick : bool
        The quick scenarios and the guide's, without :data:`PLANT_ROWS`.

    Returns
    -------
    list of Case
        (scenario, path, controller override, environment, overrides) of each row.
    """
    from veloce_mj.control import controller as ctl
    from veloce_mj.engine import scenario as sc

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
    from veloce_mj.engine import scenario as sc

    out = []
    for stem, name, overrides in PLANT_ROWS:
        path = SCENARIO_DIR / f"{stem}.toml"
        if path.is_file():
            scenario = sc.load(path).with_overrides({"name": name, **overrides})
            out.append(Case(scenario, path, None, None, overrides))
    return out


def _utc_now() -> str:
    """Now, ``YYYY-MM-DD HH:MM UTC``."""
    from datetime import UTC, datetime

    return datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")


def _cpu_model() -> str:
    """The processor's name from ``/proc/cpuinfo`` (Linux), else :func:`platform.processor`."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _memory_gb() -> float | None:
    """Physical memory, GB (None where the system does not say)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 1e9
    except (OSError, ValueError, AttributeError):
        return None


def machine_info() -> dict[str, Any]:
    """What the figures were measured on: when, the processor, cores, memory, the versions.

    Returns
    -------
    dict
        ``started_utc``, ``cpu``, ``cores`` (usable by this process), ``memory_gb``,
        ``platform``, ``python``, and the versions of ``veloce-mj``, MuJoCo, numba, numpy and
        Pinocchio (``"not installed"`` for a missing one).
    """
    import platform
    from importlib.metadata import PackageNotFoundError, version

    versions = {}
    for dist in ("veloce-mj", "mujoco", "numba", "numpy", "pin"):
        try:
            versions[dist] = version(dist)
        except PackageNotFoundError:
            versions[dist] = "not installed"
    return {
        "started_utc": _utc_now(),
        "cpu": _cpu_model(),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "memory_gb": _memory_gb(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": versions,
    }


def run_suite(
    quick: bool = False,
    repeats: int | None = None,
    progress: Callable[[str], None] | None = None,
    interpreted: bool = False,
    *,
    duration: float | None = None,
    skip_extra: Sequence[str] = (),
    process: bool = True,
    process_pairs: int | None = None,
) -> dict[str, Any]:
    """The whole suite as a JSON-ready dict with a ``scenarios`` list.

    Parameters
    ----------
    quick : bool
        Two scenarios (and the guide's), :data:`QUICK_DURATION` s each,
        :data:`QUICK_PAIRS` pairs; the whole-process table on one scenario, one pair.
    repeats : int, optional
        Interleaved pairs per row (default :data:`PAIRS`, quick :data:`QUICK_PAIRS`).
    progress : callable (message), optional
        Called before each row.
    interpreted : bool
        Also time the interpreted law.
    duration : float, optional
        Run length of every row, s (overrides ``quick``'s).
    skip_extra : sequence of str
        Extra benchmarks not to run (:func:`extra_benchmarks`).
    process : bool
        Measure the whole-process table (:func:`process_table`).
    process_pairs : int, optional
        Pairs per variant of the whole-process table.

    Returns
    -------
    dict
        ``machine`` (:func:`machine_info`, with ``finished_utc``), ``quick``,
        ``duration_s`` (the ``duration`` asked for, or None), ``scenarios`` (one
        :class:`BenchRow` each), ``process_table`` (or ``{"skipped": why}``), ``extra``,
        ``peak_rss_mb_this_process`` (MB), ``load_average_before``,
        ``load_average_after`` (1, 5, 15 min), ``machine_load_average`` (the same as
        after), ``measurement_faults`` (rows and variants flagged), ``fault_ratio``,
        ``speed_goals`` (:func:`veloce_mj.bench.goals.speed_goals`).
    """
    machine = machine_info()
    load_before = list(os.getloadavg())
    repeats = default_pairs(quick, repeats)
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
    proc: dict[str, Any] = {"skipped": "not requested (--no-process-table)"}
    if process:
        proc = process_table(quick, process_pairs, progress, duration=duration)
    extra = extra_benchmarks(quick, skip_extra)
    load_after = list(os.getloadavg())
    machine["finished_utc"] = _utc_now()
    report: dict[str, Any] = {
        "machine": machine,
        "quick": quick,
        "duration_s": duration,
        "scenarios": rows,
        "process_table": proc,
        "extra": extra,
        "peak_rss_mb_this_process": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "load_average_before": load_before,
        "load_average_after": load_after,
        "machine_load_average": load_after,
        "fault_ratio": FAULT_RATIO,
        "measurement_faults": measurement_faults(rows, proc.get("rows", [])),
    }
    report["speed_goals"] = speed_goals(report)
    return report


def measurement_faults(rows: Sequence[BenchRow], process_rows: Sequence[ProcessRow]) -> list[str]:
    """The figures flagged as measurement faults.

    Parameters
    ----------
    rows : sequence of BenchRow
        The per-step table.
    process_rows : sequence of ProcessRow
        The whole-process table.

    Returns
    -------
    list of str
        Per-step row names, and ``"<scenario> <variant> (process)"`` for the whole-process
        table.
    """
    out = [r["name"] for r in rows if r.get("measurement_fault")]
    for p in process_rows:
        out += [
            f"{p['name']} {k} (process)" for k, f in p["variants"].items() if f["measurement_fault"]
        ]
    return out


# --------------------------------------------------------------------- tables


def markdown_table(report: dict[str, Any]) -> str:
    """The per-step table of :func:`run_suite` in Markdown.

    Parameters
    ----------
    report : dict
        :func:`run_suite`'s result.

    Returns
    -------
    str
        The table's lines (the physics and control+rec shares ``n/a`` on rows whose plant
        is not the multibody model).
    """
    rows: list[BenchRow] = report["scenarios"]
    interp = any("interpreted_ratio" in r for r in rows)
    headers = ["scenario", "bare us/step", "closed loop us/step", "ratio (median [range])"]
    headers += ["interpreted ratio"] if interp else []
    headers += [f"second run in process ratio (goal <= {SECOND_RUN_GOAL:g})"]
    headers += ["real-time x", "physics", "control+rec", "metrics", "logging", "setup s"]
    headers += ["peak MB"]
    body = []
    for r in rows:
        fault = bool(r.get("measurement_fault", False))
        cells = [
            r["name"],
            f"{r['bare_us_per_step']:.1f}",
            f"{r['closed_loop_us_per_step']:.1f}",
            ratio_cell(r["ratio"], r["ratio_min"], r["ratio_max"], 3, fault),
        ]
        if interp:
            lo, hi = r["interpreted_ratio_min"], r["interpreted_ratio_max"]
            cells.append(spread_cell(r["interpreted_ratio"], lo, hi, 2))
        if "second_run_ratio" in r:  # absent from a result saved before it was measured
            cells.append(
                ratio_cell(
                    r["second_run_ratio"],
                    r["second_run_ratio_min"],
                    r["second_run_ratio_max"],
                    2,
                    False,
                )
            )
        else:
            cells.append("-")
        # on another plant the bare multibody time is no part of the closed loop's
        same = r.get("same_physics", True)
        cells += [
            f"{r['realtime_factor']:.1f}",
            f"{100 * r['share_physics']:.0f} %" if same else "n/a",
            f"{100 * r['share_control_recording']:.0f} %" if same else "n/a",
            f"{100 * r.get('share_metrics', 0.0):.0f} %",
            f"{100 * r['share_logging']:.0f} %",
            f"{r['setup_s']:.2f}",
            f"{r.get('peak_rss_mb', float('nan')):.0f}",
        ]
        body.append(cells)
    return "\n".join(markdown.table(headers, body))


#: Under a table that holds a flagged ratio.
FAULT_LEGEND = (
    "fault: a ratio below {ratio:g} against bare physics of the same steps, which the measured "
    "side contains: the pair did not get the same machine (other load); not a result, rerun "
    "on a quieter machine"
)

#: Keys of the extra benchmarks' results left out of the page (inputs and raw lists).
_EXTRA_HIDDEN = frozenset({"params", "overrides", "runs_s", "where_time_goes", "scenario"})


def _flatten(value: dict[str, Any], prefix: str = "") -> list[tuple[str, str]]:
    """(dotted key, text) of every scalar of ``value``, nested dicts included, lists and
    :data:`_EXTRA_HIDDEN` left out."""
    out: list[tuple[str, str]] = []
    for key, v in value.items():
        if key in _EXTRA_HIDDEN or isinstance(v, list | tuple):
            continue
        name = f"{prefix}{key}"
        if isinstance(v, dict):
            out += _flatten(v, name + ".")
        elif isinstance(v, float):
            out.append((name, f"{v:.4g}"))
        else:
            out.append((name, str(v)))
    return out


def shortened(report: dict[str, Any]) -> bool:
    """Whether a suite's runs were shortened (``--quick`` or ``--duration``): a smoke test
    of the suite, not figures to compare."""
    return bool(report.get("quick")) or report.get("duration_s") is not None


def _machine_lines(report: dict[str, Any], source: str | None) -> list[str]:
    """The provenance paragraph of :func:`performance_page`."""
    m = report.get("machine")
    load = ", ".join(f"{x:.2f}" for x in report["load_average_before"])
    after = ", ".join(f"{x:.2f}" for x in report["load_average_after"])
    lines = []
    if m:
        v = m["versions"]
        memory = f", {m['memory_gb']:.0f} GB" if m.get("memory_gb") else ""
        lines.append(
            f"Measured {m['started_utc']} to {m.get('finished_utc', '?')} on {m['cpu']}, "
            f"{m['cores']} core(s){memory}, {m['platform']}; Python {m['python']}, "
            f"veloce-mj {v['veloce-mj']}, MuJoCo {v['mujoco']}, numba {v['numba']}, "
            f"numpy {v['numpy']}, Pinocchio {v['pin']}."
        )
    else:
        lines.append(
            "The machine and the date were not recorded in this result (a `veloce bench "
            "--json` of an earlier version)."
        )
    lines.append(
        f"Load average (1, 5, 15 min) {load} before the suite, {after} after it (the "
        "suite's own processes count). Medians of interleaved pairs: read the ranges as "
        "well, a shared machine is noisy."
    )
    if shortened(report):
        lines.append(
            "**Shortened runs** (`--quick` or `--duration`): a smoke test of the suite, not "
            "figures to compare."
        )
    return [" ".join(lines), ""]


def _goal_lines(report: dict[str, Any]) -> list[str]:
    """The speed goals' section of :func:`performance_page` (none when the result holds
    none of their figures)."""
    table = goals_markdown_table(report)
    if not table:
        return []
    return [
        "## The speed goals",
        "",
        "Each goal's figure from the tables below (`veloce_mj.bench.goals`): per law, the "
        "cold start's cost over a warm run (median over the rounds of cold minus warm) and "
        "the warm run with its plots and MCAP over the numba floor (round by round); over "
        "the rows on the multibody plant, the worst per-step ratio and the worst second run "
        "in one process. A figure flagged as a measurement fault does not meet its goal.",
        "",
        table,
        "",
    ]


def performance_page(report: dict[str, Any], command: str, source: str | None = None) -> list[str]:
    """The documentation's performance page (``docs/performance.md``) from a suite's result.

    Parameters
    ----------
    report : dict
        :func:`run_suite`'s result, or the same read back from ``veloce bench --json``.
    command : str
        The command that regenerates the page (quoted at its top).
    source : str, optional
        The JSON file the result was read from (quoted when it lacks its machine).

    Returns
    -------
    list of str
        The page's Markdown lines: provenance, the speed goals, the per-step table, the
        whole-process tables (wall time, CPU time, the numba floor) and the extra
        benchmarks.
    """
    lines = [
        "# Performance",
        "",
        f"Generated by `{command}`"
        + (f" from the result saved in `{source}`." if source else ".")
        + " `veloce bench --docs PATH` measures again and rewrites the page; `veloce bench "
        "--json > FILE` saves a result, `veloce bench --from-json FILE --docs PATH` writes "
        "the page from it.",
        "",
        *_machine_lines(report, source),
        *_goal_lines(report),
        "## Per step: the closed loop against bare physics",
        "",
        "One process, pair by pair: the closed loop (physics, the compiled control law, "
        "recording, plus the run's metrics and its MCAP log, what `veloce run` pays for every "
        "step it simulates) against bare `mj_step` on the same model, timestep, start pose "
        "and step count. The ratio is the median of the pairs' ratios with its range; the "
        "shares split the closed loop's time; peak MB is a fresh process running the "
        "scenario once. Rows on another plant are against bare multibody physics (below 1: "
        "cheaper than MuJoCo's closed chain).",
        "",
        markdown_table(report),
        "",
    ]
    if report.get("measurement_faults"):
        lines += [
            FAULT_LEGEND.format(ratio=report.get("fault_ratio", FAULT_RATIO)),
            "; flagged: " + ", ".join(report["measurement_faults"]) + ".",
            "",
        ]
    proc = report.get("process_table", {})
    if "rows" in proc:
        lines += [
            "## A whole `veloce run`",
            "",
            f"Fresh `veloce run` processes, each followed by a fresh bare process (import "
            f"MuJoCo, load the model, step the same steps from the same state), "
            f"{proc['pairs']} pair(s) per variant, every process with its bytecode cached, "
            f"as an installed package has it. Cold: {proc['cold_method']}. Warm: the caches "
            "filled by an earlier run. Warm, no plots/MCAP: the same with `--no-plots "
            "--no-mcap`. Wall time:",
            "",
            process_markdown_table(proc),
            "",
            "The same processes' CPU time (user + system):",
            "",
            process_markdown_table(proc, "cpu"),
            "",
            "The numba floor: the bare process that also imports numba and loads one "
            "function from numba's cache, the least any process running a compiled loop pays:",
            "",
            floor_markdown_table(proc),
            "",
        ]
    extra = report.get("extra", {})
    if extra:
        lines += ["## Other benchmarks (`benchmarks/`)", ""]
        for key, value in extra.items():
            rows = [[k, v] for k, v in _flatten(value)]
            lines += [f"### {key}", "", *markdown.table(["figure", "value"], rows), ""]
    return lines
