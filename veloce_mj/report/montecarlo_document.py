"""The Monte-Carlo comparison's ``report.md`` and ``report.json`` (``veloce report --plant``).

:func:`write_comparison` writes, from a plan's runs and their
:class:`~veloce_mj.report.findings.Findings`:

* the headline (MRAC-PD against q_m and q_d, the L1-FF nominal figure at two physics steps,
  the verdicts, Fig 6.15), the plants and their seeds, the free choices;
* Tables 5.3, 5.4, 6.2, 6.3 with one column per plant and the thesis' value beside them,
  every cell mean +- std (min-max) over the seeds;
* the three conclusions as ratios with 95 % intervals and verdicts with a margin per plant
  (:mod:`~veloce_mj.report.statistics`);
* the gap attribution (each effect alone on the ideal plant; tornado chart) and the
  conclusions under each effect; the sensitivity to MRAC's epsilon and the Charef band;
* with ``--robustness``: the robustness table (each ratio's verdict as each assumption of the
  hardware preset moves over its range; ``robust`` or ``depends on X``); with
  ``--numerical-error`` (or ``--robustness``): each cell's numerical error
  (``numerical_error_pct``, the case at half the physics step), cells above
  :data:`~veloce_mj.report.findings.NUMERICAL_ERROR_MARK_PCT` marked;
* once per studied plant (seed 0): the control-period tables, the physics-step check,
  Figs 5.3 and 6.15 (:mod:`~veloce_mj.report.tables` on the plant's seed-0 runs).

``report.json`` holds the options (the margin among them), the interval method, the plants,
every cell with every seed's value (and its ``numerical_error_pct``), every ratio (with its
``margin`` and ``verdict``), the robustness rows, the attribution, the Fig 6.15 test and
every run's result (without arrays).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, cast

import numpy as np

from veloce_mj.engine.scenario import HARDWARE_PRESET
from veloce_mj.outputs import markdown

from . import fig615 as f615
from . import figures
from .claims import CLAIMS
from .conditions import (
    ASSUMPTIONS,
    BASE,
    PARTS,
    PLANTS,
    ROBUSTNESS,
    Condition,
    conditions_by_name,
)
from .document import mrac_epsilon
from .findings import (
    NUMERICAL_ERROR_MARK_PCT,
    Cell,
    Findings,
    Headline,
    RatioResult,
    Sample,
    to_json,
)
from .montecarlo import (
    AUX_SEEDS,
    L1_STEPS,
    StudyOptions,
    StudyPlan,
    fig615_hold_key,
    fig615_ref_key,
    view,
)
from .runner import TaskResult
from .statistics import (
    CONFIDENCE,
    DOES_NOT_HOLD,
    HOLDS,
    MARGIN,
    METHOD,
    NO_DIFFERENCE,
    Ratio,
    Stats,
)
from .study import (
    FIG53_TARGETS_MM,
    FIG615_BETAS,
    FIG615_WINDOWS,
    RECORD_PERIOD,
    fig53_key,
    fig615_key,
    run_length,
)
from .tables import fig615_table, fmt_value, period_table, physics_check_table, result_of
from .thesis import METRIC_LABELS, TABLES

#: Units of each cell index (the thesis' columns and the peak torque).
UNITS = {
    "iae_c": "mm s",
    "iae_j": "deg s",
    "itae_c": "mm s^2",
    "itae_j": "deg s^2",
    "rmse_c": "mm",
    "rmse_j": "deg",
    "iue": "N m s",
    "max_torque": "N m",
}


def fmt_stats(stats: Stats | None, failed: Sequence[tuple[int, str]] = ()) -> str:
    """``mean +- std (min-max)`` over the seeds (the value alone for one seed), and the
    seeds that did not complete; ``-`` when none did."""
    note = f" [{len(failed)} not completed]" if failed else ""
    if stats is None:
        return "-" + note
    if stats.n == 1:
        return fmt_value(stats.mean) + note
    return (
        f"{fmt_value(stats.mean)} +- {fmt_value(stats.std)} "
        f"({fmt_value(stats.min)}-{fmt_value(stats.max)})" + note
    )


def fmt_ratio(r: Ratio | None) -> str:
    """``value [lo, hi]`` (3 decimals; the value alone for one pair); ``-`` for none."""
    if r is None:
        return "-"
    if r.n == 1 or r.lo == r.hi:
        return f"{r.value:.3f}"
    return f"{r.value:.3f} [{r.lo:.3f}, {r.hi:.3f}]"


def seeds_text(plan: StudyPlan, cond: Condition) -> str:
    """How many seeds the condition's cells hold, and why."""
    if not plan.seeded[cond.name]:
        return "1 (seed-independent)"
    seeds = plan.seeds(cond.name)
    return f"{len(seeds)} (seeds 0-{seeds[-1]})" if len(seeds) > 1 else "1 (seed 0)"


