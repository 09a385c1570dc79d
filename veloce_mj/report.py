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
run to :data:`QUICK_DURATION` (for CI); the report says so at the top.

Layering: a consumer of scenarios, simulation, metrics and plots; nothing below imports it.
Progress goes through a callback (the CLI prints it).
"""

from __future__ import annotations

import copy
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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
CHECK_PERIOD = 5e-4
#: Fig 5.3 targets: x of the single move from the centre, mm.
FIG53_TARGETS_MM = (-150.0, -100.0, -50.0, 50.0, 100.0, 150.0)
#: Fig 6.15: orders of the FO adaptation.
FIG615_BETAS = (0.6, 0.7, 0.75, 0.8, 0.9, 1.0)

BASELINE = {"name": "pd_ff", "params": {"kp": 600.0, "kd": 4.0}}

METRIC_KEYS = ("iae_c", "iae_j", "itae_c", "itae_j", "rmse_c", "rmse_j", "iue")
METRIC_LABELS = {
    "iae_c": "IAE_c",
    "iae_j": "IAE_J",
    "itae_c": "ITAE_c",
    "itae_j": "ITAE_J",
    "rmse_c": "RMSE_c",
    "rmse_j": "RMSE_J",
    "iue": "IUE",
}
_FROM = {
    "iae_c": "iae_cartesian_mm_s",
    "iae_j": "iae_joint_deg_s",
    "itae_c": "itae_cartesian_mm_s2",
    "itae_j": "itae_joint_deg_s2",
    "rmse_c": "rmse_cartesian_mm",
    "rmse_j": "rmse_joint_deg",
    "iue": "iau_nm_s",
}

#: The thesis' printed values (Tables 5.3, 5.4, 6.2, 6.3), in the order of METRIC_KEYS.
THESIS = {
    "5.3": {
        "IO": (5.9, 1.5126, 22.0, 6.0734, 0.3984, 0.0974, 26.2650),
        "FO": (4.7, 1.2204, 17.2, 4.9217, 0.3150, 0.0802, 26.2580),
    },
    "5.4": {
        "IO": (9.2, 1.9882, 42.3, 8.5543, 0.9854, 0.2177, 99.7900),
        "FO": (8.8, 1.8621, 40.0, 8.0959, 0.7194, 0.1604, 99.7829),
    },
    "6.2": {
        "IO adaptation": (1.6, 0.3023, 1.0492, 0.2693, 0.2487, 0.1203, 28.3998),
        "FO adaptation": (0.7269, 0.2370, 0.8547, 0.1822, 0.2084, 0.1159, 28.3738),
        "FO filter": (0.9706, 0.2868, 1.016, 0.2475, 0.2380, 0.1191, 28.3918),
    },
    "6.3": {
        "IO adaptation": (2.5293, 0.6260, 3.5930, 0.8100, 0.4938, 0.1505, 34.6105),
        "FO adaptation": (1.9247, 0.4944, 2.8212, 0.6341, 0.3759, 0.1336, 34.5996),
        "FO filter": (2.3454, 0.5876, 3.3170, 0.7489, 0.4610, 0.1456, 34.6049),
    },
}


@dataclass(frozen=True)
class Table:
    """One thesis table: its rows (thesis label -> scenario file) and what it is about."""

    number: str
    title: str
    rows: tuple[tuple[str, str], ...]
    mrac: bool = False

    @property
    def io_label(self) -> str:
        return self.rows[0][0]


TABLES = (
    Table(
        "5.3",
        "MRAC-PD, nominal conditions (Appendix 6, T = 0.5 s)",
        (("IO", "mrac_pd_io.toml"), ("FO", "mrac_pd_fo.toml")),
        mrac=True,
    ),
    Table(
        "5.4",
        "MRAC-PD, 2 kg payload changing every 2 s (Appendix 6, T = 0.5 s)",
        (("IO", "mrac_pd_io_payload.toml"), ("FO", "mrac_pd_fo_payload.toml")),
        mrac=True,
    ),
    Table(
        "6.2",
        "L1-FF, nominal conditions (Appendix 6, T = 0.2 s)",
        (
            ("IO adaptation", "l1_ff_io.toml"),
            ("FO adaptation", "l1_ff_fo_adaptation.toml"),
            ("FO filter", "l1_ff_fo_filter.toml"),
        ),
    ),
    Table(
        "6.3",
        "L1-FF, 2 kg payload changing every 2.8 s (designed trajectory, T = 0.5 s)",
        (
            ("IO adaptation", "l1_ff_io_payload.toml"),
            ("FO adaptation", "l1_ff_fo_adaptation_payload.toml"),
            ("FO filter", "l1_ff_fo_filter_payload.toml"),
        ),
    ),
)


def scenario_dir() -> Path:
    """The shipped ``scenarios/`` folder (next to the package)."""
    from veloce_mj.resources import scenario_dir as shipped

    return shipped()


# --------------------------------------------------------------------------- running


def _strip_none(d):
    if isinstance(d, Mapping):
        return {k: _strip_none(v) for k, v in d.items() if v is not None}
    return d


def override(scn, overrides: Mapping[str, Any]):
    """The scenario with dotted-key overrides applied and validated again.

    Same as :meth:`Scenario.with_overrides`, but starts from the validated values with the
    unset (None) defaults dropped, so that re-validation accepts them.
    """
    from dataclasses import replace

    from veloce_mj import scenario as sc

    raw = _strip_none(copy.deepcopy(dict(scn.data)))
    for dotted, value in overrides.items():
        node = raw
        *head, last = dotted.split(".")
        for part in head:
            node = node.setdefault(part, {})
        node[last] = value
    out = sc.validate(raw, str(scn.path) if scn.path else "<scenario>")
    return replace(out, path=scn.path, text=scn.text, overrides=dict(overrides))


def period_overrides(period: float, timestep: float = PHYSICS_STEP) -> dict[str, Any]:
    """Control period, physics step and a 1 kHz record for a run at ``period`` s."""
    step = min(timestep, period)
    return {
        "simulation.control_period": period,
        "simulation.timestep": step,
        "simulation.record_every": max(1, int(round(RECORD_PERIOD / period))),
    }


@dataclass
class Task:
    """One simulation of the report (picklable, run in a worker process)."""

    key: str
    scenario: str
    overrides: dict = field(default_factory=dict)
    controller: dict | None = None  # replaces [controller] (baseline)
    vs_qm: bool = False  # also errors against the reference-model output q_m (MRAC)
    plots: str | None = None  # folder for the run's plots
    keep: tuple = ()  # arrays to return: "t", "x_err", "x", "x_d", "qm_err"
    label: str = ""


def _metrics(res, q_ref=None, X_ref=None) -> dict[str, float]:
    from veloce_mj import metrics

    q_d = res.q_d if q_ref is None else q_ref
    X_d = res.X_d if X_ref is None else X_ref
    m = metrics.tracking_metrics(res.t, res.q, q_d, res.X, X_d, res.torque)
    out = {k: float(m[src]) for k, src in _FROM.items()}
    out["max_torque"] = float(m["max_torque_nm"])
    out["max_err_c"] = float(m["max_error_cartesian_mm"])
    return out


def reference_pose(res) -> np.ndarray:
    """Pose of the MRAC reference-model output q_m along a run (forward kinematics), m."""
    from veloce_mj import kinematics

    q_m = res.signals["q_m"]
    return kinematics.fk(q_m, guess=res.X_d)


def run_task(task: Task) -> dict[str, Any]:
    """Simulate one task; returns metrics (and requested arrays). Never raises for a run
    that diverges (status says so)."""
    from veloce_mj import scenario as sc
    from veloce_mj import simulation
    from veloce_mj.design.tuning import register_controllers

    register_controllers()
    t0 = time.perf_counter()
    scn = sc.load(task.scenario)
    ov = dict(task.overrides)
    if task.controller is not None:
        ov["controller.name"] = task.controller["name"]
        ov["controller.params"] = dict(task.controller.get("params", {}))
    scn = override(scn, ov) if ov else scn
    out: dict[str, Any] = {"key": task.key, "label": task.label}
    try:
        res = simulation.simulate(scn)
    except Exception as exc:  # a bug or bad input: reported in the table, not fatal
        out.update(
            status="error", message=f"{type(exc).__name__}: {exc}", wall_s=time.perf_counter() - t0
        )
        return out
    out.update(
        status=res.status,
        message=res.message,
        stop_time=res.stop_time,
        duration=float(res.t[-1]) if len(res.t) else 0.0,
    )
    if len(res.t) >= 2:
        out["metrics"] = _metrics(res)
        if task.vs_qm and "q_m" in res.signals:
            try:
                X_m = reference_pose(res)
                out["metrics_qm"] = _metrics(res, res.signals["q_m"], X_m)
            except Exception as exc:  # FK of a diverged run
                out["metrics_qm_error"] = str(exc)
                X_m = None
        else:
            X_m = None
        if task.plots:
            _case_plots(res, Path(task.plots), task.label, X_m)
        arrays = {}
        for name in task.keep:
            if name == "t":
                arrays["t"] = res.t.copy()
            elif name == "x":
                arrays["x"] = res.X[:, 0].copy()
            elif name == "x_d":
                arrays["x_d"] = res.X_d[:, 0].copy()
            elif name == "x_err":
                arrays["x_err"] = (res.X[:, 0] - res.X_d[:, 0]).copy()
            elif name == "payload":
                arrays["payload"] = res.payload.copy()
        out["arrays"] = arrays
    out["wall_s"] = time.perf_counter() - t0
    return out


def _case_plots(res, folder: Path, label: str, X_m) -> None:
    from veloce_mj import plots

    plots.save_run_plots(res, folder, title=label)
    if X_m is None:
        return
    plt = plots.pyplot()
    t = res.t
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, 1e3 * (res.X_d[:, j] - res.X[:, j]), lw=1.0, label="vs desired (X_d)")
        ax.plot(t, 1e3 * (X_m[:, j] - res.X[:, j]), lw=1.0, label="vs reference model (X_m)")
        ax.set_ylabel(f"{'xyzs'[j]} [mm]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"{label}: Cartesian error against X_d and against X_m = FK(q_m)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(folder / "error_vs_reference_model.png", dpi=110)
    plt.close(fig)


def run_tasks(
    tasks: Sequence[Task], jobs: int = 1, progress: Callable[[int, int, dict], None] | None = None
) -> dict[str, dict]:
    """Run tasks, ``jobs`` at a time in worker processes (1: in this process)."""
    results: dict[str, dict] = {}
    total = len(tasks)
    if jobs <= 1:
        for i, task in enumerate(tasks, 1):
            results[task.key] = run_task(task)
            if progress:
                progress(i, total, results[task.key])
        return results
    import multiprocessing

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx) as pool:
        futures = {pool.submit(run_task, t): t for t in tasks}
        for i, fut in enumerate(as_completed(futures), 1):
            task = futures[fut]
            try:
                res = fut.result()
            except Exception as exc:  # worker crashed
                res = {
                    "key": task.key,
                    "label": task.label,
                    "status": "error",
                    "message": f"{type(exc).__name__}: {exc}",
                }
            results[task.key] = res
            if progress:
                progress(i, total, res)
    return results


# --------------------------------------------------------------------------- report


def _key(stem: str, period: float, extra: str = "") -> str:
    return f"{stem}{extra}@{period * 1e3:g}ms"


def build_tasks(out_dir: Path, quick: bool = False) -> list[Task]:
    """Every simulation of the report."""
    sdir = scenario_dir()
    dur = {"duration": QUICK_DURATION} if quick else {}
    tasks: list[Task] = []
    for table in TABLES:
        for label, fname in table.rows:
            stem = fname.removesuffix(".toml")
            for p in PERIODS:
                plots = str(out_dir / "plots" / stem) if p == COMPARISON_PERIOD else None
                tasks.append(
                    Task(
                        _key(stem, p),
                        str(sdir / fname),
                        {**period_overrides(p), **dur},
                        vs_qm=table.mrac,
                        plots=plots,
                        label=f"{stem} ({label})",
                    )
                )
        fname = table.rows[0][1]
        stem = fname.removesuffix(".toml")
        for p in PERIODS:
            tasks.append(
                Task(
                    _key(stem, p, "+pd_ff"),
                    str(sdir / fname),
                    {**period_overrides(p), **dur},
                    controller=BASELINE,
                    label=f"PD-FF on {stem}",
                )
            )
    # physics-step check
    for fname, ctrl in (
        ("l1_ff_io.toml", None),
        ("l1_ff_io.toml", BASELINE),
        ("mrac_pd_io.toml", None),
    ):
        stem = fname.removesuffix(".toml") + ("+pd_ff" if ctrl else "")
        for ts in CHECK_STEPS:
            tasks.append(
                Task(
                    f"check:{stem}:{ts:g}",
                    str(sdir / fname),
                    {**period_overrides(CHECK_PERIOD, ts), **dur},
                    controller=ctrl,
                    vs_qm=fname.startswith("mrac"),
                    label=stem,
                )
            )
    # Fig 5.3: single moves to several targets (MRAC-PD IO)
    for xf in FIG53_TARGETS_MM:
        pts = [[0.0, 0.0, -0.65, 0.0]] + [[xf * 1e-3, 0.0, -0.65, 0.0]] * 3
        tasks.append(
            Task(
                f"fig53:{xf:g}",
                str(sdir / "single_move_mrac.toml"),
                {**period_overrides(COMPARISON_PERIOD), "trajectory.points": pts},
                keep=("t", "x", "x_d"),
                label=f"x_f = {xf:g} mm",
            )
        )
    # Fig 6.15: disturbance effect on x for several beta (L1-FF FO adaptation, payload)
    for beta in FIG615_BETAS:
        tasks.append(
            Task(
                f"fig615:{beta:g}",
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


def _fmt(v: float | None) -> str:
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


def _ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or b == 0:
        return "-"
    return f"{a / b:.2f}"


def _status(res: dict) -> str:
    st = res.get("status", "?")
    if st == "completed":
        return "ok"
    if st == "diverged":
        return f"**diverged** at {res.get('stop_time', float('nan')):.2f} s"
    return f"**{st}**"


def _m(res: dict | None, which: str = "metrics") -> dict | None:
    if not res or res.get("status") not in ("completed", "diverged"):
        return None
    return res.get(which)


def _table_rows(table: Table, results: dict, period: float) -> list[dict]:
    rows = []
    for label, fname in table.rows:
        stem = fname.removesuffix(".toml")
        res = results.get(_key(stem, period), {})
        rows.append(
            {
                "label": label,
                "stem": stem,
                "res": res,
                "m": _m(res),
                "m_qm": _m(res, "metrics_qm"),
                "thesis": dict(zip(METRIC_KEYS, THESIS[table.number][label], strict=True)),
            }
        )
    return rows


def comparison_table(table: Table, results: dict) -> list[str]:
    """Markdown: ours next to the thesis' values at the comparison period."""
    rows = _table_rows(table, results, COMPARISON_PERIOD)
    head = (
        "| case | error vs | "
        + " | ".join(f"{METRIC_LABELS[k]} ours | thesis" for k in METRIC_KEYS)
        + " | max torque N m | status |"
    )
    sep = "|" + "---|" * (4 + 2 * len(METRIC_KEYS))
    lines = [head, sep]
    refs = [("q_d", "m")] + ([("q_m", "m_qm")] if table.mrac else [])
    for ref, which in refs:
        for r in rows:
            m = r[which]
            cells = []
            for k in METRIC_KEYS:
                cells.append(_fmt(m[k] if m else None))
                cells.append(_fmt(r["thesis"][k]))
            mt = _fmt(m["max_torque"]) if m else "-"
            lines.append(
                f"| {r['label']} | {ref} | "
                + " | ".join(cells)
                + f" | {mt} | {_status(r['res'])} |"
            )
    # FO / IO ratios
    io = rows[0]
    for ref, which in refs:
        for r in rows[1:]:
            cells = []
            for k in METRIC_KEYS:
                a = r[which][k] if r[which] else None
                b = io[which][k] if io[which] else None
                cells.append(_ratio(a, b))
                cells.append(_ratio(r["thesis"][k], io["thesis"][k]))
            lines.append(
                f"| ratio {r['label']} / {io['label']} | {ref} | " + " | ".join(cells) + " | | |"
            )
    # baseline
    stem = table.rows[0][1].removesuffix(".toml")
    res = results.get(_key(stem, COMPARISON_PERIOD, "+pd_ff"), {})
    m = _m(res)
    cells = []
    for k in METRIC_KEYS:
        cells += [_fmt(m[k] if m else None), ""]
    mt = _fmt(m["max_torque"]) if m else "-"
    lines.append(
        "| PD-FF baseline (Kp 600, Kd 4) | q_d | "
        + " | ".join(cells)
        + f" | {mt} | {_status(res)} |"
    )
    return lines


