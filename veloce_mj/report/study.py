"""The report's study: control periods, physics steps, figure sweeps, and the list of its runs.

Every thesis scenario of :data:`~veloce_mj.report.thesis.TABLES` runs at the control periods
:data:`PERIODS` with the physics step fixed at :data:`PHYSICS_STEP` (so that only the
controller's sampling changes), plus a PD-FF baseline (:data:`BASELINE`, thesis Table 2.2) on
the first scenario of each table, a physics-step check (:data:`CHECK_STEPS` at
:data:`CHECK_PERIOD`), the Fig 5.3 single moves (:data:`FIG53_TARGETS_MM`) and the Fig 6.15
beta sweep (:data:`FIG615_BETAS`). :func:`build_tasks` turns that into
:class:`~veloce_mj.report.runner.Task` objects; :func:`task_key` names their results.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .runner import Task
from .thesis import TABLES

#: Control periods of the convergence study, s.
PERIODS = (1e-3, 5e-4, 2e-4, 1e-4)
#: Period used for the comparison with the thesis (the finest; converged, see the report).
COMPARISON_PERIOD = 1e-4
#: Physics step of every run, s (so that only the control period changes between columns).
PHYSICS_STEP = 1e-4
#: Recording period of every run, s (metrics are computed on the same 1 kHz grid).
RECORD_PERIOD = 1e-3
#: Duration of every run with ``--quick``, s.
QUICK_DURATION = 3.0
#: Physics steps of the physics-step check (at control period :data:`CHECK_PERIOD`), s.
CHECK_STEPS = (5e-4, 2.5e-4, 1e-4, 5e-5)
#: Control period of the physics-step check, s.
CHECK_PERIOD = 5e-4
#: Fig 5.3 targets: x of the single move from the centre, mm.
FIG53_TARGETS_MM = (-150.0, -100.0, -50.0, 50.0, 100.0, 150.0)
#: Fig 6.15: orders of the FO adaptation.
FIG615_BETAS = (0.6, 0.7, 0.75, 0.8, 0.9, 1.0)
#: Fig 6.15: the two time windows, s (a payload change 0.2 s after each start).
FIG615_WINDOWS = ((2.6, 3.6), (5.4, 6.4))

#: The PD-FF baseline controller (thesis Table 2.2 gains).
BASELINE: dict[str, Any] = {"name": "pd_ff", "params": {"kp": 600.0, "kd": 4.0}}
#: Cases of the physics-step check: scenario file and controller override (None: its own).
CHECK_CASES: tuple[tuple[str, dict[str, Any] | None], ...] = (
    ("l1_ff_io.toml", None),
    ("l1_ff_io.toml", BASELINE),
    ("mrac_pd_io.toml", None),
)
#: Suffix of a task run with the baseline controller instead of the file's.
BASELINE_SUFFIX = "+pd_ff"


def scenario_dir() -> Path:
    """The shipped ``scenarios/`` folder (next to the package)."""
    from veloce_mj.resources import scenario_dir as shipped

    return shipped()


def file_stem(fname: str) -> str:
    """A scenario file name without ``.toml`` (the name of its results and plot folder)."""
    return fname.removesuffix(".toml")


def task_key(stem: str, period: float, extra: str = "") -> str:
    """Key of a table run: ``<stem><extra>@<period in ms>ms``, e.g. ``l1_ff_io+pd_ff@0.1ms``."""
    return f"{stem}{extra}@{period * 1e3:g}ms"


def check_key(case: str, timestep: float) -> str:
    """Key of a physics-step check run, e.g. ``check:l1_ff_io+pd_ff:0.0001``."""
    return f"check:{case}:{timestep:g}"


def fig53_key(target_mm: float) -> str:
    """Key of a Fig 5.3 single move to x = ``target_mm``."""
    return f"fig53:{target_mm:g}"


def fig615_key(beta: float) -> str:
    """Key of a Fig 6.15 run with FO adaptation order ``beta``."""
    return f"fig615:{beta:g}"


def period_overrides(period: float, timestep: float = PHYSICS_STEP) -> dict[str, Any]:
    """Control period, physics step and a 1 kHz record for a run at ``period`` s.

    Parameters
    ----------
    period : float
        Control period, s.
    timestep : float
        Physics step, s (capped at ``period``).

    Returns
    -------
    dict
        Dotted-key overrides for :meth:`Scenario.with_overrides`.
    """
    step = min(timestep, period)
    return {
        "simulation.control_period": period,
        "simulation.timestep": step,
        "simulation.record_every": max(1, int(round(RECORD_PERIOD / period))),
    }


def run_length(quick: bool, duration: float | None) -> float | None:
    """The shortened run length, s: ``duration`` if given, else :data:`QUICK_DURATION` with
    ``quick``, else None (every scenario's own)."""
    if duration is not None:
        return duration
    return QUICK_DURATION if quick else None


def _table_tasks(sdir: Path, out_dir: Path, dur: dict[str, Any], case_plots: bool) -> list[Task]:
    tasks: list[Task] = []
    for table in TABLES:
        for label, fname in table.rows:
            for p in PERIODS:
                plotted = case_plots and p == COMPARISON_PERIOD
                tasks.append(
                    Task(
                        task_key(file_stem(fname), p),
                        str(sdir / fname),
                        {**period_overrides(p), **dur},
                        vs_qm=table.mrac,
                        plots=str(out_dir / "plots" / file_stem(fname)) if plotted else None,
                        label=f"{file_stem(fname)} ({label})",
                    )
                )
        fname = table.rows[0][1]
        for p in PERIODS:
            tasks.append(
                Task(
                    task_key(file_stem(fname), p, BASELINE_SUFFIX),
                    str(sdir / fname),
                    {**period_overrides(p), **dur},
                    controller=BASELINE,
                    label=f"PD-FF on {file_stem(fname)}",
                )
            )
    return tasks


def check_case(fname: str, controller: dict[str, Any] | None) -> str:
    """Name of a physics-step check case (its rows in the table), e.g. ``l1_ff_io+pd_ff``."""
    return file_stem(fname) + (BASELINE_SUFFIX if controller else "")


def _check_tasks(sdir: Path, dur: dict[str, Any]) -> list[Task]:
    return [
        Task(
            check_key(check_case(fname, ctrl), ts),
            str(sdir / fname),
            {**period_overrides(CHECK_PERIOD, ts), **dur},
            controller=ctrl,
            vs_qm=fname.startswith("mrac"),
            label=check_case(fname, ctrl),
        )
        for fname, ctrl in CHECK_CASES
        for ts in CHECK_STEPS
    ]


def _figure_tasks(sdir: Path, dur: dict[str, Any], fig53_dur: dict[str, Any]) -> list[Task]:
    tasks = []
    for xf in FIG53_TARGETS_MM:  # single moves from the centre (MRAC-PD IO)
        pts = [[0.0, 0.0, -0.65, 0.0]] + [[xf * 1e-3, 0.0, -0.65, 0.0]] * 3
        tasks.append(
            Task(
                fig53_key(xf),
                str(sdir / "single_move_mrac.toml"),
                {**period_overrides(COMPARISON_PERIOD), "trajectory.points": pts, **fig53_dur},
                keep=("t", "x", "x_d"),
                label=f"x_f = {xf:g} mm",
            )
        )
    for beta in FIG615_BETAS:  # disturbance on x (L1-FF FO adaptation, payload)
        tasks.append(
            Task(
                fig615_key(beta),
                str(sdir / "l1_ff_fo_adaptation_payload.toml"),
                {
                    **period_overrides(COMPARISON_PERIOD),
                    **dur,
                    "controller.params.adaptation_order": beta,
                },
                keep=("t", "x_err", "payload"),
                label=f"beta = {beta:g}",
            )
        )
    return tasks


def build_tasks(
    out_dir: Path,
    quick: bool = False,
    *,
    duration: float | None = None,
    case_plots: bool = True,
) -> list[Task]:
    """Every simulation of the report.

    Parameters
    ----------
    out_dir : Path
        The report's folder (per-case plots go to ``out_dir/plots/<scenario>``).
    quick : bool
        Every run but the Fig 5.3 moves (1.5 s already) ends at :data:`QUICK_DURATION`.
    duration : float, optional
        Every run, the Fig 5.3 moves included, ends at this time, s (overrides ``quick``).
    case_plots : bool
        Write the plots of every case at the comparison period.

    Returns
    -------
    list of Task
        Table runs, baselines, physics-step check, then the figures' runs.
    """
    sdir = scenario_dir()
    length = run_length(quick, duration)
    dur: dict[str, Any] = {} if length is None else {"duration": length}
    fig53_dur: dict[str, Any] = {} if duration is None else {"duration": duration}
    return (
        _table_tasks(sdir, out_dir, dur, case_plots)
        + _check_tasks(sdir, dur)
        + _figure_tasks(sdir, dur, fig53_dur)
    )