def command_line(options: StudyOptions, backend: str = "process") -> str:
    """The ``veloce report`` command that gives these options."""
    o = options
    flags = f" --plant {','.join(o.plants)}"
    flags += f" --seeds {o.seeds}" if o.seeds != 1 else ""
    flags += f" --backend {backend}" if backend != "process" else ""
    flags += " --quick" if o.quick else ""
    flags += f" --duration {o.duration:g}" if o.duration is not None else ""
    flags += "" if o.case_plots else " --no-case-plots"
    if o.cases is not None:
        flags += f" --cases {','.join(o.cases)}"
    if tuple(o.parts) != PARTS:
        flags += f" --parts {','.join(o.parts) or 'none'}"
    flags += f" --margin {o.margin:g}" if o.margin != MARGIN else ""
    flags += " --robustness" if o.robustness else ""
    flags += " --numerical-error" if o.numerical_error and not o.robustness else ""
    return f"veloce report{flags}"


# --------------------------------------------------------------------------- header


def _banner(plan: StudyPlan) -> list[str]:
    length = run_length(plan.options.quick, plan.options.duration)
    if length is None:
        return []
    return [
        f"> **SHORTENED RUNS**: every run ended at {length:g} s. The numbers are NOT "
        "comparable with the thesis; run without `--quick`/`--duration` for the real tables.",
        "",
    ]


def _verdict_counts(ratios: Sequence[RatioResult]) -> str:
    if not ratios:
        return "-"
    holds = sum(r.verdict == HOLDS for r in ratios)
    nots = sum(r.verdict == DOES_NOT_HOLD for r in ratios)
    same = sum(r.verdict == NO_DIFFERENCE for r in ratios)
    other = len(ratios) - holds - nots - same
    text = f"{holds}/{len(ratios)} hold"
    text += f", {nots} not" if nots else ""
    text += f", {same} no difference" if same else ""
    text += f", {other} undecided" if other else ""
    return text


def _ratios_of(
    f: Findings, claim: str, condition: str, variant: str = BASE.name
) -> list[RatioResult]:
    return [r for r in f.ratios if (r.claim, r.condition, r.variant) == (claim, condition, variant)]


def headline_lines(plan: StudyPlan, f: Findings) -> list[str]:
    lines = []
    for h in f.headlines:
        lines += _plant_headline(plan, f, h)
    return lines


def _mrac_line(h: Headline) -> list[str]:
    if not (h.mrac_qm and h.mrac_qd):
        return []
    thesis = TABLES[0].thesis_row("IO")["rmse_c"]
    closer = "q_m" if abs(h.mrac_qm.mean - thesis) < abs(h.mrac_qd.mean - thesis) else "q_d"
    lead = (
        "MRAC-PD matches the thesis only against the reference-model output q_m"
        if closer == "q_m"
        else "MRAC-PD is closer to the thesis against q_d than against q_m"
    )
    return [
        f"- **{h.plant}: {lead}**: RMSE_c vs q_m {fmt_stats(h.mrac_qm)} mm (thesis "
        f"{thesis:g}, Table 5.3 IO); against the desired trajectory q_d "
        f"{fmt_stats(h.mrac_qd)} mm (the reference model lags q_d by ~5 ms)."
    ]


#: Relative change of the L1-FF nominal RMSE_c between the two physics steps above which the
#: headline says the figure has not converged.
STEP_CHANGE = 0.05


def _l1_line(h: Headline) -> list[str]:
    if not h.l1_nominal:
        return []
    thesis = TABLES[2].thesis_row("IO adaptation")["rmse_c"]
    text = (
        f"- **{h.plant}: L1-FF IO nominal** RMSE_c {fmt_stats(h.l1_nominal)} mm "
        f"(thesis {thesis:g}, Table 6.2)."
    )
    values = [h.l1_steps.get(ts) for ts in L1_STEPS]
    if all(v is not None for v in values) and len(values) == 2:
        a, b = float(values[0] or 0), float(values[1] or 0)
        change = abs(a - b) / b if b else float("inf")
        steps = " and ".join(f"{ts * 1e3:g}" for ts in L1_STEPS)
        text += (
            f" **Physics-step convergence** (seed 0, control {PLANTS[h.plant].period * 1e3:g} "
            f"ms): {fmt_value(a)} mm and {fmt_value(b)} mm at physics steps {steps} ms "
            f"({100 * change:.0f} % apart): "
            + (
                "not converged, the figure sits at the integrator's accuracy floor, not at a "
                "property of the controller."
                if change > STEP_CHANGE
                else "converged in the physics step."
            )
        )
    return [text]


