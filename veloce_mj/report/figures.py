"""The report's figures: per-case plots, Fig 5.3 and Fig 6.15 regenerated (PNG, matplotlib Agg).

Every function takes plain arrays (what the task runner returns), converts to mm at this
reporting edge and writes one file; none reads results by key (the document does that).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from veloce_mj.engine.simulation import SimulationResult

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Curve:
    """One line of a composite figure.

    Attributes
    ----------
    label : str
        Legend entry.
    t : (n,) array
        Time, s.
    y : (n,) array
        The plotted signal, m (drawn in mm).
    y_ref : (n,) array or None
        A dashed companion in the same colour (the desired signal), m.
    """

    label: str
    t: FloatArray
    y: FloatArray
    y_ref: FloatArray | None = None


def case_plots(result: SimulationResult, folder: Path, label: str, X_m: FloatArray | None) -> None:
    """The run's plots (:func:`veloce_mj.outputs.plots.save_run_plots`) and, for MRAC-PD, the
    Cartesian error against X_d and against the reference-model pose X_m.

    Parameters
    ----------
    result : SimulationResult
        The run.
    folder : Path
        Where the PNG files go (created).
    label : str
        Title prefix of every plot.
    X_m : (n, 4) array or None
        Pose of the reference-model output along the run, m; None: no MRAC figure.
    """
    from veloce_mj.outputs import plots

    plots.save_run_plots(result, folder, title=label)
    if X_m is None:
        return
    plt = plots.pyplot()
    t = result.t
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, 1e3 * (result.X_d[:, j] - result.X[:, j]), lw=1.0, label="vs desired (X_d)")
        ax.plot(t, 1e3 * (X_m[:, j] - result.X[:, j]), lw=1.0, label="vs reference model (X_m)")
        ax.set_ylabel(f"{'xyzs'[j]} [mm]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[0].set_title(f"{label}: Cartesian error against X_d and against X_m = FK(q_m)")
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(folder / "error_vs_reference_model.png", dpi=110)
    plt.close(fig)


def fig53(moves: Sequence[Curve], path: Path) -> None:
    """Fig 5.3 regenerated: x of single moves to several targets (dashed: desired).

    Parameters
    ----------
    moves : sequence of Curve
        One per target: x (m) and, as ``y_ref``, the desired x (m) against time (s).
    path : Path
        The PNG file written.
    """
    from veloce_mj.outputs import plots

    plt = plots.pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for move in moves:
        (line,) = ax.plot(move.t, 1e3 * move.y, lw=1.2, label=move.label)
        if move.y_ref is not None:
            ax.plot(move.t, 1e3 * move.y_ref, "--", lw=0.8, color=line.get_color())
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


def fig615(
    errors: Sequence[Curve],
    windows: Sequence[tuple[float, float]],
    path: Path,
    *,
    title: str = "Fig 6.15 regenerated: L1-FF FO adaptation, payload disturbance on x",
    ylabel: str = "x - x_d [mm]",
) -> None:
    """Fig 6.15 regenerated: the x error around two payload changes, one panel per window.

    Parameters
    ----------
    errors : sequence of Curve
        One per beta: x - x_d (m) against time (s).
    windows : two (t1, t2) pairs, s
        The panels' time windows: a payload change falls 0.2 s after each t1 (marked).
    path : Path
        The PNG file written.
    title, ylabel : str
        The figure's title and the panels' y label (the plotted signal, in mm).
    """
    from veloce_mj.outputs import plots

    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(windows), figsize=(11, 4.2))
    for curve in errors:
        for ax, (t1, t2) in zip(axes, windows, strict=True):
            sel = (curve.t >= t1) & (curve.t <= t2)
            if np.any(sel):
                ax.plot(curve.t[sel], 1e3 * curve.y[sel], lw=1.1, label=curve.label)
    titles = ("payload added during a move", "payload removed in a dwell")
    last = max((float(c.t[-1]) for c in errors if len(c.t)), default=0.0)
    for ax, (t1, t2), what in zip(axes, windows, titles, strict=True):
        if not ax.lines:  # the runs end before this window (a shortened report)
            ax.text(
                0.5,
                0.5,
                f"no data: the runs end at t = {last:g} s,\nbefore this window ({t1:g}-{t2:g} s)",
                transform=ax.transAxes,
                ha="center",
                va="center",
                fontsize=9,
                color="0.35",
            )
            ax.set_xlim(t1, t2)
            ax.set_yticks([])
        ax.axvline(t1 + 0.2, color="k", lw=0.6, ls=":")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(what, fontsize=10)
        ax.grid(True, alpha=0.3)
    for ax in axes:
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
            break
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


@dataclass(frozen=True)
class Bar:
    """One bar of a tornado panel: a condition's value and its spread over seeds (mm).

    Attributes
    ----------
    label : str
        The condition.
    value : float
        Mean RMSE_c, mm.
    lo, hi : float
        Min and max over the seeds, mm (equal to ``value`` for one seed).
    """

    label: str
    value: float
    lo: float
    hi: float


@dataclass(frozen=True)
class TornadoPanel:
    """One controller of the tornado chart.

    Attributes
    ----------
    title : str
        The controller (and its reference).
    base : float
        RMSE_c on the ideal plant, mm (the bars start there).
    bars : sequence of Bar
        One per effect alone; drawn largest change first.
    total : Bar or None
        Every effect together (the hardware preset), drawn apart at the bottom.
    thesis : float or None
        The thesis' value, mm (a dotted line).
    """

    title: str
    base: float
    bars: Sequence[Bar]
    total: Bar | None = None
    thesis: float | None = None


def _change(bar: Bar, base: float) -> float:
    return abs(math.log(bar.value / base)) if bar.value > 0 and base > 0 else 0.0


def _log_ticks(ax: Any, lo: float, hi: float) -> None:
    """Labelled ticks on a log axis at 1, 2, 5 (under 1.5 decades), 1, 3 (up to 3) or decades,
    written as plain numbers; no minor labels (they crowd a narrow range)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    decades = math.log10(hi / lo)
    subs = (1.0, 2.0, 5.0) if decades < 1.5 else (1.0, 3.0) if decades <= 3 else (1.0,)
    ax.xaxis.set_major_locator(LogLocator(base=10, subs=subs))
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())


