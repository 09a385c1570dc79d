"""The Monte-Carlo comparison's runs: which task runs each case, plant, variant and seed.

:class:`StudyOptions` is what ``veloce report --plant ... --seeds N`` asks for; :class:`StudyPlan`
resolves it (the conditions, which of them draw from the seed, the seeds of each) and
:func:`build_tasks` turns it into :class:`~veloce_mj.report.runner.Task` objects:

* every case of :data:`~veloce_mj.report.conditions.CASES` on every ``--plant`` column and on
  every gap-attribution condition (the ideal plant, each effect of
  :data:`~veloce_mj.report.conditions.EFFECTS` alone, the hardware preset), at the
  condition's control period, for each of its seeds: seeds 0..N-1 on a ``--plant`` column
  that draws from the seed, 0..min(N, :data:`AUX_SEEDS`)-1 on the other conditions that do,
  seed 0 alone where a condition draws nothing (every seed would give the same numbers);
* on each plant column with studies: the sensitivity variants
  (:data:`~veloce_mj.report.conditions.VARIANTS`) of the cases they change, for seeds
  0..min(N, :data:`AUX_SEEDS`)-1; once (seed 0): the control-period study
  (:data:`~veloce_mj.report.study.PERIODS`),
  the physics-step check, the L1-FF nominal case at a halved physics step, Fig 5.3 and Fig
  6.15 (each beta also with each window's twin, :data:`FIG615_RUNS`: the disturbance
  response is the difference; these runs end with the last window);
* with ``robustness`` (``veloce report --robustness``), on each column on the hardware preset
  (:func:`~veloce_mj.report.conditions.robust_column`): the robustness variants
  (:data:`~veloce_mj.report.conditions.ROBUSTNESS`) of every case, for seeds
  0..min(N, :data:`AUX_SEEDS`)-1;
* with ``numerical_error`` (``--numerical-error``; on with ``robustness``), on every column:
  every case at half the physics step (:data:`~veloce_mj.report.conditions.HALF_STEP`), for
  the same seeds, to estimate each cell's numerical error.

Run keys are ``<condition>|<variant>|s<seed>|<key>`` with ``<key>`` the single-plant report's
key (:func:`~veloce_mj.report.study.task_key`, ``check_key``, ``fig53_key``, ``fig615_key``),
so that the single-plant tables read a condition's seed-0 runs unchanged (:func:`view`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from veloce_mj.errors import ParameterError

from .conditions import (
    BASE,
    CASES,
    EFFECTS,
    HALF_STEP,
    PARTS,
    PLANTS,
    ROBUSTNESS,
    VARIANTS,
    Condition,
    TableCase,
    Variant,
    draws_from_seed,
    robust_column,
)
from .runner import Task, TaskResult
from .statistics import MARGIN
from .study import (
    CHECK_CASES,
    CHECK_PERIOD,
    CHECK_STEPS,
    FIG53_TARGETS_MM,
    FIG615_BETAS,
    FIG615_WINDOWS,
    PERIODS,
    check_case,
    check_key,
    fig53_key,
    fig615_key,
    period_overrides,
    run_length,
    scenario_dir,
    task_key,
)

#: Physics steps of the headline's L1-FF nominal figure (at the comparison period), s.
L1_STEPS = (1e-4, 5e-5)
#: Seeds at most of the attribution's conditions other than the ``--plant`` columns, and of
#: the sensitivity variants (their ratios pair over these seeds): the budget of 10 seeds on
#: two cores goes to the plants' own tables.
AUX_SEEDS = 5
SEP = "|"


def run_key(condition: str, variant: str, seed: int, key: str) -> str:
    """Key of one run, e.g. ``hardware|base|s3|mrac_pd_io@0.1ms``."""
    return SEP.join((condition, variant, f"s{seed}", key))


def split_key(key: str) -> tuple[str, str, int, str]:
    """(condition, variant, seed, single-plant key) of a :func:`run_key`."""
    cond, variant, seed, rest = key.split(SEP, 3)
    return cond, variant, int(seed[1:]), rest


def l1_step_key(timestep: float) -> str:
    """Key of the headline's L1-FF nominal run at physics step ``timestep``."""
    return f"l1step:{timestep:g}"


def fig615_ref_key(beta: float) -> str:
    """Key of the Fig 6.15 run of ``beta`` without payload (the twin of the first change)."""
    return f"fig615ref:{beta:g}"


