"""The report's task runner: one simulation per :class:`Task`, in worker processes.

A task names a scenario file, dotted-key overrides (:meth:`Scenario.with_overrides`) and what
to bring back: the tracking indices (against q_d, and for MRAC-PD also against the
reference-model output q_m), a few arrays for the composite figures, the run's plots. Tasks
are plain picklable data so that :func:`run_tasks` can spread them over ``spawn`` worker
processes; a run that diverges or fails comes back with a status, never as an exception.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, TypedDict

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

    from .cells import CellStore

FloatArray = npt.NDArray[np.float64]
#: Index key (``iae_c``, ..., ``max_torque``, ``max_err_c``) -> value (see :data:`INDICES`).
Metrics = dict[str, float]
#: Which indices of a result: against q_d (``metrics``) or against q_m (``metrics_qm``).
MetricsKind = Literal["metrics", "metrics_qm"]
#: Arrays a task can bring back (each (n,), in SI units).
ArrayName = Literal["t", "x", "x_d", "x_err", "payload"]

#: Report index key -> key of :func:`veloce_mj.metrics.tracking_metrics` it is read from.
INDICES = {
    "iae_c": "iae_cartesian_mm_s",
    "iae_j": "iae_joint_deg_s",
    "itae_c": "itae_cartesian_mm_s2",
    "itae_j": "itae_joint_deg_s2",
    "rmse_c": "rmse_cartesian_mm",
    "rmse_j": "rmse_joint_deg",
    "iue": "iau_nm_s",
    "max_torque": "max_torque_nm",
    "max_err_c": "max_error_cartesian_mm",
}


class TaskResult(TypedDict, total=False):
    """What :func:`run_task` returns (``results.json`` holds it without ``arrays``).

    ``status`` is "completed", "diverged", "interrupted" or "error" (then ``message`` says
    why); ``duration``, ``stop_time`` and ``saturation_time_s`` (the torque command at its
    limit) in s; ``metrics`` against q_d, ``metrics_qm``
    against q_m (MRAC-PD); ``wall_s`` the task's wall time, s; ``seed`` the scenario's seed
    (noise and parameter error are drawn from it).
    """

    key: str
    label: str
    status: str
    message: str
    stop_time: float | None
    duration: float
    metrics: Metrics
    metrics_qm: Metrics
    metrics_qm_error: str
    saturation_time_s: float
    arrays: dict[str, FloatArray]
    wall_s: float
    seed: int


@dataclass
class Task:
    """One simulation of the report (picklable, run in a worker process).

    Attributes
    ----------
    key : str
        Unique name of the task; the key of its result.
    scenario : str
        Path of the scenario file.
    overrides : dict
        Dotted-key overrides applied to the scenario (:meth:`Scenario.with_overrides`).
    controller : dict or None
        Replaces ``[controller]`` (``name`` and ``params``): the PD-FF baseline.
    vs_qm : bool
        Also the errors against the reference-model output q_m (MRAC-PD).
    plots : str or None
        Folder for the run's plots; None: no plots.
    keep : tuple of ArrayName
        Arrays to return: "t", "x", "x_d", "x_err" (x - x_d), "payload".
    label : str
        Human-readable name (plot titles, progress lines).
    """

    key: str
    scenario: str
    overrides: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] | None = None
    vs_qm: bool = False
    plots: str | None = None
    keep: tuple[ArrayName, ...] = ()
    label: str = ""


def tracking_indices(
    result: SimulationResult, q_ref: FloatArray | None = None, X_ref: FloatArray | None = None
) -> Metrics:
    """The report's indices of a run against q_d and X_d, or against ``q_ref``/``X_ref``.

    Parameters
    ----------
    result : SimulationResult
        The run.
    q_ref : (n, 4) array, rad, optional
        Joint reference instead of q_d.
    X_ref : (n, 4) array, m, optional
        Cartesian reference instead of X_d.

    Returns
    -------
    Metrics
        Every key of :data:`INDICES` (mm and deg based, see :mod:`veloce_mj.metrics`).
    """
    from veloce_mj import metrics

    q_d = result.q_d if q_ref is None else q_ref
    X_d = result.X_d if X_ref is None else X_ref
    m = metrics.tracking_metrics(result.t, result.q, q_d, result.X, X_d, result.torque)
    return {key: float(m[src]) for key, src in INDICES.items()}


def reference_pose(result: SimulationResult) -> FloatArray:
    """Pose of the MRAC reference-model output q_m along a run (forward kinematics).

    Returns
    -------
    (n, 4) array
        [x, y, z, s] of FK(q_m), m (rad for s).
    """
    from veloce_mj.robot import kinematics

    return np.asarray(kinematics.fk(result.signals["q_m"], guess=result.X_d), dtype=float)


def _arrays(result: SimulationResult, keep: Sequence[ArrayName]) -> dict[str, FloatArray]:
    pick: dict[ArrayName, Callable[[], FloatArray]] = {
        "t": lambda: result.t,
        "x": lambda: result.X[:, 0],
        "x_d": lambda: result.X_d[:, 0],
        "x_err": lambda: result.X[:, 0] - result.X_d[:, 0],
        "payload": lambda: result.payload,
    }
    return {name: np.array(pick[name](), dtype=float) for name in keep if name in pick}


def _reference_indices(result: SimulationResult, out: TaskResult) -> FloatArray | None:
    """Fill ``metrics_qm`` (MRAC-PD); returns X_m, or None when FK failed (diverged run)."""
    try:
        X_m = reference_pose(result)
    except Exception as exc:  # FK of a diverged run: reported, not fatal
        out["metrics_qm_error"] = str(exc)
        return None
    out["metrics_qm"] = tracking_indices(result, result.signals["q_m"], X_m)
    return X_m


def _scenario(task: Task) -> Scenario:
    """The task's scenario: the file with its overrides (and the controller swap) applied."""
    from veloce_mj.engine import scenario as sc

    scn = sc.load(task.scenario)
    overrides = dict(task.overrides)
    if task.controller is not None:
        # dotted keys set exactly their value: the baseline's name and its whole params table
        overrides["controller.name"] = task.controller["name"]
        overrides["controller.params"] = dict(task.controller.get("params", {}))
    return scn.with_overrides(overrides) if overrides else scn