def _plant_headline(plan: StudyPlan, f: Findings, h: Headline) -> list[str]:
    name = h.plant
    out = [*_mrac_line(h), *_l1_line(h)]
    verdicts = "; ".join(
        f"{claim}: {_verdict_counts(_ratios_of(f, claim, name))}" for claim in CLAIMS
    )
    out.append(
        f"- **{name}: the thesis' conclusions** (ratios of RMSE_c below, margin "
        f"{plan.options.margin:g}): {verdicts}."
    )
    errs = [
        c
        for c in f.cells
        if c.plant == name and c.index == "rmse_c" and c.numerical_error_pct is not None
    ]
    if errs:
        worst = max(errs, key=lambda c: c.numerical_error_pct or 0.0)
        above = sum((c.numerical_error_pct or 0.0) > NUMERICAL_ERROR_MARK_PCT for c in errs)
        out.append(
            f"- **{name}: numerical error** of RMSE_c (the cases again at half the physics "
            f"step): {above}/{len(errs)} cells above {NUMERICAL_ERROR_MARK_PCT:g} %; the "
            f"largest {fmt_numerical_error(worst.numerical_error_pct)} % "
            f"({worst.table} {worst.label}, vs {worst.reference})"
            + (
                "; a marked cell moves with the step, or is a run as sensitive to any "
                "perturbation that small (`veloce run --convergence` tells them apart, "
                "`docs/convergence.md`): judge it over the seeds' spread."
                if above
                else "."
            )
        )
    rows = [r for r in f.robustness if r.condition == name]
    if rows:
        fragile = [r for r in rows if r.depends_on]
        out.append(
            f"- **{name}: robustness**: {len(rows) - len(fragile)}/{len(rows)} verdicts "
            "robust to the hardware preset's assumptions"
            + ("; " + "; ".join(f"{r.name} {r.robust}" for r in fragile) + "." if fragile else ".")
        )
    if name in f.fig615:
        fig = f.fig615[name]
        out.append(
            f'- **{name}: Fig 6.15** ("faster convergence for higher beta"): {fig.verdict} '
            "(Spearman rho of the disturbance's decay time against beta, payload added in a "
            f"move / removed in a dwell: {_rhos(fig)})."
        )
    return out


def _plants_section(plan: StudyPlan) -> list[str]:
    rows = [
        [
            c.name,
            c.label,
            f"{c.period * 1e3:g}",
            f"{c.timestep * 1e3:g}",
            seeds_text(plan, c),
            "yes" if c.studies else "no (cost: Pinocchio per RK4 stage)",
        ]
        for c in plan.columns
    ]
    preset = ", ".join(f"{k} = {v}" for k, v in HARDWARE_PRESET.items())
    return [
        "## Plants and seeds",
        "",
        *markdown.table(
            ["plant", "what", "control ms", "physics ms", "seeds per case", "studies"], rows
        ),
        "",
        "A seed-independent plant draws nothing from the seed (no parameter error, no "
        "noise): every seed gives the same numbers, so it runs once. "
        "Hardware preset (`veloce_mj/plant/settings.py`, sources in `scenarios/README.md`): "
        f"{preset}. "
        "Parameter error is drawn per seed (`default_rng([seed, 1])`); the same seed gives the "
        "same plant in every case, so ratios are paired by seed. Indices over the whole run on "
        f"a {RECORD_PERIOD * 1e3:g} ms grid; each cell: mean +- sample std (ddof 1) "
        "(min-max) over the seeds that completed.",
        "",
    ]