def fig615_hold_key(beta: float) -> str:
    """Key of the Fig 6.15 run of ``beta`` whose payload stays on (the second change's twin)."""
    return f"fig615hold:{beta:g}"


#: The Fig 6.15 runs of each beta: the payload schedule, and one twin per window, identical
#: up to that window's change (:mod:`~veloce_mj.report.fig615`): (key, overrides).
FIG615_RUNS: tuple[tuple[Callable[[float], str], dict[str, Any]], ...] = (
    (fig615_key, {}),
    (fig615_ref_key, {"plant.payload.mass": 0.0}),
    (fig615_hold_key, {"plant.payload.toggle_period": 0.0}),
)


@dataclass(frozen=True)
class StudyOptions:
    """What the Monte-Carlo report is asked for.

    Attributes
    ----------
    plants : tuple of str
        The ``--plant`` columns (names of :data:`~veloce_mj.report.conditions.PLANTS`).
    seeds : int
        Seeds per case (0..N-1) where a condition draws from the seed.
    quick, duration
        Shortened runs, as for the single-plant report.
    case_plots : bool
        The plots of every case (seed 0, each plant column).
    parts : tuple of str
        Which of :data:`PARTS` run (all by default).
    cases : tuple of str or None
        Only these case names (``mrac_pd_io``, ``mrac_pd_io+pd_ff``, ...); None: all.
    margin : float
        Margin of the verdicts (:func:`~veloce_mj.report.statistics.verdict`).
    robustness : bool
        The robustness variants on the hardware column (and the numerical error).
    numerical_error : bool
        Every case of every column also at half the physics step (each cell's numerical
        error); implied by ``robustness``.
    """

    plants: tuple[str, ...] = ("ideal",)
    seeds: int = 1
    quick: bool = False
    duration: float | None = None
    case_plots: bool = True
    parts: tuple[str, ...] = PARTS
    cases: tuple[str, ...] | None = None
    margin: float = MARGIN
    robustness: bool = False
    numerical_error: bool = False

    def __post_init__(self) -> None:
        if not (math.isfinite(self.margin) and 0 <= self.margin < 1):
            raise ParameterError(f"--margin must be in [0, 1), got {self.margin:g}")
        if self.robustness and not any(robust_column(PLANTS[p]) for p in self.plants):
            raise ParameterError("--robustness needs the hardware plant in --plant")

    @property
    def half_step(self) -> bool:
        """Whether the cases also run at half the physics step."""
        return self.numerical_error or self.robustness


@dataclass
class StudyPlan:
    """The resolved study: conditions, their seeds, and the cases.

    Attributes
    ----------
    options : StudyOptions
        What was asked.
    seeded : dict
        Condition name -> whether it draws from the seed (:func:`draws_from_seed`).
    """

    options: StudyOptions
    seeded: dict[str, bool] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for cond in self.conditions():
            if cond.name not in self.seeded:
                self.seeded[cond.name] = draws_from_seed(cond)

    @property
    def columns(self) -> tuple[Condition, ...]:
        """The ``--plant`` columns, in the given order."""
        return tuple(PLANTS[p] for p in self.options.plants)

    @property
    def studied(self) -> tuple[Condition, ...]:
        """The columns that also get the studies and the sensitivity variants."""
        return tuple(c for c in self.columns if c.studies)

    def has(self, part: str) -> bool:
        """Whether ``part`` (one of :data:`PARTS`) runs."""
        return part in self.options.parts

    @property
    def attribution(self) -> tuple[Condition, ...]:
        """The gap attribution's conditions: ideal, each effect alone, the hardware preset
        (empty without the ``attribution`` part)."""
        if not self.has("attribution"):
            return ()
        return (PLANTS["ideal"], *EFFECTS, PLANTS["hardware"])

    def conditions(self) -> tuple[Condition, ...]:
        """Every condition run (columns first, then the attribution's), each once."""
        out: dict[str, Condition] = {}
        for c in (*self.columns, *self.attribution):
            out.setdefault(c.name, c)
        return tuple(out.values())

    @property
    def variants(self) -> tuple[Variant, ...]:
        """The sensitivity variants run on the studied columns (``BASE`` first)."""
        return VARIANTS if self.has("sensitivity") else (BASE,)

    def robust(self, condition: Condition) -> bool:
        """Whether the robustness variants run on ``condition``."""
        return self.options.robustness and condition in self.columns and robust_column(condition)

    def variants_of(self, condition: Condition) -> tuple[Variant, ...]:
        """Every variant run on ``condition`` (``BASE`` first): the sensitivity variants on
        a studied column, the robustness variants on a robust one, the half step on every
        column with the numerical error."""
        out: list[Variant] = [BASE]
        if condition in self.studied:
            out += self.variants[1:]
        if self.robust(condition):
            out += ROBUSTNESS
        elif self.options.half_step and condition in self.columns:
            out.append(HALF_STEP)
        return tuple(out)

    @property
    def cases(self) -> tuple[TableCase, ...]:
        """The cases run (all of :data:`~veloce_mj.report.conditions.CASES` by default)."""
        if self.options.cases is None:
            return CASES
        return tuple(c for c in CASES if c.name in self.options.cases)

    def seeds(self, condition: str, variant: Variant = BASE) -> tuple[int, ...]:
        """The seeds of ``condition`` in ``variant``: (0,) where it draws nothing from the
        seed; 0..N-1 for a ``--plant`` column's own runs; 0..min(N, AUX_SEEDS)-1 for the
        attribution's other conditions and the sensitivity variants."""
        if not self.seeded[condition] or variant.first_seed_only:
            return (0,)
        own = variant is BASE and condition in self.options.plants
        n = self.options.seeds if own else min(self.options.seeds, AUX_SEEDS)
        return tuple(range(n))

    def period(self, condition: Condition, variant: Variant = BASE) -> float:
        """Control period of the condition's runs in ``variant``, s."""
        return variant.period if variant.period is not None else condition.period

    def timestep(self, condition: Condition, variant: Variant = BASE) -> float:
        """Physics step of the condition's runs in ``variant``, s."""
        if variant.period is not None:
            return variant.period
        return condition.timestep * (variant.timestep_scale or 1.0)

    def case_key(self, condition: Condition, variant: Variant, case: TableCase, seed: int) -> str:
        """Key of ``case`` on ``condition`` in ``variant`` (the base run where the variant
        does not change the case)."""
        v = variant if variant.changes(case) else BASE
        legacy = task_key(case.stem, self.period(condition, v), case.extra)
        return run_key(condition.name, v.name, seed, legacy)


