"""The report's Markdown tables, built from the task results with
:func:`veloce_mj.outputs.markdown.table`.

* :func:`comparison_table`: one thesis table, ours next to the printed values at the
  comparison period, the FO/IO ratios of both and the PD-FF baseline;
* :func:`period_table`: the same indices at every control period;
* :func:`physics_check_table`: the physics-step check;
* :func:`fig615_table`: the Fig 6.15 peaks per beta;

and the cell formats they share (:func:`fmt_value`, :func:`fmt_ratio`, :func:`status_cell`).
Indices are in the report's units: Cartesian mm (IAE mm s, ITAE mm s^2), joint deg, IUE N m s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from veloce_mj.outputs import markdown

from .runner import FloatArray, Metrics, MetricsKind, TaskResult
from .study import (
    BASELINE_SUFFIX,
    CHECK_CASES,
    CHECK_STEPS,
    COMPARISON_PERIOD,
    FIG615_BETAS,
    FIG615_WINDOWS,
    PERIODS,
    check_case,
    check_key,
    fig615_key,
    file_stem,
    task_key,
)
from .thesis import METRIC_KEYS, METRIC_LABELS, Table

#: Task key -> result, as :func:`~veloce_mj.report.runner.run_tasks` returns them.
Results = Mapping[str, TaskResult]
#: Which indices a table row shows: its label ("q_d" or "q_m") and result field.
REFERENCES: dict[str, MetricsKind] = {"q_d": "metrics", "q_m": "metrics_qm"}


def fmt_value(v: float | None) -> str:
    """A number at the report's precision (4 significant-ish digits); ``-`` for none."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    a = abs(v)
    if a == 0:
        return "0"
    if a >= 100:
        return f"{v:.1f}"
    if a >= 1:
        return f"{v:.3f}"
    if a >= 1e-3:
        return f"{v:.4f}"
    return f"{v:.2e}"


def fmt_ratio(a: float | None, b: float | None) -> str:
    """``a / b`` with two decimals; ``-`` when either is missing or ``b`` is 0."""
    if a is None or b is None or b == 0:
        return "-"
    return f"{a / b:.2f}"


def status_cell(res: TaskResult) -> str:
    """``ok``, ``**diverged** at t s`` or the status in bold."""
    st = res.get("status", "?")
    if st == "completed":
        return "ok"
    if st == "diverged":
        stop = res.get("stop_time")
        return f"**diverged** at {float('nan') if stop is None else stop:.2f} s"
    return f"**{st}**"


def metrics_of(res: TaskResult | None, which: MetricsKind = "metrics") -> Metrics | None:
    """The indices of a completed or diverged run (None otherwise, or when absent)."""
    if not res or res.get("status") not in ("completed", "diverged"):
        return None
    return res.get(which)


def result_of(results: Results, key: str) -> TaskResult:
    """The result of task ``key``, or an empty result when it is missing."""
    return results.get(key) or TaskResult()


def index_of(m: Metrics | None, key: str) -> float | None:
    """One index of ``m`` (None when ``m`` is)."""
    return m[key] if m else None


@dataclass(frozen=True)
class _Row:
    """One case of a thesis table: its label, its run's result and the thesis' values."""

    label: str
    res: TaskResult
    thesis: dict[str, float]

    def metrics(self, which: MetricsKind) -> Metrics | None:
        return metrics_of(self.res, which)


def _rows(table: Table, results: Results, period: float) -> list[_Row]:
    return [
        _Row(label, result_of(results, task_key(file_stem(f), period)), table.thesis_row(label))
        for label, f in table.rows
    ]


def _references(table: Table) -> list[str]:
    return ["q_d", "q_m"] if table.mrac else ["q_d"]


def _case_rows(table: Table, rows: Sequence[_Row]) -> list[list[str]]:
    """Each case against each reference: ours next to the thesis', per index."""
    body = []
    for ref in _references(table):
        for r in rows:
            m = r.metrics(REFERENCES[ref])
            cells = [r.label, ref]
            for k in METRIC_KEYS:
                cells += [fmt_value(index_of(m, k)), fmt_value(r.thesis[k])]
            body.append(cells + [fmt_value(index_of(m, "max_torque")), status_cell(r.res)])
    return body


def _ratio_rows(table: Table, rows: Sequence[_Row]) -> list[list[str]]:
    """Each fractional case over the integer-order one (the first row): ours and the thesis'."""
    body = []
    io = rows[0]
    for ref in _references(table):
        m_io = io.metrics(REFERENCES[ref])
        for r in rows[1:]:
            m = r.metrics(REFERENCES[ref])
            cells = [f"ratio {r.label} / {io.label}", ref]
            for k in METRIC_KEYS:
                cells += [
                    fmt_ratio(index_of(m, k), index_of(m_io, k)),
                    fmt_ratio(r.thesis[k], io.thesis[k]),
                ]
            body.append(cells + ["", ""])
    return body


def _baseline_row(table: Table, results: Results) -> list[str]:
    """PD-FF on the table's first scenario (no thesis value)."""
    stem = file_stem(table.rows[0][1])
    base = result_of(results, task_key(stem, COMPARISON_PERIOD, BASELINE_SUFFIX))
    m = metrics_of(base)
    cells = ["PD-FF baseline (Kp 600, Kd 4)", "q_d"]
    for k in METRIC_KEYS:
        cells += [fmt_value(index_of(m, k)), ""]
    return cells + [fmt_value(index_of(m, "max_torque")), status_cell(base)]