def _free_choices() -> list[str]:
    from veloce_mj.control import controller as ctl

    ctl.load_plugins()
    mrac = ctl.REGISTRY["mrac_pd"].PARAMETERS
    l1 = ctl.REGISTRY["l1_ff"].PARAMETERS
    return [
        "## Free choices (where the thesis is silent or inconsistent)",
        "",
        f"- MRAC-PD epsilon = {mrac_epsilon():g} (not given; half a decade inside the stable "
        "window found by `benchmarks/sweep_mrac_epsilon.py`, see `controllers/mrac_pd.py`).",
        f"- MRAC-PD command gain k_c = {mrac['command_gain']:g} N m/rad and reference-model "
        "gain b_m = omega_0^2 (eq 5.5 adds rad to N m; `controllers/mrac_pd.py`).",
        f"- Charef approximations: y = {mrac['y_db']:g} dB on [{mrac['omega_min']:g}, "
        f"{mrac['omega_max']:g}] rad/s (MRAC FO), [{l1['omega_min']:g}, {l1['omega_max']:g}] "
        "rad/s (L1-FF FO adaptation and FO filter): one band for every control period, not "
        "the thesis' omega_max >= 100 omega_h (see the sensitivity).",
        f"- L1-FF projection tolerance eps_theta = {l1['eps_theta']:g} (not given).",
        "- The L1-FF payload trajectory of Table 6.3 (not given): 0.5 s moves and 1 s dwells "
        "so that the 2.8 s toggles fall alternately in a move and a dwell "
        "(`scenarios/l1_ff_*_payload.toml`).",
        "- Errata, not choices: MRAC delta = 1/sqrt(2) (the stated rise time and overshoot), "
        "Tables 5.3/5.4 units (`docs/errata.md`). PD-FF baseline: Table 2.2 (Kp 600, Kd 4).",
        "",
    ]


# --------------------------------------------------------------------------- tables


def fmt_numerical_error(pct: float | None) -> str:
    """A cell's numerical error, %: ``-`` when not estimated; bold and marked above
    :data:`~veloce_mj.report.findings.NUMERICAL_ERROR_MARK_PCT`."""
    if pct is None:
        return "-"
    text = "< 0.01" if pct < 0.005 else f"{pct:.2f}" if pct < 1 else f"{pct:.1f}"
    return f"**{text}**" if pct > NUMERICAL_ERROR_MARK_PCT else text


def _numerical_error_note(plan: StudyPlan) -> list[str]:
    if not plan.options.half_step:
        return []
    return [
        "Numerical error (`h/2 err %`): each case also ran at half the physics step on the "
        f"seeds 0-{min(plan.options.seeds, AUX_SEEDS) - 1} of a seeded plant (seed 0 of "
        "the others); 100 |m(h) - m(h/2)| / |m(h/2)|, m the index's mean over those seeds. "
        f"Cells above {NUMERICAL_ERROR_MARK_PCT:g} % are in bold: there the physics step, "
        "not the controller, sets the last digits, or the run is as sensitive to any "
        "perturbation that small (a chaotic run: `veloce run --convergence` tells them "
        "apart), and the cell is judged over the seeds' spread.",
        "",
    ]


def _thesis_tables(plan: StudyPlan, f: Findings) -> list[str]:
    lines: list[str] = []
    names = [c.name for c in plan.columns]
    errs = plan.options.half_step
    by_key: dict[tuple[str, str, str, str], Cell] = {
        (c.plant, c.case, c.reference, c.index): c for c in f.cells
    }
    for i, table in enumerate(TABLES):
        lines += [f"## Table {table.number}: {table.title}", ""]
        lines += _numerical_error_note(plan) if i == 0 else []
        keys: list[tuple[str, str, str, str, float | None]] = []
        for c in f.cells:
            if c.table == table.number and c.plant == names[0]:
                keys.append((c.label, c.case, c.reference, c.index, c.thesis))
        body = []
        for label, case, ref, index, thesis in keys:
            cells = [label, ref, f"{METRIC_LABELS.get(index, 'max torque')} {UNITS[index]}"]
            cells.append(fmt_value(thesis) if thesis is not None else "")
            for p in names:
                cell = by_key.get((p, case, ref, index))
                cells.append(fmt_stats(cell.stats, cell.failed) if cell else "-")
                if errs:
                    cells.append(fmt_numerical_error(cell.numerical_error_pct if cell else None))
            body.append(cells)
        plant_headers = [h for p in names for h in ([p, f"{p} h/2 err %"] if errs else [p])]
        lines += markdown.table(["case", "error vs", "index", "thesis", *plant_headers], body)
        lines.append("")
    return lines


def verdict_rules(margin: float) -> str:
    """The verdict rules in words, for the report (:mod:`~veloce_mj.report.statistics`)."""
    lo, hi = 1 - margin, 1 + margin
    return (
        f"A claim 'A beats B' (ratio < 1) with margin {margin:g}: **{HOLDS}** when the whole "
        f"interval is below {lo:g}; **{DOES_NOT_HOLD}** when it is wholly above {hi:g}; "
        f"**{NO_DIFFERENCE}** when it lies inside [{lo:g}, {hi:g}]; else (it straddles "
        f"{lo:g} or {hi:g}) **undecided at N seeds**, N the paired seeds (a single draw of a "
        "seeded plant is undecided too)."
    )


