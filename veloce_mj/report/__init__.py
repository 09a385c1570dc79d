"""The thesis' result tables regenerated: ``veloce report`` (Tables 5.3, 5.4, 6.2, 6.3).

Runs every thesis scenario of chapters 5 and 6 (``scenarios/mrac_pd_*.toml``,
``scenarios/l1_ff_*.toml``) and a PD-FF baseline on each (the same scenario with the controller
swapped for ``pd_ff``, Table 2.2 gains) at the control periods :data:`PERIODS`, in parallel
worker processes, and writes ``report.md`` with

* each table's indices (IAE, ITAE, RMSE in mm for the Cartesian error and deg for the joint
  error, errata: the thesis swaps the labels; IUE in N m s) next to the thesis' printed
  values, the FO/IO ratios of both, and the PD-FF baseline, at the comparison period
  :data:`COMPARISON_PERIOD` (the converged one, see the convergence table);
* the same indices at every control period (1, 0.5, 0.2, 0.1 ms) with the physics step fixed
  at :data:`PHYSICS_STEP`, so that only the controller's sampling changes;
* for MRAC-PD the errors against the desired trajectory q_d *and* against the reference-model
  output q_m (each row says which);
* a physics-step check (same control period, finer MuJoCo steps);
* Fig 5.3 (single moves to several targets) and Fig 6.15 (payload disturbance on x for several
  beta of the FO adaptation) regenerated, and the plots of every case;
* a statement of where we differ from the thesis and why.

Gains are the thesis' as printed (Tables 5.2, 6.1) except where an erratum forces a change,
which the report names; nothing is tuned to the thesis' numbers. ``--quick`` shortens every
run to :data:`QUICK_DURATION` (for CI), ``--duration`` to any length (a smoke test); the
report says so at the top.

Modules, one concern each (this package re-exports their public names):

* :mod:`.thesis`: the thesis' printed values and which scenario regenerates each row;
* :mod:`.study`: control periods, physics steps, figure sweeps, and the list of runs;
* :mod:`.runner`: one simulation per task, in worker processes;
* :mod:`.figures`: per-case plots and Figs 5.3, 6.15;
* :mod:`.tables`: the Markdown tables (:func:`veloce_mj.outputs.markdown.table`);
* :mod:`.document`: ``report.md`` and ``results.json``;
* :mod:`.generate`: :func:`run_report` and :func:`run_comparison`, end to end;

and the Monte-Carlo comparison (``veloce report --plant ... --seeds N``):

* :mod:`.conditions`: the plants, the effects alone, the sensitivity variants, the cases;
* :mod:`.montecarlo`: its runs (every case, plant, variant and seed);
* :mod:`.backends`: in this process, a process pool or Ray (as ``veloce sweep``);
* :mod:`.statistics`: spread over seeds, bootstrap intervals of ratios, verdicts;
* :mod:`.claims`: the thesis' three conclusions as ratios;
* :mod:`.fig615`: Fig 6.15's claim tested;
* :mod:`.findings`: cells, ratios, attribution, headline as data;
* :mod:`.montecarlo_document`: its ``report.md`` and ``report.json``.

Layering: a consumer of scenarios, simulation, metrics and plots; nothing below imports it.
Progress goes through a callback (the CLI prints it).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from .document import discussion, mrac_epsilon, write_report
from .generate import rewrite_comparison, run_comparison, run_report
from .montecarlo import StudyOptions
from .runner import (
    INDICES,
    Metrics,
    MetricsKind,
    Progress,
    Task,
    TaskResult,
    reference_pose,
    run_task,
    run_tasks,
    tracking_indices,
)
from .study import (
    BASELINE,
    CHECK_CASES,
    CHECK_PERIOD,
    CHECK_STEPS,
    COMPARISON_PERIOD,
    FIG53_TARGETS_MM,
    FIG615_BETAS,
    FIG615_WINDOWS,
    PERIODS,
    PHYSICS_STEP,
    QUICK_DURATION,
    RECORD_PERIOD,
    build_tasks,
    period_overrides,
    scenario_dir,
    task_key,
)
from .tables import (
    comparison_table,
    convergence,
    fig615_table,
    fmt_value,
    period_table,
    physics_check_table,
)
from .thesis import METRIC_KEYS, METRIC_LABELS, TABLES, THESIS, Table

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario


def override(scn: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """Old name of :meth:`Scenario.with_overrides` (kept for its callers): the scenario with
    dotted-key overrides applied and validated again."""
    return scn.with_overrides(overrides)


__all__ = [
    "BASELINE",
    "CHECK_CASES",
    "CHECK_PERIOD",
    "CHECK_STEPS",
    "COMPARISON_PERIOD",
    "FIG53_TARGETS_MM",
    "FIG615_BETAS",
    "FIG615_WINDOWS",
    "INDICES",
    "METRIC_KEYS",
    "METRIC_LABELS",
    "PERIODS",
    "PHYSICS_STEP",
    "QUICK_DURATION",
    "RECORD_PERIOD",
    "StudyOptions",
    "TABLES",
    "THESIS",
    "Metrics",
    "MetricsKind",
    "Progress",
    "Table",
    "Task",
    "TaskResult",
    "build_tasks",
    "comparison_table",
    "convergence",
    "discussion",
    "fig615_table",
    "fmt_value",
    "mrac_epsilon",
    "override",
    "period_overrides",
    "period_table",
    "physics_check_table",
    "reference_pose",
    "rewrite_comparison",
    "run_comparison",
    "run_report",
    "run_task",
    "run_tasks",
    "scenario_dir",
    "task_key",
    "tracking_indices",
    "write_report",
]