def comparison_table(table: Table, results: Results) -> list[str]:
    """Markdown lines: ours next to the thesis' values at the comparison period.

    Rows: every case against q_d (and q_m for MRAC-PD), the FO/IO ratios of ours and of the
    thesis, the PD-FF baseline.
    """
    rows = _rows(table, results, COMPARISON_PERIOD)
    headers = ["case", "error vs"]
    for k in METRIC_KEYS:
        headers += [f"{METRIC_LABELS[k]} ours", "thesis"]
    headers += ["max torque N m", "status"]
    body = _case_rows(table, rows) + _ratio_rows(table, rows)
    body.append(_baseline_row(table, results))
    return markdown.table(headers, body)


#: Columns of the per-period table after case, reference and period (with their units).
PERIOD_COLUMNS = (
    "IAE_c mm s",
    "IAE_J deg s",
    "ITAE_c mm s^2",
    "ITAE_J deg s^2",
    "RMSE_c mm",
    "RMSE_J deg",
    "IUE N m s",
    "max torque N m",
    "status",
)


def period_table(table: Table, results: Results) -> list[str]:
    """Markdown lines: the indices at every control period (cases, then the baseline)."""
    cases = [(label, file_stem(f), "") for label, f in table.rows]
    cases.append(("PD-FF baseline", file_stem(table.rows[0][1]), BASELINE_SUFFIX))
    body: list[list[str]] = []
    for label, stem, extra in cases:
        refs = _references(table) if not extra else ["q_d"]
        for ref in refs:
            for p in PERIODS:
                res = result_of(results, task_key(stem, p, extra))
                m = metrics_of(res, REFERENCES[ref])
                cells = [label, ref, f"{p * 1e3:g}"]
                cells += [fmt_value(index_of(m, k)) for k in (*METRIC_KEYS, "max_torque")]
                body.append(cells + [status_cell(res)])
    return markdown.table(["case", "error vs", "period ms", *PERIOD_COLUMNS], body)


def convergence(table: Table, results: Results) -> list[tuple[str, float | None]]:
    """Relative change of RMSE_c between the two finest periods, per row (label, change)."""
    out: list[tuple[str, float | None]] = []
    p1, p2 = PERIODS[-2], PERIODS[-1]
    for label, fname in table.rows:
        a = metrics_of(result_of(results, task_key(file_stem(fname), p1)))
        b = metrics_of(result_of(results, task_key(file_stem(fname), p2)))
        change = None
        if a and b and b["rmse_c"] > 0:
            change = abs(a["rmse_c"] - b["rmse_c"]) / b["rmse_c"]
        out.append((label, change))
    return out


def physics_check_table(results: Results) -> list[str]:
    """Markdown lines: RMSE and IUE of the check cases at every physics step."""
    body: list[list[str]] = []
    for fname, ctrl in CHECK_CASES:
        case = check_case(fname, ctrl)
        for ts in CHECK_STEPS:
            res = result_of(results, check_key(case, ts))
            m, mq = metrics_of(res), metrics_of(res, "metrics_qm")
            body.append(
                [
                    case,
                    f"{ts * 1e3:g}",
                    fmt_value(index_of(m, "rmse_c")),
                    fmt_value(index_of(m, "rmse_j")),
                    fmt_value(index_of(mq, "rmse_c")),
                    fmt_value(index_of(m, "iue")),
                    status_cell(res),
                ]
            )
    headers = [
        "case",
        "physics step ms",
        "RMSE_c mm (vs q_d)",
        "RMSE_J deg",
        "RMSE_c vs q_m mm",
        "IUE N m s",
        "status",
    ]
    return markdown.table(headers, body)


def window_peak_mm(t: FloatArray, x_err: FloatArray, window: tuple[float, float]) -> float | None:
    """Largest ``|x_err|`` inside ``window`` (s), mm; None when no sample falls in it."""
    sel = (t >= window[0]) & (t <= window[1])
    return float(np.max(np.abs(x_err[sel])) * 1e3) if np.any(sel) else None


def fig615_peaks(res: TaskResult, windows: Sequence[tuple[float, float]]) -> list[float | None]:
    """Peak x error (mm) of a Fig 6.15 run in each window (None: no arrays or no samples)."""
    a = res.get("arrays")
    if not a:
        return [None] * len(windows)
    return [window_peak_mm(a["t"], a["x_err"], w) for w in windows]


def fig615_table(results: Results) -> list[str]:
    """Markdown lines: per beta, the peak x error after each payload change and RMSE_c."""
    body: list[list[str]] = []
    for beta in FIG615_BETAS:
        res = result_of(results, fig615_key(beta))
        peaks = fig615_peaks(res, FIG615_WINDOWS)
        m = metrics_of(res)
        cells = [f"{beta:g}"] + [fmt_value(p) for p in peaks]
        body.append(cells + [fmt_value(index_of(m, "rmse_c")), status_cell(res)])
    headers = [
        "beta",
        "max abs x error after 2.8 s (move) mm",
        "after 5.6 s (dwell) mm",
        "RMSE_c mm",
        "status",
    ]
    return markdown.table(headers, body)
