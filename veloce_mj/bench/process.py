"""The whole-process table of ``veloce bench``: what a user meets, fresh processes timed.

For :data:`PROCESS_SCENARIOS`, fresh ``python -m veloce_mj.cli run SCENARIO`` processes
against a fresh **bare process** that loads the model and calls ``mj_step`` in the engine's
chunks, the same number of steps from the same start state, as pairs (run, then bare):
``cold`` (empty numba cache folder through ``VELOCE_CACHE_DIR``, and ``--no-cache`` when
``veloce run`` has it), ``warm`` (the caches filled by an earlier run) and
``warm_no_outputs`` (warm with ``--no-plots --no-mcap``); wall time from spawn to exit,
CPU time (user + system) and peak memory (the child's ``ru_maxrss``, its VmHWM at exit)
of each process; the goals of :data:`PROCESS_GOALS` and :data:`PEAK_GOAL_MB` are reported
as met or not.

Next to them, the **numba floor**: the bare process that also imports numba and loads one
function from numba's on-disk cache (:data:`FLOOR_PROCESS`). Loading any cached function
first installs numba's implementation registries (their cost and that of ``import numba``:
``docs/performance.md``): this is the least a process running a numba-compiled loop pays
over bare physics, whatever that loop does, so it bounds every warm ratio from below.

Every process of the table runs with Python's bytecode cache on, in a private folder
(``PYTHONPYCACHEPREFIX``; ``PYTHONDONTWRITEBYTECODE`` removed), filled by an untimed first
process of each kind: an installed package has its bytecode compiled (pip does it for a
wheel, Python on the first import of a checkout), so compiling sources at every start
would time the measuring machine's settings rather than the program.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, TypedDict

import numpy as np

from veloce_mj.bench.stats import (
    count_faults,
    engine_chunk,
    is_fault,
    median_spread,
    ratio_cell,
    run_length,
)
from veloce_mj.outputs import markdown
from veloce_mj.resources import package_dir, scenario_dir

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario

#: Scenarios of the whole-process table (``quick``: the first one only).
PROCESS_SCENARIOS = ("pd_ff", "mrac_pd_io", "l1_ff_io")
#: Pairs per variant of the whole-process table (``quick``: :data:`QUICK_PROCESS_PAIRS`).
PROCESS_PAIRS = 5
QUICK_PROCESS_PAIRS = 1
#: Goals of issue 15: whole ``veloce run`` / bare process of the same steps, per variant.
PROCESS_GOALS = {"cold": 4.0, "warm": 2.5, "warm_no_outputs": 1.5}
#: Goal of issue 15: peak memory of a warm ``veloce run``, MB.
PEAK_GOAL_MB = 250.0

#: Spawns ``argv[2:]`` with stdout and stderr to the file ``argv[1]``, waits, prints JSON:
#: wall time from spawn to exit (s), exit code, the child's peak RSS (MB) and CPU time
#: (user + system, s, its own threads and children included). A launcher of its
#: own because Linux carries a parent's peak RSS over into its child's ``ru_maxrss`` across
#: exec: this one is a small interpreter, lighter than any child it measures.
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


#: The numba floor (module docstring): the bare process after ``import numba`` and a call of
#: one function from numba's on-disk cache (which installs numba's registries). A file of
#: its own: numba caches only functions defined in a file. Same argv as :data:`BARE_PROCESS`.
FLOOR_PROCESS = (
    """
import numba

@numba.njit(cache=True)
def one(x):
    return x + 1.0

