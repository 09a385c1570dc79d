"""The reports end to end (plan the runs, run them, write the document).

* :func:`run_report`: the single-plant report (``veloce report``);
* :func:`run_comparison`: the Monte-Carlo comparison (``veloce report --plant ... --seeds N``);
* :func:`load_comparison` and :func:`rewrite_comparison`: a written comparison read back, and
  its ``report.md`` written again without running anything;
* :func:`results_page`: the generated part of the documentation's results page
  (``docs/results.md``, written by ``veloce report --docs PATH``): the headline, the RMSE_c
  of every thesis case per plant beside the thesis' value, the conclusions as ratios with
  their verdicts and the gap attribution, all from the comparison's findings.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .cells import CellStore
from .document import write_report
from .runner import Progress, TaskResult, check_tasks, run_tasks
from .study import build_tasks

if TYPE_CHECKING:
    from .findings import Findings
    from .montecarlo import StudyOptions, StudyPlan


def run_report(
    out_dir: str | Path,
    quick: bool = False,
    jobs: int | None = None,
    progress: Progress | None = None,
    *,
    duration: float | None = None,
    case_plots: bool = True,
    resume: bool = False,
) -> tuple[Path, dict[str, TaskResult]]:
    """Run every task and write the report.

    Parameters
    ----------
    out_dir : str or Path
        The report's folder (created).
    quick : bool
        Shortened runs (:data:`~veloce_mj.report.study.QUICK_DURATION`; CI).
    jobs : int, optional
        Worker processes; default: the number of cores, at most 8.
    progress : callable (done, total, result), optional
        Called after each task.
    duration : float, optional
        Every run ends at this time, s (a smoke test; overrides ``quick``'s length).
    case_plots : bool
        Write the plots of every case (the slow part of a short report).
    resume : bool
        Take the runs an earlier, interrupted report into ``out_dir`` finished from its
        cells (:mod:`~veloce_mj.report.cells`); without it they are cleared. Every run is
        kept there as it ends either way.

    Returns
    -------
    tuple
        The path of ``report.md`` and the results of every task (key -> result with
        ``status`` "completed", "diverged", "interrupted" or "error").
    """
    out = Path(out_dir)
    t0 = time.perf_counter()
    tasks = build_tasks(out, quick, duration=duration, case_plots=case_plots)
    check_tasks(tasks)
    out.mkdir(parents=True, exist_ok=True)
    if jobs is None:
        jobs = max(1, min(os.cpu_count() or 1, 8))
    results = run_tasks(tasks, jobs=jobs, progress=progress, store=CellStore(out, resume))
    wall_s = time.perf_counter() - t0
    path = write_report(results, out, quick, wall_s, duration=duration, case_plots=case_plots)
    return path, results


def run_comparison(
    out_dir: str | Path,
    options: StudyOptions,
    jobs: int | None = None,
    progress: Progress | None = None,
    *,
    backend: str = "process",
    ray_address: str | None = None,
    resume: bool = False,
) -> tuple[Path, dict[str, TaskResult], Findings]:
    """The Monte-Carlo comparison end to end (``veloce report --plant ... --seeds N``).

    Parameters
    ----------
    out_dir : str or Path
        The report's folder (created).
    options : StudyOptions
        Plants, seeds, run length, parts.
    jobs : int, optional
        Parallel runs; default: the number of cores, at most 8.
    progress : callable (done, total, result), optional
        Called after each run.
    backend : {"process", "ray"}
        Where the runs execute (:func:`~veloce_mj.report.runner.run_tasks`).
    ray_address : str, optional
        A Ray cluster to connect to (``backend="ray"``).
    resume : bool
        Take the runs an earlier, interrupted comparison into ``out_dir`` finished from its
        cells (:mod:`~veloce_mj.report.cells`).

    Returns
    -------
    tuple
        The path of ``report.md``, every run's result, and the findings.
    """
    from .backends import check_backend
    from .findings import collect
    from .montecarlo import StudyPlan, build_tasks
    from .montecarlo_document import write_comparison

    check_backend(backend)
    out = Path(out_dir)
    t0 = time.perf_counter()
    plan = StudyPlan(options)
    tasks = build_tasks(plan, out)
    check_tasks(tasks)
    out.mkdir(parents=True, exist_ok=True)
    if jobs is None:
        jobs = max(1, min(os.cpu_count() or 1, 8))
    results = run_tasks(
        tasks,
        jobs=jobs,
        progress=progress,
        backend=backend,
        ray_address=ray_address,
        store=CellStore(out, resume),
    )
    found = collect(plan, results)
    wall_s = time.perf_counter() - t0
    path = write_comparison(plan, results, found, out, wall_s=wall_s, backend=backend, jobs=jobs)
    return path, results, found


def load_comparison(
    out_dir: str | Path,
) -> tuple[StudyPlan, dict[str, TaskResult], Findings, dict[str, Any]]:
    """A written comparison read back from its ``report.json`` and ``arrays.npz``.

    Parameters
    ----------
    out_dir : str or Path
        The folder of an earlier ``veloce report --plant ...``.

    Returns
    -------
    tuple
        The plan, every run's result, the findings and ``report.json`` itself.
    """
    from .findings import collect
    from .montecarlo import StudyOptions, StudyPlan
    from .montecarlo_document import load_results
    from .statistics import MARGIN

    doc, results = load_results(Path(out_dir))
    o = doc["options"]
    options = StudyOptions(
        plants=tuple(o["plants"]),
        seeds=int(o["seeds"]),
        quick=bool(o["quick"]),
        duration=o["duration"],
        case_plots=bool(o.get("case_plots", True)),
        parts=tuple(o["parts"]),
        cases=tuple(o["cases"]) if o.get("cases") else None,
        margin=float(o.get("margin", MARGIN)),
        robustness=bool(o.get("robustness", False)),
        numerical_error=bool(o.get("numerical_error", False)),
    )
    seeded = {name: bool(c["seed_dependent"]) for name, c in doc["conditions"].items()}
    plan = StudyPlan(options, seeded)
    return plan, results, collect(plan, results), doc


def rewrite_comparison(out_dir: str | Path) -> Path:
    """Write a comparison's ``report.md`` (and figures) again from its ``report.json`` and
    ``arrays.npz``, without running anything (after a change of the document's code).

    Parameters
    ----------
    out_dir : str or Path
        The folder of an earlier ``veloce report --plant ...``.

    Returns
    -------
    Path
        ``out_dir/report.md``.
    """
    from .montecarlo_document import write_comparison

    out = Path(out_dir)
    plan, results, found, doc = load_comparison(out)
    return write_comparison(
        plan,
        results,
        found,
        out,
        wall_s=float(doc["wall_s"]),
        backend=doc["backend"],
        jobs=doc["jobs"],
    )


# --------------------------------------------------------------------- the docs page


def _summary_rows() -> list[tuple[str, str, str, str, float | None, float | None]]:
    """The results page's rows: (label, nominal case, payload case, reference, thesis
    nominal RMSE_c, thesis payload RMSE_c). Tables 5.3 / 5.4 (MRAC-PD) and 6.2 / 6.3
    (L1-FF) row by row, and the PD-FF baseline on the MRAC-PD tables' trajectories."""
    from .claims import RATIO_INDEX
    from .conditions import TableCase
    from .study import BASELINE
    from .thesis import TABLES

    by_number = {t.number: t for t in TABLES}
    gains = BASELINE["params"]
    rows: list[tuple[str, str, str, str, float | None, float | None]] = [
        (
            f"PD-FF baseline (Kp {gains['kp']:g}, Kd {gains['kd']:g}), "
            f"{by_number['5.3'].title.split('(')[-1].rstrip(')')}",
            TableCase(by_number["5.3"].rows[0][1], baseline=True).name,
            TableCase(by_number["5.4"].rows[0][1], baseline=True).name,
            "q_d",
            None,
            None,
        )
    ]
    for family, nominal, payload in (("MRAC-PD", "5.3", "5.4"), ("L1-FF", "6.2", "6.3")):
        tn, tp = by_number[nominal], by_number[payload]
        for (label_n, file_n), (label_p, file_p) in zip(tn.rows, tp.rows, strict=True):
            ref = "q_m" if tn.mrac else "q_d"
            rows.append(
                (
                    f"{family} {label_n}" + (", vs q_m" if tn.mrac else ""),
                    TableCase(file_n).name,
                    TableCase(file_p).name,
                    ref,
                    tn.thesis_row(label_n)[RATIO_INDEX],
                    tp.thesis_row(label_p)[RATIO_INDEX],
                )
            )
    return rows


def _seeds_suffix(plan: StudyPlan, plant: str) -> str:
    """`` (N seeds)`` for a plant that draws from the seed (N > 1), else empty."""
    seeds = plan.seeds(plant)
    return f" ({len(seeds)} seeds)" if plan.seeded[plant] and len(seeds) > 1 else ""


def results_page(
    plan: StudyPlan,
    found: Findings,
    *,
    command: str,
    n_runs: int,
    wall_s: float,
    generated: str,
) -> list[str]:
    """The generated part of ``docs/results.md``: what the comparison found, as Markdown.

    Parameters
    ----------
    plan : StudyPlan
        The comparison that ran (its ``--plant`` columns are the page's columns).
    found : Findings
        :func:`~veloce_mj.report.findings.collect` of its runs.
    command : str
        The command line that regenerates the page (quoted at its top).
    n_runs : int
        Number of runs of the comparison.
    wall_s : float
        Its wall time, s.
    generated : str
        When the runs were made (quoted at the top).

    Returns
    -------
    list of str
        The page's lines: title, provenance, headline, the RMSE_c of every case per plant,
        the conclusions as ratios and the gap attribution (when run).
    """
    from veloce_mj.outputs import markdown

    from .claims import CLAIMS, RATIO_INDEX
    from .conditions import BASE, conditions_by_name
    from .montecarlo_document import (
        fmt_ratio,
        fmt_stats,
        headline_lines,
        seeds_text,
        verdict_rules,
    )
    from .statistics import CONFIDENCE, METHOD
    from .study import COMPARISON_PERIOD, PHYSICS_STEP, run_length
    from .tables import fmt_value

    names = [c.name for c in plan.columns]
    length = run_length(plan.options.quick, plan.options.duration)
    lines = [
        "# Results against the thesis",
        "",
        f"Generated by `{command}` ({n_runs} runs in {wall_s / 60:.1f} min, {generated}); "
        "the full report (every index, the ratios' intervals, the control-period and "
        "physics-step studies, Figs 5.3 and 6.15, the tornado chart) is the `report.md` the "
        "same command writes in its `--out` folder.",
        "",
    ]
    if length is not None:
        lines += [
            f"> **SHORTENED RUNS**: every run ended at {length:g} s; these numbers are not "
            "comparable with the thesis.",
            "",
        ]
    lines += ["## Headline", "", *headline_lines(plan, found), ""]
    period_ms, step_ms = 1e3 * COMPARISON_PERIOD, 1e3 * PHYSICS_STEP
    headers = ["case", "thesis nominal", "thesis payload"]
    for p in names:
        suffix = _seeds_suffix(plan, p)
        headers += [f"{p} nominal{suffix}", f"{p} payload{suffix}"]
    body = []
    for label, nominal, payload, ref, th_n, th_p in _summary_rows():
        cells = [label, fmt_value(th_n) if th_n else "", fmt_value(th_p) if th_p else ""]
        for p in names:
            for case in (nominal, payload):
                cell = found.cell(p, case, ref, RATIO_INDEX)
                cells.append(fmt_stats(cell.stats, cell.failed) if cell else "-")
        body.append(cells)
    lines += [
        "## Cartesian RMSE per case",
        "",
        f"RMSE_c in mm at a {period_ms:g} ms control period (physics step {step_ms:g} ms); "
        "nominal: Tables 5.3 and 6.2, payload: Tables 5.4 and 6.3 (MRAC-PD against its "
        "reference-model output q_m, the others against the desired trajectory q_d). A "
        "seeded plant: mean +- std (min-max) over its seeds.",
        "",
        *markdown.table(headers, body),
        "",
    ]
    lines += [
        "## The thesis' conclusions",
        "",
        f"Ratios of the mean RMSE_c; a seeded plant: {100 * CONFIDENCE:g} % interval over "
        f"the seeds ({METHOD}). " + verdict_rules(plan.options.margin) + " On a plant that "
        "draws nothing from the seed the interval is the point itself.",
        "",
    ]
    rows: dict[str, list[str]] = {}
    for claim in CLAIMS:
        for p in names:
            for r in found.ratios:
                if (r.claim, r.condition, r.variant) != (claim, p, BASE.name):
                    continue
                thesis = f"{r.thesis:.3f}" if r.thesis is not None else "(claimed < 1)"
                rows.setdefault(f"{claim}: {r.name}", [claim, r.name, thesis])
                rows[f"{claim}: {r.name}"].append(f"{fmt_ratio(r.ratio)} {r.verdict}")
    ratio_headers = ["claim", "ratio of RMSE_c", "thesis"]
    ratio_headers += [
        f"{p}{_seeds_suffix(plan, p)} [{100 * CONFIDENCE:g} % CI]" if plan.seeded[p] else p
        for p in names
    ]
    complete = [r for r in rows.values() if len(r) == len(ratio_headers)]
    robust = {(r.claim, r.name): r.robust for r in found.robustness}
    if robust:  # each verdict as the hardware preset's assumptions move (--robustness)
        columns = ", ".join(dict.fromkeys(r.condition for r in found.robustness))
        ratio_headers.append(f"robustness ({columns})")
        complete = [[*r, robust.get((r[0], r[1]), "-")] for r in complete]
    lines += [*markdown.table(ratio_headers, complete), ""]
    if found.attribution:
        conditions = conditions_by_name()
        labels = list(found.attribution[0].samples)
        att = []
        for a in found.attribution:
            cells = [a.label, seeds_text(plan, conditions[a.condition])]
            cells += [fmt_stats(a.samples[k].stats, a.samples[k].failed) for k in labels]
            att.append(cells)
        lines += [
            "## Gap attribution",
            "",
            "The ideal plant with one effect at a time (its value from the hardware preset), "
            "then all of them; RMSE_c in mm (MRAC-PD against q_m).",
            "",
            *markdown.table(["condition", "seeds", *labels], att),
            "",
        ]
    return lines