def period_table(table: Table, results: dict) -> list[str]:
    """Markdown: the indices at every control period."""
    head = (
        "| case | error vs | period ms | IAE_c mm s | IAE_J deg s | ITAE_c mm s^2 | "
        "ITAE_J deg s^2 | RMSE_c mm | RMSE_J deg | IUE N m s | max torque N m | status |"
    )
    lines = [head, "|" + "---|" * 12]
    cases = [(label, fname.removesuffix(".toml"), "") for label, fname in table.rows]
    cases.append(("PD-FF baseline", table.rows[0][1].removesuffix(".toml"), "+pd_ff"))
    for label, stem, extra in cases:
        refs = [("q_d", "metrics")]
        if table.mrac and not extra:
            refs.append(("q_m", "metrics_qm"))
        for ref, which in refs:
            for p in PERIODS:
                res = results.get(_key(stem, p, extra), {})
                m = _m(res, which)
                cells = [_fmt(m[k]) if m else "-" for k in METRIC_KEYS]
                mt = _fmt(m["max_torque"]) if m else "-"
                lines.append(
                    f"| {label} | {ref} | {p * 1e3:g} | "
                    + " | ".join(cells)
                    + f" | {mt} | {_status(res)} |"
                )
    return lines


def convergence(table: Table, results: dict) -> list[tuple[str, float | None]]:
    """Relative change of RMSE_c between the two finest periods, per row."""
    out = []
    p1, p2 = PERIODS[-2], PERIODS[-1]
    for label, fname in table.rows:
        stem = fname.removesuffix(".toml")
        a, b = _m(results.get(_key(stem, p1), {})), _m(results.get(_key(stem, p2), {}))
        out.append(
            (
                label,
                abs(a["rmse_c"] - b["rmse_c"]) / b["rmse_c"]
                if a and b and b["rmse_c"] > 0
                else None,
            )
        )
    return out