def _conclusions(plan: StudyPlan, f: Findings) -> list[str]:
    names = [c.name for c in plan.columns]
    lines = [
        "## The thesis' conclusions: ratios of RMSE_c, 95 % intervals, verdicts",
        "",
        f"Ratio of the mean RMSE_c over the seeds; interval ({100 * CONFIDENCE:g} %): "
        f"{METHOD} (its coverage is tested on synthetic paired samples, "
        "`tests/test_verdicts.py`). " + verdict_rules(plan.options.margin) + " On a plant "
        "that draws nothing from the seed the interval is the point itself, so a ratio within "
        "the margin of 1 is no difference, not a verdict by its last digits. L1-FF and "
        "MRAC-PD are compared as the thesis compares them: on their own tables' trajectories.",
        "",
    ]
    for claim in CLAIMS:
        rows: dict[str, list[str]] = {}
        for p in names:
            for r in _ratios_of(f, claim, p):
                rows.setdefault(r.name, [r.name, _thesis_ratio(r)])
                rows[r.name] += [fmt_ratio(r.ratio), r.verdict]
        headers = ["ratio", "thesis"]
        for p in names:
            headers += [f"{p} ratio [{100 * CONFIDENCE:g} % CI]", f"{p} verdict"]
        lines += [f"### {claim}", ""]
        lines += markdown.table(headers, [r for r in rows.values() if len(r) == len(headers)])
        lines.append("")
    return lines


def _thesis_ratio(r: RatioResult) -> str:
    return f"{r.thesis:.3f}" if r.thesis is not None else "(claimed < 1)"


def _attribution(plan: StudyPlan, f: Findings, figs: Path) -> list[str]:
    if not f.attribution:
        return []
    conditions = conditions_by_name()
    base = next((a for a in f.attribution if a.condition == "ideal"), None)
    labels = list(f.attribution[0].samples)
    rows = []
    for a in f.attribution:
        cells = [a.condition, a.label, seeds_text(plan, conditions[a.condition])]
        for lab in labels:
            s = a.samples[lab]
            cells.append(fmt_stats(s.stats, s.failed))
            b = base.samples[lab].stats if base else None
            st = s.stats
            cells.append(f"{st.mean / b.mean:.2f}" if st and b and b.mean else "-")
        rows.append(cells)
    headers = ["condition", "what", "seeds"]
    for lab in labels:
        headers += [f"{lab} RMSE_c mm", "x ideal"]
    _draw_tornado(f, figs / "tornado_attribution.png")
    concl = []
    for a in f.attribution:
        concl.append(
            [a.condition] + [_verdict_counts(_ratios_of(f, c, a.condition)) for c in CLAIMS]
        )
    return [
        "## Gap attribution: each effect alone on the ideal plant",
        "",
        "The ideal multibody plant with one change at a time (its value from the hardware "
        "preset), then all of them (`hardware`). RMSE_c in mm (MRAC-PD against q_m, the others "
        "against q_d); `x ideal`: ratio to the ideal plant's mean.",
        "",
        *markdown.table(headers, rows),
        "",
        "![tornado](plots/tornado_attribution.png)",
        "",
        "### The conclusions under each effect",
        "",
        *markdown.table(["condition", *CLAIMS], concl),
        "",
    ]


def _bar(label: str, s: Sample) -> figures.Bar | None:
    st = s.stats
    return figures.Bar(label, st.mean, st.min, st.max) if st else None


def _draw_tornado(f: Findings, path: Path) -> None:
    thesis = {
        "MRAC-PD IO (vs q_m)": TABLES[0].thesis_row("IO")["rmse_c"],
        "L1-FF IO": TABLES[2].thesis_row("IO adaptation")["rmse_c"],
    }
    panels = []
    base = next((a for a in f.attribution if a.condition == "ideal"), None)
    if base is None:
        return
    for lab in base.samples:
        b = base.samples[lab].stats
        if b is None or b.mean <= 0:
            continue
        bars = []
        total = None
        for a in f.attribution:
            if a.condition == "ideal":
                continue
            bar = _bar(a.condition, a.samples[lab])
            if bar is None:
                continue
            if a.condition == "hardware":
                total = bar
            else:
                bars.append(bar)
        panels.append(figures.TornadoPanel(lab, b.mean, bars, total, thesis.get(lab)))
    if panels:
        figures.tornado(panels, path)


