"""What the Monte-Carlo comparison found, as plain data: cells, ratios, verdicts, attribution.

:func:`collect` reads the runs of a :class:`~veloce_mj.report.montecarlo.StudyPlan` and returns
:class:`Findings`, everything ``report.md`` shows and ``report.json`` holds:

* :class:`Cell`: one index of one case on one plant over its seeds (every seed's value kept,
  the spread from :func:`~veloce_mj.report.statistics.describe`), next to the thesis' value,
  with its numerical error where the case also ran at half the physics step
  (``numerical_error_pct``, :func:`numerical_error_pct`);
* :class:`RatioResult`: one ratio of a claim (:data:`~veloce_mj.report.claims.RATIOS`) on one
  condition and variant, its interval, the margin and the verdict
  (:func:`~veloce_mj.report.statistics.verdict`);
* :class:`RobustnessRow`: one ratio's verdict on a robust column under each robustness
  variant, and the assumptions whose range flips it (``robust`` or ``depends on X``); the
  same for the sensitivity variants (``sensitivity``: X a variant's name);
* :class:`AttributionRow`: RMSE_c of PD-FF, MRAC-PD (vs q_m) and L1-FF on each condition of
  the gap attribution;
* the headline figures (MRAC-PD against q_m and q_d; L1-FF nominal at two physics steps) and
  the Fig 6.15 test (:mod:`~veloce_mj.report.fig615`) per studied plant.

Only completed runs enter the statistics; a diverged or failed seed is listed with its
status in the cell (``failed``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

from . import fig615 as f615
from .claims import RATIO_INDEX, RATIOS, RatioSpec
from .conditions import ASSUMPTIONS, BASE, HALF_STEP, ROBUSTNESS, Condition, TableCase, Variant
from .montecarlo import L1_STEPS, StudyPlan, fig615_hold_key, fig615_ref_key, l1_step_key, run_key
from .runner import MetricsKind, TaskResult
from .statistics import Ratio, Stats, describe, ratio_interval, verdict, verdict_kind
from .study import FIG615_BETAS, FIG615_WINDOWS, fig615_key
from .thesis import METRIC_KEYS, TABLES

#: Every table cell's indices: the thesis' seven and the peak torque.
CELL_INDICES = (*METRIC_KEYS, "max_torque")
_WHICH: dict[str, MetricsKind] = {"q_d": "metrics", "q_m": "metrics_qm"}


@dataclass(frozen=True)
class Sample:
    """One index of one case over its seeds: completed values, and the seeds that failed."""

    seeds: list[int]
    values: list[float]
    failed: list[tuple[int, str]]

    @property
    def stats(self) -> Stats | None:
        return describe(self.values)

    def by_seed(self) -> dict[int, float]:
        return dict(zip(self.seeds, self.values, strict=True))


class Runs:
    """The results of a plan, read by condition, variant, case and seed."""

    def __init__(self, plan: StudyPlan, results: Mapping[str, TaskResult]) -> None:
        self.plan, self.results = plan, results

    def result(self, cond: Condition, variant: Variant, case: TableCase, seed: int) -> TaskResult:
        return self.results.get(self.plan.case_key(cond, variant, case, seed)) or TaskResult()

    def seeds(self, cond: Condition, variant: Variant, case: TableCase) -> tuple[int, ...]:
        v = variant if variant.changes(case) else BASE
        return self.plan.seeds(cond.name, v)

    def sample(
        self,
        cond: Condition,
        variant: Variant,
        case: TableCase,
        which: MetricsKind,
        index: str,
        only: tuple[int, ...] | None = None,
    ) -> Sample:
        seeds, values, failed = [], [], []
        for seed in self.seeds(cond, variant, case):
            if only is not None and seed not in only:
                continue
            res = self.result(cond, variant, case, seed)
            m = res.get(which)
            if res.get("status") == "completed" and m is not None:
                seeds.append(seed)
                values.append(float(m[index]))
            else:
                failed.append((seed, str(res.get("status", "missing"))))
        return Sample(seeds, values, failed)


@dataclass(frozen=True)
class Cell:
    """One index of one thesis-table case on one plant (``reference`` q_d or q_m)."""

    plant: str
    table: str
    label: str
    case: str
    reference: str
    index: str
    thesis: float | None
    seeds: list[int]
    values: list[float]
    failed: list[tuple[int, str]]
    stats: Stats | None
    numerical_error_pct: float | None = None


#: A cell's numerical error above which ``report.md`` marks it, %.
NUMERICAL_ERROR_MARK_PCT = 2.0


def numerical_error_pct(at_h: Sample, at_half: Sample) -> float | None:
    """``100 |m(h) - m(h/2)| / |m(h/2)|``: m the mean over the seeds completed at both
    steps (None when there is none, or ``m(h/2)`` is 0)."""
    a, b = at_h.by_seed(), at_half.by_seed()
    common = sorted(set(a) & set(b))
    if not common:
        return None
    m_h = sum(a[s] for s in common) / len(common)
    m_half = sum(b[s] for s in common) / len(common)
    if m_half == 0 or not math.isfinite(m_half):
        return None
    return 100.0 * abs(m_h - m_half) / abs(m_half)


def _cells(runs: Runs, plant: Condition) -> list[Cell]:
    out: list[Cell] = []
    for table in TABLES:
        rows = [(label, TableCase(f)) for label, f in table.rows]
        rows.append(("PD-FF baseline", TableCase(table.rows[0][1], baseline=True)))
        for label, case in rows:
            if case not in runs.plan.cases:
                continue
            refs = ("q_d", "q_m") if case.mrac else ("q_d",)
            thesis = table.thesis_row(label) if not case.baseline else {}
            for ref in refs:
                for index in CELL_INDICES:
                    s = runs.sample(plant, BASE, case, _WHICH[ref], index)
                    err = None
                    if HALF_STEP in runs.plan.variants_of(plant):
                        half = runs.sample(plant, HALF_STEP, case, _WHICH[ref], index)
                        err = numerical_error_pct(s, half)
                    out.append(
                        Cell(
                            plant.name,
                            table.number,
                            label,
                            case.name,
                            ref,
                            index,
                            thesis.get(index),
                            s.seeds,
                            s.values,
                            s.failed,
                            s.stats,
                            err,
                        )
                    )
    return out


@dataclass(frozen=True)
class RatioResult:
    """One ratio of a claim on one condition and variant, with its interval and verdict."""

    claim: str
    name: str
    condition: str
    variant: str
    thesis: float | None
    seeds: list[int]
    num: list[float]
    den: list[float]
    ratio: Ratio | None
    verdict: str
    margin: float


def ratio_result(
    runs: Runs,
    spec: RatioSpec,
    cond: Condition,
    variant: Variant,
    only: tuple[int, ...] | None = None,
) -> RatioResult:
    """The ratio ``spec`` on ``cond`` in ``variant``, paired over the seeds both completed
    (of ``only``, when given)."""
    a = runs.sample(cond, variant, spec.num, spec.num_which, RATIO_INDEX, only).by_seed()
    b = runs.sample(cond, variant, spec.den, spec.den_which, RATIO_INDEX, only).by_seed()
    seeds = sorted(set(a) & set(b))
    num, den = [a[s] for s in seeds], [b[s] for s in seeds]
    r = ratio_interval(num, den)
    seeded = runs.plan.seeded[cond.name]
    margin = runs.plan.options.margin
    return RatioResult(
        spec.claim,
        spec.name,
        cond.name,
        variant.name,
        spec.thesis,
        seeds,
        num,
        den,
        r,
        verdict(r, seeded, margin=margin, n=len(seeds)),
        margin,
    )


def _available(runs: Runs, spec: RatioSpec) -> bool:
    return spec.num in runs.plan.cases and spec.den in runs.plan.cases


def _ratios(runs: Runs) -> list[RatioResult]:
    plan, out = runs.plan, []
    specs = [s for s in RATIOS if _available(runs, s)]
    for cond in plan.columns:
        for variant in plan.variants_of(cond):
            out += [ratio_result(runs, s, cond, variant) for s in specs]
    done = {c.name for c in plan.columns}
    for cond in plan.attribution:
        if cond.name not in done:
            out += [ratio_result(runs, s, cond, BASE) for s in specs]
    return out


ROBUST = "robust"


@dataclass(frozen=True)
class RobustnessRow:
    """One ratio's verdict on a robust column as each assumption moves over its range.

    Attributes
    ----------
    claim, name, condition : str
        The ratio and the column.
    base : RatioResult
        The ratio as shipped, on the variants' seeds (so that a verdict is compared with
        one reached on the same seeds).
    variants : dict
        Variant name -> its ratio (:data:`~veloce_mj.report.conditions.ROBUSTNESS`).
    depends_on : list of str
        The assumptions (:data:`~veloce_mj.report.conditions.ASSUMPTIONS`) of which some
        variant's verdict differs from the base verdict (seed counts aside; a variant with
        no run at all is left out, a variant whose runs failed counts).
    robust : str
        ``"robust"`` when none does, else ``"depends on X, Y"``.
    """

    claim: str
    name: str
    condition: str
    base: RatioResult
    variants: dict[str, RatioResult]
    depends_on: list[str]
    robust: str


def _ran(runs: Runs, cond: Condition, variant: Variant, spec: RatioSpec) -> bool:
    """Whether any run of the ratio's cases in ``variant`` is in the results (a report
    read back from before a variant existed has none: no verdict to compare)."""
    return any(
        runs.plan.case_key(cond, variant, case, seed) in runs.results
        for case in (spec.num, spec.den)
        for seed in runs.seeds(cond, variant, case)
    )


def _rows(
    runs: Runs, cond: Condition, variants: tuple[Variant, ...], groups: tuple[str, ...]
) -> list[RobustnessRow]:
    """Each ratio's verdict on ``cond`` in each of ``variants`` against the base verdict on
    the variants' seeds; a variant's group is its assumption, else its name."""
    plan, out = runs.plan, []
    specs = [s for s in RATIOS if _available(runs, s)]
    seeds = plan.seeds(cond.name, variants[0])
    for spec in specs:
        base = ratio_result(runs, spec, cond, BASE, seeds)
        moved = {v.name: ratio_result(runs, spec, cond, v) for v in variants}
        flips = {
            v.assumption or v.name
            for v in variants
            if _ran(runs, cond, v, spec)
            and verdict_kind(moved[v.name].verdict) != verdict_kind(base.verdict)
        }
        depends = [a for a in groups if a in flips]
        text = f"depends on {', '.join(depends)}" if depends else ROBUST
        out.append(RobustnessRow(spec.claim, spec.name, cond.name, base, moved, depends, text))
    return out


def _robustness(runs: Runs) -> list[RobustnessRow]:
    """The robustness table's rows on every robust column."""
    out: list[RobustnessRow] = []
    for cond in runs.plan.columns:
        if runs.plan.robust(cond):
            out += _rows(runs, cond, ROBUSTNESS, ASSUMPTIONS)
    return out