def physics_check_table(results: dict) -> list[str]:
    lines = [
        "| case | physics step ms | RMSE_c mm (vs q_d) | RMSE_J deg | RMSE_c vs q_m mm | "
        "IUE N m s | status |",
        "|---|---|---|---|---|---|---|",
    ]
    for stem in ("l1_ff_io", "l1_ff_io+pd_ff", "mrac_pd_io"):
        for ts in CHECK_STEPS:
            res = results.get(f"check:{stem}:{ts:g}", {})
            m, mq = _m(res), _m(res, "metrics_qm")
            lines.append(
                f"| {stem} | {ts * 1e3:g} | {_fmt(m['rmse_c']) if m else '-'} | "
                f"{_fmt(m['rmse_j']) if m else '-'} | "
                f"{_fmt(mq['rmse_c']) if mq else '-'} | "
                f"{_fmt(m['iue']) if m else '-'} | {_status(res)} |"
            )
    return lines


def _fig53(results: dict, path: Path) -> None:
    from veloce_mj import plots

    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for xf in FIG53_TARGETS_MM:
        res = results.get(f"fig53:{xf:g}", {})
        a = res.get("arrays")
        if not a:
            continue
        (line,) = ax.plot(a["t"], 1e3 * a["x"], lw=1.2, label=f"x_f = {xf:g} mm")
        ax.plot(a["t"], 1e3 * a["x_d"], "--", lw=0.8, color=line.get_color())
    ax.set_xlabel("time [s]")
    ax.set_ylabel("x [mm]")
    ax.set_title(
        "Fig 5.3 regenerated: MRAC-PD (IO), single moves to several targets (dashed: desired)"
    )
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fig615(results: dict, path: Path) -> list[str]:
    from veloce_mj import plots

    plt = plots.pyplot()
    windows = [(2.6, 3.6), (5.4, 6.4)]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    lines = [
        "| beta | max abs x error after 2.8 s (move) mm | after 5.6 s (dwell) mm | "
        "RMSE_c mm | status |",
        "|---|---|---|---|---|",
    ]
    for beta in FIG615_BETAS:
        res = results.get(f"fig615:{beta:g}", {})
        a = res.get("arrays")
        peaks = []
        if a:
            for ax, (t1, t2) in zip(axes, windows, strict=True):
                sel = (a["t"] >= t1) & (a["t"] <= t2)
                if np.any(sel):
                    ax.plot(a["t"][sel], 1e3 * a["x_err"][sel], lw=1.1, label=f"beta = {beta:g}")
                    peaks.append(float(np.max(np.abs(a["x_err"][sel])) * 1e3))
                else:
                    peaks.append(None)
        m = _m(res)
        cells = [_fmt(p) for p in (peaks + [None, None])[:2]]
        lines.append(
            f"| {beta:g} | {cells[0]} | {cells[1]} | "
            f"{_fmt(m['rmse_c']) if m else '-'} | {_status(res)} |"
        )
    for ax, (t1, _t2), what in zip(
        axes, windows, ("payload added during a move", "payload removed in a dwell"), strict=True
    ):
        ax.axvline(t1 + 0.2, color="k", lw=0.6, ls=":")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("x - x_d [mm]")
        ax.set_title(what, fontsize=10)
        ax.grid(True, alpha=0.3)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
            break
    fig.suptitle("Fig 6.15 regenerated: L1-FF FO adaptation, payload disturbance on x")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return lines