def _sensitivity(plan: StudyPlan, f: Findings) -> list[str]:
    if len(plan.variants) < 2 or not plan.studied:
        return []
    from .conditions import VARIANTS

    lines = [
        "## Sensitivity of the conclusions to MRAC's epsilon and the Charef band",
        "",
        "Each variant changes only the cases it names (the others are the base runs), on "
        f"seeds 0-{min(plan.options.seeds, AUX_SEEDS) - 1} of a seeded plant (its ratios "
        "pair over those seeds); `charef_1e5` runs every case at its control period, seed 0 "
        "only. `robust`: no variant (but `charef_1e5`, a single draw) changes the verdict "
        "reached on the same seeds as shipped (seed counts aside); else the variants that "
        "do.",
        "",
        *markdown.table(["variant", "what"], [[v.name, v.label] for v in VARIANTS]),
        "",
    ]
    for cond in plan.studied:
        summary = [
            [v.name] + [_verdict_counts(_ratios_of(f, c, cond.name, v.name)) for c in CLAIMS]
            for v in plan.variants
        ]
        lines += [f"### {cond.name}: verdict counts per variant", ""]
        lines += markdown.table(["variant", *CLAIMS], summary)
        lines += ["", f"### {cond.name}: every ratio per variant", ""]
        rows: dict[str, list[str]] = {}
        for v in plan.variants:
            for r in f.ratios:
                if r.condition == cond.name and r.variant == v.name:
                    rows.setdefault(r.name, [r.name])
                    rows[r.name].append(f"{fmt_ratio(r.ratio)}: {r.verdict}")
        robust = {r.name: r.robust for r in f.sensitivity if r.condition == cond.name}
        for name, row in rows.items():
            row.append(robust.get(name, "-"))
        headers = ["ratio", *(v.name for v in plan.variants), "robust"]
        lines += markdown.table(headers, [r for r in rows.values() if len(r) == len(headers)])
        lines.append("")
    return lines


def _moved(r: RatioResult) -> str:
    """A robustness variant's cell: the ratio (its interval is in ``report.json``) and the
    verdict."""
    value = "-" if r.ratio is None else f"{r.ratio.value:.3f}"
    return f"{value}: {r.verdict}"


def _robustness(plan: StudyPlan, f: Findings) -> list[str]:
    if not f.robustness:
        return []
    lines = [
        "## Robustness of the verdicts to the hardware preset's assumptions",
        "",
        "Each variant moves one assumption of the hardware preset to an end of its plausible "
        "range, on every case (PD-FF included), on seeds "
        f"0-{min(plan.options.seeds, AUX_SEEDS) - 1}; `base` is the preset as shipped on the "
        "same seeds. A ratio is **robust** when no variant changes its verdict (seed counts "
        "aside), else it **depends on** the assumptions whose range changes it (each "
        "variant's cell: its ratio and verdict; the intervals are in `report.json`). "
        + verdict_rules(plan.options.margin),
        "",
        *markdown.table(
            ["variant", "assumption", "what"],
            [[v.name, v.assumption, v.label] for v in ROBUSTNESS],
        ),
        "",
    ]
    for cond in dict.fromkeys(r.condition for r in f.robustness):
        rows = [r for r in f.robustness if r.condition == cond]
        n_robust = sum(not r.depends_on for r in rows)
        counts = {a: sum(a in r.depends_on for r in rows) for a in ASSUMPTIONS}
        lines += [
            f"### {cond}: verdicts under each assumption",
            "",
            f"{n_robust}/{len(rows)} ratios robust; depend on: "
            + ", ".join(f"{a} {n}" for a, n in counts.items())
            + ".",
            "",
        ]
        body = []
        for r in rows:
            cells = [r.name, f"{fmt_ratio(r.base.ratio)}: {r.base.verdict}"]
            cells += [_moved(r.variants[v.name]) for v in ROBUSTNESS]
            cells.append(f"**{r.robust}**" if r.depends_on else r.robust)
            body.append(cells)
        headers = ["ratio", "base", *(v.name for v in ROBUSTNESS), "robust"]
        lines += [*markdown.table(headers, body), ""]
    return lines


# --------------------------------------------------------------------------- studies


def _studies(
    plan: StudyPlan, results: Mapping[str, TaskResult], f: Findings, figs: Path
) -> list[str]:
    lines: list[str] = []
    for cond in plan.studied:
        one = view(results, cond.name)
        if plan.has("periods"):
            lines += [f"## {cond.name}: every control period (seed 0)", ""]
            for table in TABLES:
                lines += [f"### {cond.name}: Table {table.number} at every control period", ""]
                lines += period_table(table, one)
                lines.append("")
        if plan.has("physics"):
            lines += [
                f"## {cond.name}: physics-step check (seed 0)",
                "",
                *physics_check_table(one),
                "",
                f"L1-FF IO nominal at the {cond.period * 1e3:g} ms control period: "
                + ", ".join(
                    f"physics step {ts * 1e3:g} ms: {fmt_value(_rmse(one.get(_l1(ts))))} mm"
                    for ts in L1_STEPS
                ),
                "",
            ]
        if plan.has("figures"):
            lines += _figures(cond, one, f.fig615.get(cond.name), figs / cond.name)
    return lines