def _sensitivity(runs: Runs) -> list[RobustnessRow]:
    """The same for the sensitivity variants on every studied column (the variants of
    seed 0 alone, a single draw, left out)."""
    out: list[RobustnessRow] = []
    variants = tuple(v for v in runs.plan.variants[1:] if not v.first_seed_only)
    if not variants:
        return out
    for cond in runs.plan.studied:
        out += _rows(runs, cond, variants, tuple(v.name for v in variants))
    return out


#: The tornado's controllers: (label, case, reference).
ATTRIBUTION_CASES: tuple[tuple[str, TableCase, MetricsKind], ...] = (
    ("PD-FF", TableCase("mrac_pd_io.toml", baseline=True), "metrics"),
    ("MRAC-PD IO (vs q_m)", TableCase("mrac_pd_io.toml"), "metrics_qm"),
    ("L1-FF IO", TableCase("l1_ff_io.toml"), "metrics"),
)


@dataclass(frozen=True)
class AttributionRow:
    """RMSE_c (mm) of the tornado's controllers on one condition."""

    condition: str
    label: str
    seed_dependent: bool
    samples: dict[str, Sample]


def _attribution(runs: Runs) -> list[AttributionRow]:
    out = []
    for cond in runs.plan.attribution:
        samples = {
            label: runs.sample(cond, BASE, case, which, RATIO_INDEX)
            for label, case, which in ATTRIBUTION_CASES
            if case in runs.plan.cases
        }
        out.append(AttributionRow(cond.name, cond.label, runs.plan.seeded[cond.name], samples))
    return out