one(1.0)
"""
    + BARE_PROCESS
)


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


class PairFigures(TypedDict):
    """What every pairing of processes gives (:func:`pairwise`): the bare processes' median
    ``bare_s`` (s), the pairwise wall-time ratios ``ratios`` with their median ``ratio``
    and range, and the same of the CPU times (``cpu_*``)."""

    bare_s: float
    ratio: float
    ratio_min: float
    ratio_max: float
    ratios: list[float]
    cpu_ratio: float
    cpu_ratio_min: float
    cpu_ratio_max: float
    cpu_ratios: list[float]


class VariantFigures(PairFigures):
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
    peak_mb: float
    peak_mb_max: float
    bare_peak_mb: float
    runs_s: list[float]
    bares_s: list[float]
    peaks_mb: list[float]
    goal_ratio: float
    meets_goal: bool
    measurement_fault: bool
    fault_pairs: int
    run_cpu_s: float
    bare_cpu_s: float
    runs_cpu_s: list[float]
    bares_cpu_s: list[float]


class ProcessRow(TypedDict):
    """One scenario of the whole-process table: its run (steps, timestep s, duration s),
    the pairs per variant, the figures per variant (:class:`VariantFigures`, keyed by
    :data:`VARIANTS`), the warm run's peak memory against :data:`PEAK_GOAL_MB`, whether
    every goal is met, the numba floor (:class:`FloorFigures`; None when not measured) and
    ``cold_minus_warm_s``, the cold start's cost over a warm one: the median over the pair
    rounds of the cold run's wall time minus the warm run's (numba compiling the law and the
    loop, the caches filled), s."""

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
    numba_floor: FloorFigures | None
    cold_minus_warm_s: float


class FloorFigures(PairFigures):
    """The numba floor of one scenario (module docstring): the floor processes' median
    ``floor_s`` (s), each round's ``floors_s`` (s, in the order of the variants' runs) and
    the pairs' figures (:class:`PairFigures`)."""

    floor_s: float
    floors_s: list[float]


def pairwise(
    what: str, measured: Sequence[ProcessTime], bares: Sequence[ProcessTime]
) -> PairFigures:
    """The figures every pairing of processes shares.

    Parameters
    ----------
    what : str
        The measured side's name (for the error message).
    measured, bares : sequence of ProcessTime
        The pairs: ``measured[i]`` was timed right before ``bares[i]``.

    Returns
    -------
    PairFigures
        The bare median (s) and the pairwise wall and CPU time ratios, each with its median
        and range.

    Raises
    ------
    ValueError
        Not as many bare processes as measured ones, or none.
    """
    if not measured or len(measured) != len(bares):
        raise ValueError(f"{what}: expected as many bare processes as runs, at least one")
    pairs = list(zip(measured, bares, strict=True))
    ratios = [m.wall_s / b.wall_s for m, b in pairs]
    cpu_ratios = [m.cpu_s / b.cpu_s for m, b in pairs]
    ratio, lo, hi = median_spread(ratios)
    cpu_ratio, cpu_lo, cpu_hi = median_spread(cpu_ratios)
    return {
        "bare_s": float(np.median([b.wall_s for b in bares])),
        "ratio": ratio,
        "ratio_min": lo,
        "ratio_max": hi,
        "ratios": ratios,
        "cpu_ratio": cpu_ratio,
        "cpu_ratio_min": cpu_lo,
        "cpu_ratio_max": cpu_hi,
        "cpu_ratios": cpu_ratios,
    }


def floor_figures(floors: Sequence[ProcessTime], bares: Sequence[ProcessTime]) -> FloorFigures:
    """The numba floor's figures of its pairs.

    Parameters
    ----------
    floors, bares : sequence of ProcessTime
        The pairs: ``floors[i]`` was timed right before ``bares[i]``.

    Returns
    -------
    FloorFigures
        :func:`pairwise`'s figures and the floor processes' wall times and their median.
    """
    shared = pairwise("floor", floors, bares)
    walls = [f.wall_s for f in floors]
    return {**shared, "floor_s": float(np.median(walls)), "floors_s": walls}