def _length_s(case: TableCase) -> float:
    """A guess of the run length, s (only to start the long runs first)."""
    if "payload" in case.stem:
        return 12.0
    return 4.2 if case.stem.startswith("l1_ff") else 10.5


class _Builder:
    """Collects the tasks of a plan (one per key), longest first."""

    def __init__(self, plan: StudyPlan, out_dir: Path) -> None:
        self.plan, self.out_dir, self.sdir = plan, out_dir, scenario_dir()
        opts = plan.options
        length = run_length(opts.quick, opts.duration)
        self.dur: dict[str, Any] = {} if length is None else {"duration": length}
        self.fig53_dur: dict[str, Any] = (
            {} if opts.duration is None else {"duration": opts.duration}
        )
        self.tasks: dict[str, tuple[float, Task]] = {}

    def add(self, cost: float, task: Task) -> None:
        self.tasks.setdefault(task.key, (cost, task))

    def overrides(
        self,
        cond: Condition,
        seed: int,
        period: float,
        timestep: float,
        dur: dict[str, Any] | None = None,
        **more: Any,
    ) -> dict[str, Any]:
        """The condition's overrides, the steps, the seed, the run length and ``more``."""
        return {
            **cond.overrides,
            **period_overrides(period, timestep),
            "seed": seed,
            **(self.dur if dur is None else dur),
            **more,
        }

    def case(
        self,
        cond: Condition,
        variant: Variant,
        case: TableCase,
        seed: int,
        period: float,
        timestep: float,
        key: str,
        plots: str | None = None,
    ) -> None:
        over = self.overrides(cond, seed, period, timestep)
        if variant.applies(case):
            over.update(variant.overrides)
        cost = _length_s(case) / min(timestep, period) * (100.0 if cond.name == "reduced" else 1)
        label = f"{case.name} on {cond.name}" + ("" if variant is BASE else f" ({variant.name})")
        task = Task(
            key,
            str(self.sdir / case.fname),
            over,
            controller=case.controller,
            vs_qm=case.mrac,
            plots=plots,
            label=label,
        )
        self.add(cost, task)

    def seeded_cases(self) -> None:
        plan, column_names = self.plan, {c.name for c in self.plan.columns}
        for cond in plan.conditions():
            for variant in plan.variants_of(cond):
                for case in plan.cases:
                    if not variant.changes(case):
                        continue
                    period, step = plan.period(cond, variant), plan.timestep(cond, variant)
                    for seed in plan.seeds(cond.name, variant):
                        plotted = (
                            self.plan.options.case_plots
                            and cond.name in column_names
                            and variant is BASE
                            and seed == 0
                            and not case.baseline
                        )
                        folder = self.out_dir / "plots" / cond.name / case.stem
                        key = plan.case_key(cond, variant, case, seed)
                        plots = str(folder) if plotted else None
                        self.case(cond, variant, case, seed, period, step, key, plots)

    def period_study(self, cond: Condition) -> None:
        from .study import PHYSICS_STEP

        for case in self.plan.cases:
            for p in PERIODS:
                key = run_key(cond.name, BASE.name, 0, task_key(case.stem, p, case.extra))
                self.case(cond, BASE, case, 0, p, PHYSICS_STEP, key)

    def physics_check(self, cond: Condition) -> None:
        for fname, ctrl in CHECK_CASES:
            case = TableCase(fname, baseline=ctrl is not None)
            for ts in CHECK_STEPS:
                key = run_key(cond.name, BASE.name, 0, check_key(check_case(fname, ctrl), ts))
                self.case(cond, BASE, case, 0, CHECK_PERIOD, ts, key)
        l1 = TableCase("l1_ff_io.toml")
        for ts in L1_STEPS:
            key = run_key(cond.name, BASE.name, 0, l1_step_key(ts))
            self.case(cond, BASE, l1, 0, cond.period, ts, key)

    def figures(self, cond: Condition) -> None:
        for xf in FIG53_TARGETS_MM:  # single moves from the centre (MRAC-PD IO)
            pts = [[0.0, 0.0, -0.65, 0.0]] + [[xf * 1e-3, 0.0, -0.65, 0.0]] * 3
            over = self.overrides(cond, 0, cond.period, cond.timestep, self.fig53_dur)
            over["trajectory.points"] = pts
            key = run_key(cond.name, BASE.name, 0, fig53_key(xf))
            task = Task(
                key,
                str(self.sdir / "single_move_mrac.toml"),
                over,
                keep=("t", "x", "x_d"),
                label=f"x_f = {xf:g} mm on {cond.name}",
            )
            self.add(1.5 / cond.timestep, task)
        fname = "l1_ff_fo_adaptation_payload.toml"
        end = {"duration": min(FIG615_WINDOWS[-1][1], self.dur.get("duration", math.inf))}
        for beta in FIG615_BETAS:
            for key_of, twin in FIG615_RUNS:
                more: dict[str, Any] = {"controller.params.adaptation_order": beta, **twin}
                over = self.overrides(cond, 0, cond.period, cond.timestep, end, **more)
                task = Task(
                    run_key(cond.name, BASE.name, 0, key_of(beta)),
                    str(self.sdir / fname),
                    over,
                    keep=("t", "x_err", "payload"),
                    label=f"{key_of(beta)} on {cond.name}",
                )
                self.add(end["duration"] / cond.timestep, task)

    def build(self) -> list[Task]:
        self.seeded_cases()
        for cond in self.plan.studied:
            if self.plan.has("periods"):
                self.period_study(cond)
            if self.plan.has("physics"):
                self.physics_check(cond)
            if self.plan.has("figures"):
                self.figures(cond)
        ordered = sorted(self.tasks.values(), key=lambda ct: -ct[0])
        return [t for _, t in ordered]


def build_tasks(plan: StudyPlan, out_dir: Path) -> list[Task]:
    """Every run of the plan, each once, the longest first (for the pool's balance).

    Parameters
    ----------
    plan : StudyPlan
        The resolved study.
    out_dir : Path
        The report's folder (case plots go to ``out_dir/plots/<plant>/<scenario>``).

    Returns
    -------
    list of Task
    """
    return _Builder(plan, out_dir).build()


def view(results: Mapping[str, TaskResult], condition: str) -> dict[str, TaskResult]:
    """A condition's seed-0 base runs under their single-plant keys (for the tables of
    :mod:`~veloce_mj.report.tables`, which read one plant)."""
    out: dict[str, TaskResult] = {}
    for key, res in results.items():
        cond, variant, seed, rest = split_key(key)
        if cond == condition and variant == BASE.name and seed == 0:
            out[rest] = res
    return out


__all__ = [
    "L1_STEPS",
    "PARTS",
    "StudyPlan",
    "StudyOptions",
    "build_tasks",
    "FIG615_RUNS",
    "fig615_hold_key",
    "fig615_ref_key",
    "l1_step_key",
    "run_key",
    "split_key",
    "view",
]
