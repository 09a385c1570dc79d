"""Benchmark suite behind ``veloce bench``: the closed loop and whole runs against bare physics.

**Per-step table.** For each shipped scenario, in one process and pair by pair (closed loop,
then bare physics, back to back, so that machine noise cancels in each pair's ratio):

* ``bare_us_per_step``: ``mj_step`` on the same model, same timestep, same number of steps,
  same chunking, no callback (the physical limit);
* ``closed_loop_us_per_step``: the run's stepping loop (physics + control callback with the
  controller and its fractional filters + recording), plus the run's metrics and writing the
  MCAP log at the default rate (what ``veloce run`` pays for its log: the MCAP carries the
  metrics), divided by the number of physics steps;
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

**Whole-process table** (:func:`process_table`): what a user meets. For
:data:`PROCESS_SCENARIOS`, fresh ``python -m veloce_mj.cli run SCENARIO`` processes against
a fresh bare process that loads the model and calls ``mj_step`` in the engine's chunks, the
same number of steps from the same start state, as pairs (run, then bare): ``cold`` (empty
numba cache folder through ``VELOCE_CACHE_DIR``, and ``--no-cache`` when ``veloce run`` has
it), ``warm`` (the caches filled by an earlier run) and ``warm_no_outputs`` (warm with
``--no-plots --no-mcap``); wall time from spawn to exit and peak memory (the child's
``ru_maxrss``, its VmHWM at exit) of each process; the goals of :data:`PROCESS_GOALS` and
:data:`PEAK_GOAL_MB` are reported as met or not.

Also: the Charef filter step cost, the Pinocchio feed-forward precompute time and the PSO
throughput, from ``benchmarks/`` (:data:`EXTRA_BENCHMARKS`), and the load average before
and after the suite.

Run length: the scenario's own; 1 s with ``quick`` (:data:`QUICK_DURATION`); any length with
``duration`` (a smoke test of the suite). Argument parsing lives in ``veloce_mj/cli/bench.py``.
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
#: Interleaved pairs per row of the per-step table (``quick``: :data:`QUICK_PAIRS`).
PAIRS = 7
QUICK_PAIRS = 3
#: A ratio (closed loop or run / bare physics of the same steps) below this is a
#: measurement fault: the closed loop contains that physics.
FAULT_RATIO = 0.95
#: Scenarios of the whole-process table (``quick``: the first one only).
PROCESS_SCENARIOS = ("pd_ff", "mrac_pd_io", "l1_ff_io")
#: Pairs per variant of the whole-process table (``quick``: :data:`QUICK_PROCESS_PAIRS`).
PROCESS_PAIRS = 5
QUICK_PROCESS_PAIRS = 1
#: Goals of issue 15: whole ``veloce run`` / bare process of the same steps, per variant.
PROCESS_GOALS = {"cold": 4.0, "warm": 2.5, "warm_no_outputs": 1.5}
#: Goal of issue 15: peak memory of a warm ``veloce run``, MB.
PEAK_GOAL_MB = 250.0


class BenchRow(TypedDict, total=False):
    """One scenario's figures (a row of ``scenarios`` in the JSON; see the module docstring).

    Times per physics step in us, ``setup_s`` in s, shares in [0, 1] of the closed-loop
    time, ``peak_rss_mb`` in MB; ``ratio_min``/``ratio_max`` the range of the pairwise
    ratios ``pair_ratios``; ``same_physics`` whether the closed loop steps the multibody
    model (only then can a ratio be a ``measurement_fault``; ``fault_pairs`` counts the
    pairs below :data:`FAULT_RATIO`); the ``interpreted_*`` fields only with
    ``interpreted``.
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


def default_pairs(quick: bool, repeats: int | None = None) -> int:
    """Pairs per row of the per-step table: ``repeats`` if given, else :data:`PAIRS`
    (:data:`QUICK_PAIRS` with ``quick``)."""
    if repeats is not None:
        return repeats
    return QUICK_PAIRS if quick else PAIRS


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


def is_fault(ratio: float) -> bool:
    """Whether a ratio against bare physics of the same steps is a measurement fault
    (below :data:`FAULT_RATIO`: the measured side contains that physics)."""
    return bool(ratio < FAULT_RATIO)


def count_faults(ratios: Iterable[float]) -> int:
    """How many of ``ratios`` are measurement faults (:func:`is_fault`)."""
    return sum(is_fault(r) for r in ratios)