def variant_figures(
    key: str, runs: Sequence[ProcessTime], bares: Sequence[ProcessTime]
) -> VariantFigures:
    """Medians, pairwise ratios, faults and goal of one variant's pairs.

    Parameters
    ----------
    key : str
        The variant (a key of :data:`PROCESS_GOALS`).
    runs, bares : sequence of ProcessTime
        The pairs: ``runs[i]`` was timed right before ``bares[i]``.

    Returns
    -------
    VariantFigures
        Wall and CPU times (s), peaks (MB), the ratios with their range, the faults and
        whether the goal is met.
    """
    shared = pairwise(key, runs, bares)
    fault = is_fault(shared["ratio"])
    goal = PROCESS_GOALS[key]
    peaks = [r.peak_mb for r in runs]
    figures: VariantFigures = {
        **shared,
        "run_s": float(np.median([r.wall_s for r in runs])),
        "peak_mb": float(np.median(peaks)),
        "peak_mb_max": float(max(peaks)),
        "bare_peak_mb": float(np.median([b.peak_mb for b in bares])),
        "runs_s": [r.wall_s for r in runs],
        "bares_s": [b.wall_s for b in bares],
        "peaks_mb": peaks,
        "goal_ratio": goal,
        "meets_goal": not fault and shared["ratio"] <= goal,
        "measurement_fault": fault,
        "fault_pairs": count_faults(shared["ratios"]),
        "run_cpu_s": float(np.median([r.cpu_s for r in runs])),
        "bare_cpu_s": float(np.median([b.cpu_s for b in bares])),
        "runs_cpu_s": [r.cpu_s for r in runs],
        "bares_cpu_s": [b.cpu_s for b in bares],
    }
    return figures


def process_row(
    name: str,
    steps: int,
    timestep: float,
    duration: float,
    measured: dict[str, tuple[Sequence[ProcessTime], Sequence[ProcessTime]]],
    floor: tuple[Sequence[ProcessTime], Sequence[ProcessTime]] | None = None,
) -> ProcessRow:
    """One scenario's row of the whole-process table.

    Parameters
    ----------
    name : str
        The scenario.
    steps : int
        Physics steps of its run.
    timestep, duration : float
        Its physics step and run length, s.
    measured : dict
        Variant key (every one of :data:`VARIANTS`) -> (runs, bares), the pairs.
    floor : tuple of (floors, bares), optional
        The numba floor's pairs, when measured.

    Returns
    -------
    ProcessRow
        The figures of every variant, the warm run's peak memory and the goals.

    Raises
    ------
    ValueError
        The variants do not have the same number of pairs.
    """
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
        "numba_floor": None if floor is None else floor_figures(*floor),
        "cold_minus_warm_s": cold_minus_warm_s(variants),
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
    """What a ``veloce run`` of ``scenario`` steps, as the engine derives it.

    Parameters
    ----------
    scenario : Scenario
        The scenario (its duration already set).

    Returns
    -------
    StepPlan
        The physics steps (the trajectory's ticks at the control period), the chunk and the
        start state.
    """
    from veloce_mj.engine.simulation import build_trajectory
    from veloce_mj.robot.model import VeloceModel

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


def child_environment(pycache: Path) -> dict[str, str]:
    """The environment of every measured process.

    Parameters
    ----------
    pycache : Path
        Folder of Python's bytecode cache (module docstring).

    Returns
    -------
    dict
        This process's environment with the bytecode cache on in ``pycache`` and without
        ``NUMBA_CACHE_DIR`` (the table sets each process's cache folder).
    """
    drop = ("NUMBA_CACHE_DIR", "PYTHONDONTWRITEBYTECODE")
    env = {k: v for k, v in os.environ.items() if k not in drop}
    return {**env, "PYTHONPYCACHEPREFIX": str(pycache)}