def _epsilon() -> float:
    """MRAC-PD's default normalization constant, read from the registered controller."""
    from veloce_mj import controller as ctl

    ctl.load_plugins()
    return float(ctl.REGISTRY["mrac_pd"].PARAMETERS["epsilon"])


def write_report(results: dict, out_dir: Path, quick: bool, wall_s: float) -> Path:
    """Write ``report.md`` (and the composite figures) from the task results."""
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = out_dir / "plots"
    figs.mkdir(exist_ok=True)
    _fig53(results, figs / "fig5_3_single_moves.png")
    fig615_lines = _fig615(results, figs / "fig6_15_beta.png")
    L: list[str] = ["# VELOCE: the thesis' result tables regenerated", ""]
    if quick:
        L += [
            f"> **QUICK MODE**: every run was shortened to {QUICK_DURATION:g} s (CI check). "
            "The numbers are NOT comparable with the thesis; run `veloce report` without "
            "`--quick` for the real tables.",
            "",
        ]
    L += [
        f"Generated by `veloce report{' --quick' if quick else ''}` in {wall_s:.0f} s. "
        f"Plant: the MuJoCo multibody model (`models/veloce.xml`), physics step "
        f"{PHYSICS_STEP * 1e3:g} ms in every run; the controller's period is varied (zero-order "
        f"hold of its torque in between); signals recorded and indices computed on a "
        f"{RECORD_PERIOD * 1e3:g} ms grid over the whole run (trapezoidal integrals, thesis "
        "appendix 7; Euclidean norms of the 4-component errors, `veloce_mj/metrics.py`). "
        "Units (errata: Tables 5.3/5.4 swap the labels): Cartesian indices in mm (IAE mm s, "
        "ITAE mm s^2), joint indices in deg, IUE in N m s.",
        "",
        "Parameters: thesis Tables 5.2 and 6.1 as printed, except (errata, "
        "`docs/errata.md`): MRAC reference-model damping delta = 1/sqrt(2) (the stated "
        "7.6 ms rise time and 4.32 % overshoot; 0.70 is printed), the MRAC law read with an "
        "explicit command gain k_c = 1 N m/rad and b_m = omega_0^2 (dimensional consistency, "
        f"`controllers/mrac_pd.py`), MRAC epsilon = {_epsilon():g} (not given by the thesis; "
        "chosen from `benchmarks/sweep_mrac_epsilon.py`, see notes/issue6.md), the L1 "
        "projection tolerance eps_theta = 0.1 (not given), Charef approximations with y = 1 dB "
        "on [1e-4, 1e3] rad/s. PD-FF baseline: Table 2.2 (Kp 600, Kd 4) on the same scenario.",
        "",
        f"**Comparison period: {COMPARISON_PERIOD * 1e3:g} ms** (the finest; the per-period "
        "tables show how far the indices have converged, the relative RMSE_c change from "
        f"{PERIODS[-2] * 1e3:g} to {PERIODS[-1] * 1e3:g} ms is listed under each table).",
        "",
        "For MRAC-PD every index is given twice: against the desired trajectory q_d "
        "(rows `q_d`; Cartesian X_d) and against the reference-model output q_m (rows `q_m`; "
        "Cartesian X_m = FK(q_m)). The thesis does not say which it reports; its numbers are "
        "close to ours only against q_m (see the discussion).",
        "",
    ]
    for table in TABLES:
        L += [f"## Table {table.number}: {table.title}", ""]
        L += comparison_table(table, results)
        L += [""]
        conv = convergence(table, results)
        L += [
            "Convergence (relative change of RMSE_c from 0.2 to 0.1 ms): "
            + ", ".join(f"{lab}: {'-' if c is None else f'{100 * c:.1f} %'}" for lab, c in conv),
            "",
        ]
        L += [f"### Table {table.number} at every control period", ""]
        L += period_table(table, results)
        L += [""]
        L += [
            "Plots (comparison period): "
            + ", ".join(
                f"[{lab}](plots/{f.removesuffix('.toml')}/cartesian_error.png)"
                for lab, f in table.rows
            ),
            "",
        ]
    L += [
        "## Physics-step check",
        "",
        f"Control period {CHECK_PERIOD * 1e3:g} ms, the MuJoCo step refined "
        "(the equality-constraint time constant stays 1 ms):",
        "",
    ]
    L += physics_check_table(results)
    L += [
        "",
        "## Fig 5.3: MRAC-PD single moves to several targets",
        "",
        "![Fig 5.3](plots/fig5_3_single_moves.png)",
        "",
        "## Fig 6.15: payload disturbance on x for several beta (L1-FF, FO adaptation)",
        "",
        "![Fig 6.15](plots/fig6_15_beta.png)",
        "",
    ]
    L += fig615_lines
    L += ["", "## Where we differ from the thesis, and why", ""]
    L += discussion(results)
    path = out_dir / "report.md"
    path.write_text("\n".join(L) + "\n")
    import json

    slim = {k: {kk: vv for kk, vv in v.items() if kk != "arrays"} for k, v in results.items()}
    (out_dir / "results.json").write_text(json.dumps(slim, indent=1, sort_keys=True))
    return path


