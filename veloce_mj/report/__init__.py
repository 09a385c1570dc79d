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

Modules, one concern each (this package re-exports the entry points its callers use:
:func:`~.generate.run_report`, :func:`~.generate.run_comparison`, :class:`~.runner.Task`,
:class:`~.runner.TaskResult`, :func:`~.runner.run_task`, :func:`~.runner.run_tasks`,
:func:`~.study.period_overrides`, :func:`~.study.scenario_dir`):

* :mod:`.thesis`: the thesis' printed values and which scenario regenerates each row;
* :mod:`.study`: control periods, physics steps, figure sweeps, and the list of runs;
* :mod:`.runner`: one simulation per task, in worker processes;
* :mod:`.figures`: per-case plots and Figs 5.3, 6.15;
* :mod:`.tables`: the Markdown tables (:func:`veloce_mj.outputs.markdown.table`);
* :mod:`.document`: ``report.md`` and ``results.json``;
* :mod:`.generate`: :func:`run_report` and :func:`run_comparison`, end to end;

and the Monte-Carlo comparison (``veloce report --plant ... --seeds N``):

* :mod:`.conditions`: the plants, the effects alone, the sensitivity and robustness
  variants, the cases;
* :mod:`.montecarlo`: its runs (every case, plant, variant and seed);
* :mod:`.backends`: in this process, a process pool or Ray (as ``veloce sweep``);
* :mod:`.statistics`: spread over seeds, intervals of ratios, verdicts with a margin;
* :mod:`.claims`: the thesis' three conclusions as ratios;
* :mod:`.fig615`: Fig 6.15's claim tested;
* :mod:`.findings`: cells (with their numerical error), ratios, robustness, attribution,
  headline as data;
* :mod:`.montecarlo_document`: its ``report.md`` and ``report.json``.

Layering: a consumer of scenarios, simulation, metrics and plots; nothing below imports it.
Progress goes through a callback (the CLI prints it).
"""

from __future__ import annotations

from .generate import run_comparison, run_report
from .runner import Task, TaskResult, run_task, run_tasks
from .study import period_overrides, scenario_dir

__all__ = [
    "Task",
    "TaskResult",
    "period_overrides",
    "run_comparison",
    "run_report",
    "run_task",
    "run_tasks",
    "scenario_dir",
]