def _l1(ts: float) -> str:
    from .montecarlo import l1_step_key

    return l1_step_key(ts)


def _rmse(res: TaskResult | None) -> float | None:
    if not res or res.get("status") != "completed" or "metrics" not in res:
        return None
    return float(res["metrics"]["rmse_c"])


def _figures(
    cond: Condition, one: Mapping[str, TaskResult], fig: f615.Fig615 | None, folder: Path
) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    moves = []
    for xf in FIG53_TARGETS_MM:
        a = result_of(one, fig53_key(xf)).get("arrays")
        if a:
            moves.append(figures.Curve(f"x_f = {xf:g} mm", a["t"], a["x"], a["x_d"]))
    figures.fig53(moves, folder / "fig5_3_single_moves.png")
    errors, responses = [], []
    for beta in FIG615_BETAS:
        a = result_of(one, fig615_key(beta)).get("arrays")
        b = result_of(one, fig615_ref_key(beta)).get("arrays")
        c = result_of(one, fig615_hold_key(beta)).get("arrays")
        if a:
            errors.append(figures.Curve(f"beta = {beta:g}", a["t"], a["x_err"]))
        if a and b and c:
            n = min(len(a["t"]), len(b["t"]), len(c["t"]))
            t, x = a["t"][:n], a["x_err"][:n]
            # each window against its own twin (the second window starts after the first)
            e_d = np.where(t < FIG615_WINDOWS[1][0], x - b["x_err"][:n], x - c["x_err"][:n])
            responses.append(figures.Curve(f"beta = {beta:g}", t, e_d))
    figures.fig615(errors, FIG615_WINDOWS, folder / "fig6_15_beta.png")
    figures.fig615(
        responses,
        FIG615_WINDOWS,
        folder / "fig6_15_disturbance.png",
        title="Fig 6.15 test: response to each payload change alone (run minus its twin)",
        ylabel="e_d = x_err(run) - x_err(twin) [mm]",
    )
    p = f"plots/{cond.name}"
    lines = [
        f"## {cond.name}: Fig 5.3, MRAC-PD single moves (seed 0)",
        "",
        f"![Fig 5.3]({p}/fig5_3_single_moves.png)",
        "",
        f"## {cond.name}: Fig 6.15, payload disturbance for several beta (seed 0)",
        "",
        f"![Fig 6.15]({p}/fig6_15_beta.png)",
        "",
        *fig615_table(one),
        "",
        f"(These runs end with the last window, at {FIG615_WINDOWS[-1][1]:g} s: RMSE_c over "
        "that length.)",
        "",
        f"![Fig 6.15 disturbance]({p}/fig6_15_disturbance.png)",
        "",
    ]
    if fig is not None:
        lines += _fig615_lines(fig)
    return lines


def _fig615_lines(fig: f615.Fig615) -> list[str]:
    rows = []
    for beta in fig.betas:
        cells = [f"{beta:g}"]
        for r in fig.responses[beta]:
            cells += (
                [
                    fmt_value(r.peak_mm),
                    fmt_value(r.iae_mm_s),
                    f"{r.decay_s * 1e3:.0f}",
                    f"{r.settle_s * 1e3:.0f}",
                ]
                if r
                else ["-"] * 4
            )
        rows.append(cells)
    headers = ["beta"]
    for what in ("added in a move", "removed in a dwell"):
        headers += [f"{what}: peak mm", "IAE mm s", "decay ms", "settling ms"]
    return [
        "Response to each payload change alone (the run minus its twin without that change; "
        "decay: IAE / peak, the time constant of an exponential; settling: last instant above "
        f"{f615.SETTLE_FRACTION:g} x the peak, from the change, the window's "
        f"{(FIG615_WINDOWS[0][1] - FIG615_WINDOWS[0][0] - f615.CHANGE_AFTER) * 1e3:.0f} ms "
        "when it never settles):",
        "",
        *markdown.table(headers, rows),
        "",
        f"**Fig 6.15's claim ('faster convergence for higher beta'): {fig.verdict}** "
        f"(Spearman rho of the decay time against beta, per window: {_rhos(fig)}; "
        f"reproduced needs rho <= -{f615.TREND:g} in both).",
        "",
    ]