def _timed_outputs(result: SimulationResult) -> tuple[float, float]:
    """Wall times (s) of the run's metrics and of writing its MCAP log (to a temporary
    folder), as ``veloce run`` does them (the MCAP carries the metrics)."""
    from veloce_mj.logging import write_mcap

    out = result.scenario["output"]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        metrics = result.metrics(out["metrics_window"])
        t1 = time.perf_counter()
        write_mcap(
            result, Path(tmp) / "run.mcap", metrics=metrics, log_every=out["log_every"] or None
        )
        return t1 - t0, time.perf_counter() - t1


def _timed_log(result: SimulationResult) -> float:
    """Wall time (s) of the run's metrics and MCAP log together (see :func:`_timed_outputs`)."""
    return sum(_timed_outputs(result))


def engine_chunk(control_period: float, timestep: float) -> int:
    """The engine's chunk: one compiled call per divergence check, in physics steps."""
    from veloce_mj.simulation import WARNING_CHECK_PERIOD

    ticks = max(1, int(round(WARNING_CHECK_PERIOD / control_period)))
    return ticks * int(round(control_period / timestep))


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
    other. With ``interpreted`` the interpreted law (``fast_path = false``, the reference) is
    timed the same way (loop only). ``quick`` runs :data:`QUICK_DURATION` s, ``duration``
    any length (s).
    """
    from veloce_mj.simulation import simulate

    length = run_length(quick, duration)
    if length is not None:
        s = s.with_overrides({"duration": length})
    result = simulate(s)  # warm-up: compile or load the kernels, fill the feed-forward cache
    _timed_outputs(result)  # warm-up of the metrics and the MCAP writer (first-call set-up)
    steps = result.physics_steps
    chunk = engine_chunk(result.control_period, result.timestep)
    loops, mets, logs, bares, ratios, interp = [], [], [], [], [], []
    slow = s.with_overrides({"simulation.fast_path": False}) if interpreted else None
    for _ in range(repeats):
        result = simulate(s)
        met, log = _timed_outputs(result)
        bare = bare_step_time(s, steps, chunk, 1)
        loops.append(result.loop_time_s)
        mets.append(met)
        logs.append(log)
        bares.append(bare)
        ratios.append((result.loop_time_s + met + log) / bare)
        if slow is not None:
            interp.append(simulate(slow).loop_time_s / bare_step_time(s, steps, chunk, 1))
    row = _row(s, result, steps, repeats, bares, loops, mets, logs, ratios)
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


# --------------------------------------------------------------------- whole processes

#: Spawns ``argv[2:]`` with stdout and stderr to the file ``argv[1]``, waits, prints JSON:
#: wall time from spawn to exit (s), exit code, the child's peak RSS (MB) and CPU time
#: (user + system, s, its own threads and children included). A launcher of its
#: own because Linux carries a parent's peak RSS over into its child's ``ru_maxrss`` across
#: exec: this one is a small interpreter (~10 MB), below any child it measures.
LAUNCHER = """
import json, os, sys, time
log = os.O_WRONLY | os.O_CREAT | os.O_TRUNC
acts = [(os.POSIX_SPAWN_OPEN, 1, sys.argv[1], log, 0o644), (os.POSIX_SPAWN_DUP2, 1, 2)]
t0 = time.perf_counter()
pid = os.posix_spawn(sys.argv[2], sys.argv[2:], os.environ, file_actions=acts)
_, status, usage = os.wait4(pid, 0)
wall = time.perf_counter() - t0
print(json.dumps({"wall_s": wall, "rc": os.waitstatus_to_exitcode(status),
                  "peak_mb": usage.ru_maxrss / 1024,
                  "cpu_s": usage.ru_utime + usage.ru_stime}))
"""

#: The bare process: load the model, set the timestep ("" keeps the model's), start at
#: qpos (comma-separated) with zero velocity, ``mj_step`` n steps in chunks.
#: argv: model file, timestep, steps, chunk, qpos.
BARE_PROCESS = """
import sys
import mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1])
if sys.argv[2]:
    m.opt.timestep = float(sys.argv[2])
d = mujoco.MjData(m)
d.qpos[:] = [float(v) for v in sys.argv[5].split(",")]
mujoco.mj_forward(m, d)
left, chunk = int(sys.argv[3]), int(sys.argv[4])
while left > 0:
    n = min(chunk, left)
    mujoco.mj_step(m, d, nstep=n)
    left -= n