def tornado(panels: Sequence[TornadoPanel], path: Path) -> None:
    """The gap attribution's tornado chart: RMSE_c per effect, one panel per controller.

    Each bar runs from the ideal plant's RMSE_c to the value with that effect alone (log x
    axis: red worse, blue better), whiskers min-max over the seeds; the bottom bar is every
    effect together. Values are written at the bars' ends.

    Parameters
    ----------
    panels : sequence of TornadoPanel
        One per controller.
    path : Path
        The PNG file written.
    """
    from veloce_mj.outputs import plots

    plt = plots.pyplot()
    n_bars = max((len(p.bars) + (p.total is not None) for p in panels), default=1)
    fig, axes = plt.subplots(
        1, len(panels), figsize=(5.2 * len(panels), 0.42 * n_bars + 1.6), squeeze=False
    )
    for ax, panel in zip(axes[0], panels, strict=True):
        bars = sorted(panel.bars, key=lambda b: _change(b, panel.base), reverse=True)
        rows = [*bars, *([panel.total] if panel.total else [])]
        ys = list(range(len(rows)))[::-1]
        values = [b.value for b in rows if b.value > 0] + [panel.base]
        for y, bar in zip(ys, rows, strict=True):
            colour = "tab:red" if bar.value > panel.base else "tab:blue"
            if bar is panel.total:
                colour = "0.35"
            left, right = sorted((panel.base, max(bar.value, 1e-12)))
            ax.barh(y, right - left, left=left, color=colour, alpha=0.75, height=0.6)
            if bar.hi > bar.lo:
                ax.plot([bar.lo, bar.hi], [y, y], color="k", lw=1.0)
            ax.text(max(bar.value, bar.hi), y, f" {bar.value:.3g}", va="center", fontsize=7)
        ax.axvline(panel.base, color="k", lw=0.8, ls="--", label=f"ideal {panel.base:.3g} mm")
        if panel.thesis is not None:
            ax.axvline(panel.thesis, color="tab:green", lw=1.0, ls=":", label="thesis")
            values.append(panel.thesis)
        ax.set_xscale("log")
        lo, hi = min(values), max(values)
        ax.set_xlim(lo / 2.5, hi * 4.0)
        _log_ticks(ax, lo / 2.5, hi * 4.0)
        ax.set_yticks(ys)
        ax.set_yticklabels([b.label for b in rows], fontsize=8)
        ax.set_ylim(-0.7, len(rows) + 0.9)  # a free row on top for the legend
        ax.set_xlabel("RMSE_c [mm] (log)")
        ax.set_title(panel.title, fontsize=10)
        ax.grid(True, axis="x", alpha=0.3, which="both")
        ax.legend(fontsize=7, loc="upper right", ncol=2)
    fig.suptitle("Gap attribution: RMSE_c with each effect alone on the ideal plant")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