def _rhos(fig: f615.Fig615) -> str:
    return ", ".join("-" if r != r else f"{r:+.2f}" for r in fig.rhos)


# --------------------------------------------------------------------------- the file


def write_comparison(
    plan: StudyPlan,
    results: Mapping[str, TaskResult],
    findings: Findings,
    out_dir: Path,
    *,
    wall_s: float,
    backend: str = "process",
    jobs: int = 1,
) -> Path:
    """Write ``report.md``, ``report.json`` and the figures of the Monte-Carlo comparison.

    Parameters
    ----------
    plan : StudyPlan
        The study that ran.
    results : mapping
        Run key -> result (:func:`~veloce_mj.report.runner.run_tasks`).
    findings : Findings
        :func:`~veloce_mj.report.findings.collect` of the same runs.
    out_dir : Path
        The report's folder; figures go to ``out_dir/plots``.
    wall_s : float
        Wall time of the whole report, s.
    backend, jobs
        Where the runs ran (quoted in the header).

    Returns
    -------
    Path
        ``out_dir/report.md``.
    """
    opts = plan.options
    figs = out_dir / "plots"
    figs.mkdir(parents=True, exist_ok=True)
    cmd = command_line(opts, backend)
    n_runs = len(results)
    lines = [
        f"# VELOCE: the thesis' results on the {', '.join(opts.plants)} plant(s), "
        f"{opts.seeds} seed(s)",
        "",
        *_banner(plan),
        f"Generated by `{cmd}` in {wall_s:.0f} s ({n_runs} runs, backend {backend}, "
        f"{jobs} worker(s)).",
        "",
        "## Headline",
        "",
        *headline_lines(plan, findings),
        "",
        *_plants_section(plan),
        *_free_choices(),
        *_thesis_tables(plan, findings),
        *_conclusions(plan, findings),
        *_attribution(plan, findings, figs),
        *_sensitivity(plan, findings),
        *_robustness(plan, findings),
        *_studies(plan, results, findings, figs),
    ]
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    doc = {
        "command": cmd,
        "wall_s": wall_s,
        "backend": backend,
        "jobs": jobs,
        "options": {
            "plants": list(opts.plants),
            "seeds": opts.seeds,
            "quick": opts.quick,
            "duration": opts.duration,
            "case_plots": opts.case_plots,
            "parts": list(opts.parts),
            "cases": list(opts.cases) if opts.cases is not None else None,
            "margin": opts.margin,
            "robustness": opts.robustness,
            "numerical_error": opts.numerical_error,
        },
        "intervals": {"method": METHOD, "confidence": CONFIDENCE},
        "conditions": {
            c.name: {
                "label": c.label,
                "overrides": dict(c.overrides),
                "control_period": c.period,
                "timestep": c.timestep,
                "seed_dependent": plan.seeded[c.name],
                "seeds": list(plan.seeds(c.name)),
            }
            for c in plan.conditions()
        },
        **to_json(findings),
        "runs": {k: {kk: vv for kk, vv in v.items() if kk != "arrays"} for k, v in results.items()},
    }
    (out_dir / "report.json").write_text(json.dumps(doc, indent=1, sort_keys=True))
    save_arrays(results, out_dir / ARRAYS_FILE)
    return path


#: The figures' arrays of the runs (``<run key>::<array name>``), for :func:`load_results`.
ARRAYS_FILE = "arrays.npz"


def save_arrays(results: Mapping[str, TaskResult], path: Path) -> None:
    """Write every run's arrays (the figures' runs keep a few) to one ``.npz`` file."""
    import numpy as np

    arrays = {
        f"{key}::{name}": a
        for key, res in results.items()
        for name, a in res.get("arrays", {}).items()
    }
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]  # numpy's stub: **kwds


def load_results(out_dir: Path) -> tuple[dict[str, Any], dict[str, TaskResult]]:
    """``report.json`` and the runs' results with their arrays, from a written comparison."""
    import numpy as np

    doc = json.loads((out_dir / "report.json").read_text())
    results: dict[str, TaskResult] = {k: cast(TaskResult, dict(v)) for k, v in doc["runs"].items()}
    path = out_dir / ARRAYS_FILE
    if path.exists():
        with np.load(path) as npz:
            for name in npz.files:
                key, _, array = name.rpartition("::")
                results[key].setdefault("arrays", {})[array] = np.asarray(npz[name], dtype=float)
    return doc, results