def _measure_process_scenario(
    name: str,
    pairs: int,
    length: float | None,
    warm_cache: Path,
    no_cache: bool,
) -> ProcessRow:
    """Pairs of (``veloce run`` variant, bare process) and (numba floor, bare process) for
    one shipped scenario (``warm_cache``: the warm runs' cache folder, and the bytecode
    cache's)."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.resources import model_path

    path = scenario_dir() / f"{name}.toml"
    s = sc.load(path)
    if length is not None:
        s = s.with_overrides({"duration": length})
    plan = step_plan(s)
    qpos = ",".join(repr(v) for v in plan.qpos)
    plan_args = [str(model_path()), plan.timestep_arg, str(plan.steps), str(plan.chunk), qpos]
    bare_argv = [sys.executable, "-c", BARE_PROCESS, *plan_args]
    base = child_environment(warm_cache / "pycache")
    cwd = package_dir().parent
    with tempfile.TemporaryDirectory() as out:
        floor_file = Path(out) / "numba_floor.py"
        floor_file.write_text(FLOOR_PROCESS)
        floor_argv = [sys.executable, str(floor_file), *plan_args]
        floor_env = {**base, "NUMBA_CACHE_DIR": str(warm_cache / "floor")}
        run_argv = [sys.executable, "-m", "veloce_mj.cli", "run", str(path), "--out", out]
        run_argv += ["--duration", repr(length)] if length is not None else []
        warm_env = {**base, "VELOCE_CACHE_DIR": str(warm_cache)}
        _launch(run_argv, warm_env, cwd)  # fills the warm caches (and the OS file cache)
        _launch(floor_argv, floor_env, cwd)  # fills numba's cache of the floor
        _launch(bare_argv, base, cwd)
        measured: dict[str, tuple[list[ProcessTime], list[ProcessTime]]] = {
            v.key: ([], []) for v in VARIANTS
        }
        floor: tuple[list[ProcessTime], list[ProcessTime]] = ([], [])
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
            floor[0].append(_launch(floor_argv, floor_env, cwd))
            floor[1].append(_launch(bare_argv, base, cwd))
    return process_row(s.name, plan.steps, plan.timestep, plan.duration, dict(measured), floor)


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
        ``veloce run --no-cache`` was used), ``goals`` (ratios per variant, peak MB),
        ``bytecode`` (how the processes find their bytecode).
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
        "bytecode": "cached (PYTHONPYCACHEPREFIX, filled by an untimed first process)",
    }


#: Column titles of the whole-process table's variants.
VARIANT_TITLES = {"cold": "cold", "warm": "warm", "warm_no_outputs": "warm, no plots/MCAP"}


def process_markdown_table(table: dict[str, Any], measure: str = "wall") -> str:
    """The whole-process table of :func:`process_table` in Markdown.

    Parameters
    ----------
    table : dict
        :func:`process_table`'s result (with ``rows``).
    measure : {"wall", "cpu"}
        ``wall``: per scenario, the bare process (s), each variant's wall time (s) and ratio
        (median [range], goal in the header), the warm run's peak memory (MB) and the goals
        missed. ``cpu``: the same processes' CPU times (user + system, s) and their ratios
        (no goal: the goals are on wall time; this shows what other load on the machine
        made of them).

    Returns
    -------
    str
        The table's lines.

    Raises
    ------
    ValueError
        Another ``measure``.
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


def cold_minus_warm_s(variants: dict[str, VariantFigures]) -> float:
    """The cold start's cost over a warm one, s: the median over the pair rounds of the cold
    run's wall time minus the warm run's (numba compiling the law and the loop, the caches
    filled; also read from a saved result that predates the field)."""
    cold, warm = variants["cold"]["runs_s"], variants["warm"]["runs_s"]
    return float(np.median(np.subtract(cold, warm)))


def floor_markdown_table(table: dict[str, Any]) -> str:
    """The numba floor of every row of :func:`process_table` in Markdown.

    Parameters
    ----------
    table : dict
        :func:`process_table`'s result (with ``rows``).

    Returns
    -------
    str
        Per scenario: the bare process, the floor process (s) and their ratio, median
        [range], in wall and CPU time; beside it the warm runs' ratios, which the floor
        bounds from below ("-": no floor measured), and the cold start's cost over a
        warm one (``cold_minus_warm_s``).
    """
    headers = ["scenario", "bare process s", "numba floor s", "floor ratio", "floor cpu ratio"]
    headers += ["warm, no plots/MCAP ratio", "warm ratio", "cold - warm s"]
    body = []
    for r in table["rows"]:
        floor, figs = r.get("numba_floor"), r["variants"]
        cells = [r["name"]]
        if floor:
            cells += [f"{floor['bare_s']:.2f}", f"{floor['floor_s']:.2f}"]
            for pre in ("", "cpu_"):
                median, lo, hi = (floor[f"{pre}ratio{k}"] for k in ("", "_min", "_max"))
                cells.append(ratio_cell(median, lo, hi, 2, is_fault(median)))
        else:
            cells += ["-"] * 4
        for key in ("warm_no_outputs", "warm"):
            f = figs[key]
            cells.append(ratio_cell(f["ratio"], f["ratio_min"], f["ratio_max"], 2, False))
        cells.append(f"{r.get('cold_minus_warm_s', cold_minus_warm_s(figs)):.2f}")
        body.append(cells)
    return "\n".join(markdown.table(headers, body))