def discussion(results: dict) -> list[str]:
    """The plain statement of differences, with the numbers of this run."""

    def rm(stem, which="metrics", p=COMPARISON_PERIOD, extra=""):
        m = _m(results.get(_key(stem, p, extra), {}), which)
        return m["rmse_c"] if m else None

    io_qd, io_qm = rm("mrac_pd_io"), rm("mrac_pd_io", "metrics_qm")
    l1 = rm("l1_ff_io")
    pd_l1 = rm("l1_ff_io", extra="+pd_ff")

    def iue(stem):
        m = _m(results.get(_key(stem, COMPARISON_PERIOD), {}))
        return m["iue"] if m else None

    fo_lines = []
    for t in TABLES:
        io_stem = t.rows[0][1].removesuffix(".toml")
        which = "metrics_qm" if t.mrac else "metrics"
        for label, f in t.rows[1:]:
            a, b = rm(f.removesuffix(".toml"), which), rm(io_stem, which)
            th = THESIS[t.number][label][4] / THESIS[t.number][t.io_label][4]
            fo_lines.append(
                f"Table {t.number} {label}{' (vs q_m)' if t.mrac else ''}: "
                f"{_ratio(a, b)} vs {th:.2f}"
            )
    pd_l1_1ms = rm("l1_ff_io", p=PERIODS[0], extra="+pd_ff")
    moved = []  # cases whose RMSE_c moves by more than 10 % between 1 ms and 0.1 ms
    for t in TABLES:
        for _, f in t.rows:
            stem = f.removesuffix(".toml")
            a, b = rm(stem, p=PERIODS[0]), rm(stem)
            if a is not None and b and abs(a - b) / b > 0.1:
                moved.append(f"{stem} {_fmt(a)} -> {_fmt(b)} mm")
    return [
        "- **Plant.** Ours is a multibody MuJoCo model with closed kinematic loops (soft "
        "equality constraints), not the thesis' simplified Simulink model; the feed-forward "
        "of PD-FF and L1-FF comes from Pinocchio on the same geometry, so it is nearly exact "
        "here. The thesis' feed-forward came from its simplified model (errata: holding "
        "torques 30 % and mass matrix 11-20 % off as printed), which leaves much more for the "
        "feedback and the adaptation to do. This is the main reason our L1-FF and PD-FF "
        f"errors are far below the thesis' (L1-FF IO RMSE_c {_fmt(l1)} mm vs 0.2487 mm; "
        f"PD-FF on the same trajectory {_fmt(pd_l1)} mm).",
        "- **MRAC-PD against q_d vs q_m.** The reference model (omega_0 = 282.84 rad/s) lags "
        "q_d by about 2 delta/omega_0 = 5 ms, so against q_d the error is dominated by that "
        f"lag (RMSE_c {_fmt(io_qd)} mm) and only against q_m is it of the thesis' order "
        f"({_fmt(io_qm)} mm vs 0.3984 mm). We report both and do not claim which one the "
        "thesis used.",
        "- **Baselines.** PD-FF (Table 2.2 with the Pinocchio feed-forward) on the same "
        f"scenarios: Appendix 6 T = 0.5 s {_fmt(rm('mrac_pd_io', extra='+pd_ff'))} mm, with "
        f"the 2 s payload {_fmt(rm('mrac_pd_io_payload', extra='+pd_ff'))} mm, T = 0.2 s "
        f"{_fmt(pd_l1)} mm, designed payload trajectory "
        f"{_fmt(rm('l1_ff_io_payload', extra='+pd_ff'))} mm (RMSE_c vs q_d). As the thesis "
        "notes (chapter 5 conclusion) PD-FF tracks better than MRAC-PD; L1-FF (IO) does "
        f"{_fmt(l1)} mm nominal and {_fmt(rm('l1_ff_io_payload'))} mm with the payload.",
        "- **MRAC-PD units and epsilon.** Eq 5.5 adds q_c (rad) to torques; we read it with an "
        "explicit k_c = 1 N m/rad (the law as printed) and b_m = omega_0^2. epsilon is not "
        "given: the sweep (benchmarks/sweep_mrac_epsilon.py, 1e-8..1 at 1 and 0.1 ms, nominal "
        "and payload) finds runs diverging or running away for epsilon <= 3e-6, 77 N m spikes "
        "at the payload toggles at 1e-5, and a window common to all cases from 3.2e-5 up "
        "(large epsilon is always stable but switches the adaptation off); the value used, "
        f"{_epsilon():g}, sits half a decade inside it. It was not chosen to match the thesis "
        "(smaller values give smaller errors vs q_m, down to the stability edge). Other "
        "readings of the law would change the numbers; the thesis gives no way to decide.",
        "- **IUE.** "
        + (
            f"Ours vs the thesis: MRAC-PD nominal {_fmt(iue('mrac_pd_io'))} vs 26.27 N m s, "
            f"payload {_fmt(iue('mrac_pd_io_payload'))} vs 99.79; L1-FF nominal "
            f"{_fmt(iue('l1_ff_io'))} vs 28.40, payload {_fmt(iue('l1_ff_io_payload'))} vs "
            "34.61 (a different trajectory). "
        )
        + "The torque integral is dominated by the holding torques, those of our multibody "
        "model (Table 2.1 masses plus assumptions: r_g, mass split), which the thesis' model "
        "gets wrong by up to 30 %; the thesis' run length and start pose (X0 is unreachable) "
        "are unknown, every run here starts at rest at X1.",
        "- **Run length and window.** The thesis' IAE/RMSE ratios imply runs longer than ours "
        "(e.g. 14.8 s for MRAC IO) or a different window; its settings are unknown. Our "
        "indices integrate the whole run (10.5 s for Appendix 6 at T = 0.5 s, 4.2 s at "
        "T = 0.2 s, 12 s for the designed payload trajectory).",
        "- **Control period.** The thesis' results are effectively continuous-time. Between "
        "1 ms and 0.1 ms "
        + (
            "these cases move by more than 10 % (RMSE_c): " + "; ".join(moved) + "."
            if moved
            else "no case moves by more than 10 % in RMSE_c."
        )
        + f" (PD-FF on the T = 0.2 s trajectory: {_fmt(pd_l1_1ms)} -> {_fmt(pd_l1)} mm;"
        " at errors of hundredths of a mm the zero-order-hold delay of the feedback shows.)"
        + " The stiff parts of L1-FF (K = 3000, gamma = 1e6) are discretized exactly; the "
        "predictor also integrates the measured r with a first-order hold (a zero-order hold "
        "lags the predictor one sample behind the measurement, which at 1 ms is 3x its "
        "1/K = 0.33 ms time constant and made the adaptation about 3x too fast and the FO "
        "variants oscillate; notes/issue6.md). The comparison uses 0.1 ms.",
        "- **Physics step.** At a fixed control period the errors of the feed-forward "
        "controllers still shrink with the MuJoCo step (table above): at these tiny errors "
        "(hundredths of a mm) the integrator's discretization error of the plant is part of "
        "what is measured. The thesis' numbers are far above this floor.",
        "- **Payload trajectory (Table 6.3).** The thesis' trajectory is unspecified; ours "
        "(`scenarios/l1_ff_*_payload.toml`) alternates 0.5 s moves and 1 s dwells so that the "
        "2.8 s toggles fall alternately in a move and a dwell. Numbers depend on this choice.",
        "- **Fractional variants** (ratio FO/IO of RMSE_c, ours vs thesis): "
        + "; ".join(fo_lines)
        + ". Each is measured against its integer-order twin on the "
        "same plant and seed. Where our ratio is close to 1 the fractional variant does not "
        "help on our plant (in the nominal L1-FF case the feed-forward leaves almost nothing "
        "to adapt: the adaptive torque stays in the hundredths of a N m); we report that "
        "rather than retune.",
    ]


def run_report(
    out_dir: str | Path,
    quick: bool = False,
    jobs: int | None = None,
    progress: Callable[[int, int, dict], None] | None = None,
) -> tuple[Path, dict[str, dict]]:
    """Run every task and write the report.

    Returns:
        The path of ``report.md`` and the results of every task (key -> dict with
        ``status`` "completed", "diverged", "interrupted" or "error").
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if jobs is None:
        jobs = max(1, min(os.cpu_count() or 1, 8))
    t0 = time.perf_counter()
    tasks = build_tasks(out, quick)
    results = run_tasks(tasks, jobs=jobs, progress=progress)
    return write_report(results, out, quick, time.perf_counter() - t0), results
