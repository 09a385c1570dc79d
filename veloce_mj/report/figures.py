"""The report's figures: per-case plots, Fig 5.3 and Fig 6.15 regenerated (PNG, matplotlib Agg).

Every function takes plain arrays (what the task runner returns), converts to mm at this
reporting edge and writes one file; none reads results by key (the document does that).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from veloce_mj.simulation import SimulationResult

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
    """The run's plots (:func:`veloce_mj.plots.save_run_plots`) and, for MRAC-PD, the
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
    from veloce_mj import plots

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
    from veloce_mj import plots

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


def fig615(errors: Sequence[Curve], windows: Sequence[tuple[float, float]], path: Path) -> None:
    """Fig 6.15 regenerated: the x error around two payload changes, one panel per window.

    Parameters
    ----------
    errors : sequence of Curve
        One per beta: x - x_d (m) against time (s).
    windows : two (t1, t2) pairs, s
        The panels' time windows: a payload change falls 0.2 s after each t1 (marked).
    path : Path
        The PNG file written.
    """
    from veloce_mj import plots

    plt = plots.pyplot()
    fig, axes = plt.subplots(1, len(windows), figsize=(11, 4.2))
    for curve in errors:
        for ax, (t1, t2) in zip(axes, windows, strict=True):
            sel = (curve.t >= t1) & (curve.t <= t2)
            if np.any(sel):
                ax.plot(curve.t[sel], 1e3 * curve.y[sel], lw=1.1, label=curve.label)
    titles = ("payload added during a move", "payload removed in a dwell")
    for ax, (t1, _t2), what in zip(axes, windows, titles, strict=True):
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