"""


class ProcessTime(NamedTuple):
    """One fresh process: wall time from spawn to exit (s), peak resident memory (MB) and
    CPU time (user + system, s; NaN where not measured)."""

    wall_s: float
    peak_mb: float
    cpu_s: float = float("nan")


class Variant(NamedTuple):
    """A kind of ``veloce run`` process of the whole-process table: its key, whether its
    caches start empty, and its extra command-line arguments."""

    key: str
    cold: bool
    args: tuple[str, ...]


#: The ``veloce run`` variants, in the order of each pair round.
VARIANTS = (
    Variant("cold", True, ()),
    Variant("warm", False, ()),
    Variant("warm_no_outputs", False, ("--no-plots", "--no-mcap")),
)


class VariantFigures(TypedDict):
    """One variant of one scenario in the whole-process table.

    ``run_s``/``bare_s`` medians (s) of the pairs' run and bare processes (every pair in
    ``runs_s``/``bares_s``), ``ratio`` the median of the pairwise ratios (``ratios``) with
    its range, ``peak_mb`` the median peak memory of the run processes (``peaks_mb``),
    ``goal_ratio`` the goal (:data:`PROCESS_GOALS`), ``meets_goal`` (False on a fault),
    ``measurement_fault`` (the median below :data:`FAULT_RATIO`), ``fault_pairs``; the
    ``*cpu*`` fields the same figures of the processes' CPU time (user + system), which
    other load on the machine changes far less than their wall time.
    """

    run_s: float
    bare_s: float
    ratio: float
    ratio_min: float
    ratio_max: float
    peak_mb: float
    peak_mb_max: float
    bare_peak_mb: float
    runs_s: list[float]
    bares_s: list[float]
    ratios: list[float]
    peaks_mb: list[float]
    goal_ratio: float
    meets_goal: bool
    measurement_fault: bool
    fault_pairs: int
    run_cpu_s: float
    bare_cpu_s: float
    cpu_ratio: float
    cpu_ratio_min: float
    cpu_ratio_max: float
    runs_cpu_s: list[float]
    bares_cpu_s: list[float]
    cpu_ratios: list[float]


class ProcessRow(TypedDict):
    """One scenario of the whole-process table: its run (steps, timestep s, duration s),
    the pairs per variant, the figures per variant (:class:`VariantFigures`, keyed by
    :data:`VARIANTS`), the warm run's peak memory against :data:`PEAK_GOAL_MB` and whether
    every goal is met."""

    name: str
    physics_steps: int
    timestep_s: float
    duration_s: float
    pairs: int
    variants: dict[str, VariantFigures]
    warm_peak_mb: float
    peak_goal_mb: float
    meets_peak_goal: bool
    meets_goals: bool


def variant_figures(
    key: str, runs: Sequence[ProcessTime], bares: Sequence[ProcessTime]
) -> VariantFigures:
    """Medians, pairwise ratios, faults and goal of one variant's pairs (``runs[i]`` was
    timed right before ``bares[i]``; wall and CPU times s, peaks MB)."""
    if not runs or len(runs) != len(bares):
        raise ValueError(f"{key}: expected as many bare processes as runs, at least one")
    ratios = [r.wall_s / b.wall_s for r, b in zip(runs, bares, strict=True)]
    ratio, lo, hi = median_spread(ratios)
    cpu_ratios = [r.cpu_s / b.cpu_s for r, b in zip(runs, bares, strict=True)]
    cpu_ratio, cpu_lo, cpu_hi = median_spread(cpu_ratios)
    fault = is_fault(ratio)
    goal = PROCESS_GOALS[key]
    peaks = [r.peak_mb for r in runs]
    return {
        "run_s": float(np.median([r.wall_s for r in runs])),
        "bare_s": float(np.median([b.wall_s for b in bares])),
        "ratio": ratio,
        "ratio_min": lo,
        "ratio_max": hi,
        "peak_mb": float(np.median(peaks)),
        "peak_mb_max": float(max(peaks)),
        "bare_peak_mb": float(np.median([b.peak_mb for b in bares])),
        "runs_s": [r.wall_s for r in runs],
        "bares_s": [b.wall_s for b in bares],
        "ratios": ratios,
        "peaks_mb": peaks,
        "goal_ratio": goal,
        "meets_goal": not fault and ratio <= goal,
        "measurement_fault": fault,
        "fault_pairs": count_faults(ratios),
        "run_cpu_s": float(np.median([r.cpu_s for r in runs])),
        "bare_cpu_s": float(np.median([b.cpu_s for b in bares])),
        "cpu_ratio": cpu_ratio,
        "cpu_ratio_min": cpu_lo,
        "cpu_ratio_max": cpu_hi,
        "runs_cpu_s": [r.cpu_s for r in runs],
        "bares_cpu_s": [b.cpu_s for b in bares],
        "cpu_ratios": cpu_ratios,
    }


def process_row(
    name: str,
    steps: int,
    timestep: float,
    duration: float,
    measured: dict[str, tuple[Sequence[ProcessTime], Sequence[ProcessTime]]],
) -> ProcessRow:
    """A :class:`ProcessRow` from the (runs, bares) pairs of every variant of
    :data:`VARIANTS` (``measured``: key -> (runs, bares))."""
    variants = {v.key: variant_figures(v.key, *measured[v.key]) for v in VARIANTS}
    pairs = {len(runs) for runs, _ in measured.values()}
    if len(pairs) != 1:
        raise ValueError(f"{name}: every variant needs the same number of pairs, got {pairs}")
    peak = variants["warm"]["peak_mb"]
    meets_peak = peak < PEAK_GOAL_MB
    return {
        "name": name,
        "physics_steps": steps,
        "timestep_s": timestep,
        "duration_s": duration,
        "pairs": pairs.pop(),
        "variants": variants,
        "warm_peak_mb": peak,
        "peak_goal_mb": PEAK_GOAL_MB,
        "meets_peak_goal": meets_peak,
        "meets_goals": meets_peak and all(f["meets_goal"] for f in variants.values()),
    }


def _launch(argv: Sequence[str], env: dict[str, str], cwd: Path) -> ProcessTime:
    """Time one fresh process through :data:`LAUNCHER`; its output goes to a log shown when
    it fails."""
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "out.log"
        cmd = [sys.executable, "-c", LAUNCHER, str(log), *argv]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env, cwd=cwd)
        res = json.loads(out.stdout.strip().splitlines()[-1])
        if res["rc"] != 0:
            tail = log.read_text(errors="replace")[-2000:]
            raise RuntimeError(f"{' '.join(argv)} exited with {res['rc']}:\n{tail}")
    return ProcessTime(float(res["wall_s"]), float(res["peak_mb"]), float(res["cpu_s"]))


class StepPlan(NamedTuple):
    """What a run of a scenario steps: timestep ("" when the model's own), its value s,
    physics steps, the engine's chunk, the start ``qpos``."""

    timestep_arg: str
    timestep: float
    steps: int
    chunk: int
    qpos: tuple[float, ...]
    duration: float


def step_plan(scenario: Scenario) -> StepPlan:
    """The physics steps, chunk and start state a ``veloce run`` of ``scenario`` makes (as
    the engine derives them: ticks of the trajectory at the control period)."""
    from veloce_mj.model import VeloceModel
    from veloce_mj.simulation import build_trajectory

    vm = VeloceModel()
    ts = scenario["simulation"]["timestep"]
    if ts is not None:
        vm.mj.opt.timestep = ts
    dt_phys = float(vm.mj.opt.timestep)
    n_sub = int(round(scenario["simulation"]["control_period"] / dt_phys))
    traj = build_trajectory(scenario, n_sub * dt_phys)
    qpos = vm.configuration(traj.X[0])
    return StepPlan(
        "" if ts is None else repr(float(ts)),
        dt_phys,
        (len(traj.t) - 1) * n_sub,
        engine_chunk(n_sub * dt_phys, dt_phys),
        tuple(float(v) for v in qpos),
        float(traj.duration),
    )


def run_has_no_cache_flag() -> bool:
    """Whether ``veloce run`` has ``--no-cache`` (the on-disk feed-forward cache's bypass)."""
    out = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "run", "--help"],
        capture_output=True,
        text=True,
        check=True,
    )
    return "--no-cache" in out.stdout