@dataclass(frozen=True)
class Headline:
    """The headline's figures on one plant (seed-0 values; None where not run)."""

    plant: str
    mrac_qm: Stats | None
    mrac_qd: Stats | None
    l1_nominal: Stats | None
    l1_steps: dict[float, float | None] = field(default_factory=dict)


def _rmse_of(res: TaskResult | None) -> float | None:
    if not res or res.get("status") != "completed" or "metrics" not in res:
        return None
    return float(res["metrics"][RATIO_INDEX])


def _headline(runs: Runs, plant: Condition) -> Headline:
    mrac, l1 = TableCase("mrac_pd_io.toml"), TableCase("l1_ff_io.toml")
    have = runs.plan.cases
    steps: dict[float, float | None] = {}
    if plant.studies and runs.plan.has("physics"):
        for ts in L1_STEPS:
            key = run_key(plant.name, BASE.name, 0, l1_step_key(ts))
            steps[ts] = _rmse_of(runs.results.get(key))
    return Headline(
        plant.name,
        runs.sample(plant, BASE, mrac, "metrics_qm", RATIO_INDEX).stats if mrac in have else None,
        runs.sample(plant, BASE, mrac, "metrics", RATIO_INDEX).stats if mrac in have else None,
        runs.sample(plant, BASE, l1, "metrics", RATIO_INDEX).stats if l1 in have else None,
        steps,
    )