def check_tasks(tasks: Sequence[Task]) -> None:
    """Every check each task's simulation would make before its run
    (:func:`~veloce_mj.design.campaigns.spec.check_run`: its size, trajectory, windows and
    records, the controller's parameters; once per distinct scenario apart from the seed),
    before any task runs: options that leave a run the engine refuses (a duration too short
    for a run's records, for instance) are bad input, not a table of failed runs.

    Parameters
    ----------
    tasks : sequence of Task
        The report's runs.

    Raises
    ------
    ScenarioError
        The first refusal, prefixed with the task's label.
    """
    from veloce_mj.design.campaigns.spec import check_run
    from veloce_mj.errors import ScenarioError, VeloceError

    checked: set[str] = set()
    for task in tasks:
        try:
            check_run(_scenario(task), checked)
        except VeloceError as exc:
            raise ScenarioError(f"run {task.label}: {exc}") from None


def _collect(task: Task, res: SimulationResult, out: TaskResult) -> None:
    """Fill ``out`` with the run's status, indices, saturation time, plots and arrays."""
    from veloce_mj import metrics

    from .figures import case_plots

    out["status"], out["message"], out["stop_time"] = res.status, res.message, res.stop_time
    out["duration"] = float(res.t[-1]) if len(res.t) else 0.0
    out["saturation_time_s"] = metrics.saturation_time(res.t, res.torque_cmd, res.torque_limit)
    if len(res.t) >= 2:
        out["metrics"] = tracking_indices(res)
        X_m = _reference_indices(res, out) if task.vs_qm and "q_m" in res.signals else None
        if task.plots:
            case_plots(res, Path(task.plots), task.label, X_m)
        out["arrays"] = _arrays(res, task.keep)


def run_task(task: Task) -> TaskResult:
    """Simulate one task; returns its indices (and the requested arrays).

    Never raises for a run that diverges or fails (``status`` says so: ``"error"`` with the
    message for a bad scenario, a failing run or a failing evaluation), except
    KeyboardInterrupt. ``seed`` is the scenario's seed.
    """
    from veloce_mj.design.tuning.tune import register_controllers
    from veloce_mj.engine import simulation

    register_controllers()
    t0 = time.perf_counter()
    out: TaskResult = {"key": task.key, "label": task.label}
    try:
        scn = _scenario(task)
        out["seed"] = int(scn["seed"])
        # its trajectory memoized per process; Ctrl-C ends the whole batch, not one run
        res = simulation.end_batch_if_interrupted(simulation.simulate(scn))
        _collect(task, res, out)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # a bug or bad input: reported in the table, not fatal
        out.pop("arrays", None)
        out["status"], out["message"] = "error", f"{type(exc).__name__}: {exc}"
    out["wall_s"] = time.perf_counter() - t0
    return out


Progress = Callable[[int, int, TaskResult], None]


def _crashed(task: Task, message: str) -> TaskResult:
    return {"key": task.key, "label": task.label, "status": "error", "message": message}


def run_tasks(
    tasks: Sequence[Task],
    jobs: int = 1,
    progress: Progress | None = None,
    *,
    backend: str = "process",
    ray_address: str | None = None,
    store: CellStore | None = None,
) -> dict[str, TaskResult]:
    """Run tasks, ``jobs`` at a time (1 with the process backend: in this process, in order).

    Parameters
    ----------
    tasks : sequence of Task
        Every simulation (unique keys).
    jobs : int
        Parallel runs: worker processes, or Ray CPUs of a local Ray instance.
    progress : callable (done, total, result), optional
        Called after each task, in completion order.
    backend : {"process", "ray"}
        A local ``spawn`` process pool (:func:`~veloce_mj.report.backends.run_on_pool`,
        the pool of ``veloce sweep``) or Ray tasks
        (:func:`~veloce_mj.report.backends.run_on_ray`).
    ray_address : str, optional
        With ``backend="ray"``: connect to this cluster instead of starting Ray locally.
    store : CellStore, optional
        Where each finished run is kept as it ends (:mod:`~veloce_mj.report.cells`); the
        tasks it already holds (resumed) are not run again.

    Returns
    -------
    dict
        Task key -> its result, in the tasks' order; a task whose worker process died gives
        an ``"error"`` result.
    """
    from . import backends

    backends.check_backend(backend)
    total = len(tasks)
    results: dict[str, TaskResult] = {} if store is None else store.load(tasks)
    by_key = {t.key: t for t in tasks}

    def keep(res: TaskResult) -> None:
        results[res["key"]] = res
        if store is not None:
            store.save(by_key[res["key"]], res)
        if progress:
            progress(len(results), total, res)

    tasks_left = [t for t in tasks if t.key not in results]
    crash: str | None = None
    if tasks_left:
        if backend == "ray":
            backends.run_on_ray(run_task, tasks_left, max(1, jobs), keep, ray_address)
        elif jobs <= 1:
            backends.run_in_process(run_task, tasks_left, keep)
        else:
            crash = backends.run_on_pool(run_task, tasks_left, jobs, keep)
    for task in tasks:  # runs lost with a crashed worker
        if task.key not in results:
            keep(_crashed(task, f"worker crashed: {crash}"))
    return {t.key: results[t.key] for t in tasks}