def _measure_process_scenario(
    name: str,
    pairs: int,
    length: float | None,
    warm_cache: Path,
    no_cache: bool,
) -> ProcessRow:
    """Pairs of (``veloce run`` variant, bare process) for one shipped scenario."""
    from veloce_mj import MODEL_PATH
    from veloce_mj import scenario as sc

    path = SCENARIO_DIR / f"{name}.toml"
    s = sc.load(path)
    if length is not None:
        s = s.with_overrides({"duration": length})
    plan = step_plan(s)
    qpos = ",".join(repr(v) for v in plan.qpos)
    bare_argv = [sys.executable, "-c", BARE_PROCESS, str(MODEL_PATH), plan.timestep_arg]
    bare_argv += [str(plan.steps), str(plan.chunk), qpos]
    base = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}  # ours must win
    cwd = PACKAGE_DIR.parent
    with tempfile.TemporaryDirectory() as out:
        run_argv = [sys.executable, "-m", "veloce_mj.cli", "run", str(path), "--out", out]
        run_argv += ["--duration", repr(length)] if length is not None else []
        warm_env = {**base, "VELOCE_CACHE_DIR": str(warm_cache)}
        _launch(run_argv, warm_env, cwd)  # fills the warm caches (and the OS file cache)
        measured: dict[str, tuple[list[ProcessTime], list[ProcessTime]]] = {
            v.key: ([], []) for v in VARIANTS
        }
        for _ in range(pairs):
            for v in VARIANTS:
                runs, bares = measured[v.key]
                if v.cold:
                    with tempfile.TemporaryDirectory() as empty:
                        env = {**base, "VELOCE_CACHE_DIR": empty}
                        extra = ("--no-cache",) if no_cache else ()
                        runs.append(_launch([*run_argv, *v.args, *extra], env, cwd))
                else:
                    runs.append(_launch([*run_argv, *v.args], warm_env, cwd))
                bares.append(_launch(bare_argv, base, cwd))
    return process_row(s.name, plan.steps, plan.timestep, plan.duration, dict(measured))