def _fig615(runs: Runs, plant: Condition) -> f615.Fig615:
    arrays: dict[float, f615.Arrays | None] = {}
    for beta in FIG615_BETAS:
        got = [
            runs.results.get(run_key(plant.name, BASE.name, 0, key_of(beta)), TaskResult())
            for key_of in (fig615_key, fig615_ref_key, fig615_hold_key)
        ]
        ok = all(r.get("status") == "completed" and "arrays" in r for r in got)
        a = [r["arrays"] for r in got] if ok else []
        arrays[beta] = (a[0]["t"], a[0]["x_err"], [a[1]["x_err"], a[2]["x_err"]]) if ok else None
    return f615.analyse(arrays, FIG615_WINDOWS)


@dataclass
class Findings:
    """Everything the Monte-Carlo report shows (see the module docstring)."""

    cells: list[Cell]
    ratios: list[RatioResult]
    attribution: list[AttributionRow]
    headlines: list[Headline]
    fig615: dict[str, f615.Fig615]
    robustness: list[RobustnessRow] = field(default_factory=list)
    sensitivity: list[RobustnessRow] = field(default_factory=list)

    def ratio(self, name: str, condition: str, variant: str = BASE.name) -> RatioResult | None:
        """The ratio ``name`` on ``condition`` in ``variant`` (None when not computed)."""
        for r in self.ratios:
            if (r.name, r.condition, r.variant) == (name, condition, variant):
                return r
        return None

    def cell(self, plant: str, case: str, reference: str, index: str) -> Cell | None:
        """The cell of ``case`` on ``plant`` (None when not run)."""
        for c in self.cells:
            if (c.plant, c.case, c.reference, c.index) == (plant, case, reference, index):
                return c
        return None


def collect(plan: StudyPlan, results: Mapping[str, TaskResult]) -> Findings:
    """The findings of a plan's runs (see :class:`Findings`)."""
    runs = Runs(plan, results)
    has_figs = plan.has("figures")
    return Findings(
        cells=[c for p in plan.columns for c in _cells(runs, p)],
        ratios=_ratios(runs),
        attribution=_attribution(runs),
        headlines=[_headline(runs, p) for p in plan.columns],
        fig615={p.name: _fig615(runs, p) for p in plan.studied if has_figs},
        robustness=_robustness(runs),
        sensitivity=_sensitivity(runs),
    )


def _clean(value: Any) -> Any:
    """JSON-safe: non-finite floats as None, tuples as lists, float keys as strings."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def to_json(findings: Findings) -> dict[str, Any]:
    """The findings as a JSON-able mapping (``report.json``'s ``cells``, ``ratios``, ...)."""
    out: dict[str, Any] = _clean(asdict(findings))
    return out