def process_table(
    quick: bool = False,
    pairs: int | None = None,
    progress: Callable[[str], None] | None = None,
    *,
    duration: float | None = None,
    scenarios: Sequence[str] | None = None,
) -> dict[str, Any]:
    """The whole-process table (see the module docstring) as a JSON-ready dict.

    Parameters
    ----------
    quick : bool
        The first of :data:`PROCESS_SCENARIOS` only, :data:`QUICK_PROCESS_PAIRS` pairs,
        :data:`QUICK_DURATION` s.
    pairs : int, optional
        Pairs per variant (default :data:`PROCESS_PAIRS`, quick :data:`QUICK_PROCESS_PAIRS`).
    progress : callable (message), optional
        Called before each scenario.
    duration : float, optional
        Run length, s (overrides ``quick``'s).
    scenarios : sequence of str, optional
        Shipped scenario names instead of the default ones.

    Returns
    -------
    dict
        ``rows`` (one :class:`ProcessRow` each), ``pairs``, ``duration_s`` (None: the
        scenarios' own), ``cold_method`` (what "cold" empties), ``no_cache_flag`` (whether
        ``veloce run --no-cache`` was used), ``goals`` (ratios per variant, peak MB).
    """
    n = pairs if pairs is not None else (QUICK_PROCESS_PAIRS if quick else PROCESS_PAIRS)
    if n < 1:
        raise ValueError(f"pairs must be >= 1, got {n}")
    names = list(scenarios or (PROCESS_SCENARIOS[:1] if quick else PROCESS_SCENARIOS))
    length = run_length(quick, duration)
    no_cache = run_has_no_cache_flag()
    rows = []
    with tempfile.TemporaryDirectory() as warm_cache:
        for i, name in enumerate(names):
            if progress:
                progress(f"[process {i + 1}/{len(names)}] {name}")
            rows.append(_measure_process_scenario(name, n, length, Path(warm_cache), no_cache))
    method = "a fresh empty VELOCE_CACHE_DIR (numba's compiled code, and what else lives there)"
    method += ", --no-cache" if no_cache else "; veloce run has no --no-cache flag"
    return {
        "rows": rows,
        "pairs": n,
        "duration_s": length,
        "cold_method": method,
        "no_cache_flag": no_cache,
        "goals": {**PROCESS_GOALS, "peak_mb": PEAK_GOAL_MB},
    }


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
        ``quick``, ``duration_s`` (the ``duration`` asked for, or None), ``scenarios`` (one
        :class:`BenchRow` each), ``process_table`` (or ``{"skipped": why}``), ``extra``,
        ``peak_rss_mb_this_process`` (MB), ``load_average_before``,
        ``load_average_after`` (1, 5, 15 min), ``machine_load_average`` (the same as
        after), ``measurement_faults`` (rows and variants flagged), ``fault_ratio``.
    """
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
    return {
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


def measurement_faults(rows: Sequence[BenchRow], process_rows: Sequence[ProcessRow]) -> list[str]:
    """The figures flagged as measurement faults: per-step row names, and
    ``"<scenario> <variant> (process)"`` for the whole-process table."""
    out = [r["name"] for r in rows if r.get("measurement_fault")]
    for p in process_rows:
        out += [
            f"{p['name']} {k} (process)" for k, f in p["variants"].items() if f["measurement_fault"]
        ]
    return out


# --------------------------------------------------------------------- tables


def _spread(median: float, lo: float, hi: float, digits: int) -> str:
    """``median [lo-hi]`` with ``digits`` decimals (a ratio and its range)."""
    return f"{median:.{digits}f} [{lo:.{digits}f}-{hi:.{digits}f}]"


def ratio_cell(median: float, lo: float, hi: float, digits: int, fault: bool) -> str:
    """A ratio cell: ``median [lo-hi]``, or ``fault (median [lo-hi])`` when the median is a
    measurement fault (the figure kept for diagnosis, not given as a result)."""
    text = _spread(median, lo, hi, digits)
    return f"fault ({text})" if fault else text


def markdown_table(report: dict[str, Any]) -> str:
    """The per-scenario figures of :func:`run_suite` as a Markdown table (the physics and
    control+rec shares ``n/a`` on rows whose plant is not the multibody model)."""
    rows: list[BenchRow] = report["scenarios"]
    interp = any("interpreted_ratio" in r for r in rows)
    headers = ["scenario", "bare us/step", "closed loop us/step", "ratio (median [range])"]
    headers += ["interpreted ratio"] if interp else []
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
            cells.append(_spread(r["interpreted_ratio"], lo, hi, 2))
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


#: Column titles of the whole-process table's variants.
VARIANT_TITLES = {"cold": "cold", "warm": "warm", "warm_no_outputs": "warm, no plots/MCAP"}


def process_markdown_table(table: dict[str, Any], measure: str = "wall") -> str:
    """The whole-process table of :func:`process_table` in Markdown.

    ``measure="wall"``: per scenario, the bare process (s), each variant's wall time (s)
    and ratio (median [range], goal in the header), the warm run's peak memory (MB) and
    the goals missed. ``measure="cpu"``: the same processes' CPU times (user + system, s)
    and their ratios (no goal: the goals are on wall time; this shows what other load
    on the machine made of them).
    """
    if measure not in ("wall", "cpu"):
        raise ValueError(f"measure must be 'wall' or 'cpu', got {measure!r}")
    cpu = measure == "cpu"
    unit, pre = (" CPU s", "cpu_") if cpu else (" s", "")
    headers = ["scenario", "steps", f"bare process{unit}"]
    for v in VARIANTS:
        title = VARIANT_TITLES[v.key]
        goal = "" if cpu else f" (goal <= {PROCESS_GOALS[v.key]:g})"
        headers += [f"{title}{unit}", f"{title} {pre.replace('_', ' ')}ratio{goal}"]
    if not cpu:
        headers += [f"warm peak MB (goal < {PEAK_GOAL_MB:g})", "goals"]
    body = []
    for r in table["rows"]:
        figs = r["variants"]
        bare = float(np.median([b for f in figs.values() for b in f[f"bares_{pre}s"]]))
        cells = [r["name"], str(r["physics_steps"]), f"{bare:.2f}"]
        for v in VARIANTS:
            f = figs[v.key]
            lo, hi = f[f"{pre}ratio_min"], f[f"{pre}ratio_max"]
            fault = is_fault(f[f"{pre}ratio"])
            ratio = ratio_cell(f[f"{pre}ratio"], lo, hi, 2, fault)
            cells += [f"{f[f'run_{pre}s']:.2f}", ratio]
        if not cpu:
            missed = [VARIANT_TITLES[k] for k, f in figs.items() if not f["meets_goal"]]
            missed += [] if r["meets_peak_goal"] else ["peak"]
            cells += [f"{r['warm_peak_mb']:.0f}"]
            cells += ["met" if not missed else "missed: " + ", ".join(missed)]
        body.append(cells)
    return "\n".join(markdown.table(headers, body))


def main() -> int:
    """``python -m veloce_mj.bench [options]``: the same as ``veloce bench --json [options]``."""
    from veloce_mj.cli import main as cli_main  # argv is parsed by the command line only

    return cli_main(["bench", "--json", *sys.argv[1:]])


if __name__ == "__main__":
    sys.exit(main())
