"""PNG plots of a run in the thesis' style (Figs 2.9, 2.11-2.13, 5.x, 6.x).

Consumes any object with the :class:`~veloce_mj.simulation.SimulationResult` arrays (t, X,
X_d, q, q_d, torque, signals), so a replayed log plots the same way. Converts to mm and deg
here, at the reporting edge. The thesis focuses its plots on [2, 6] s (the default window
when the run is long enough).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Protocol

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

THESIS_WINDOW = (2.0, 6.0)  # s
_AXES = ("x", "y", "z", "s")


class RunArrays(Protocol):
    """What the plots read from a run (a :class:`~veloce_mj.simulation.SimulationResult`, a
    replayed log): t (n,) s; X, X_d (n, 4) [x, y, z, s] m; q, q_d (n, 4) rad; torque (n, 4)
    N m; optionally ``signals`` (name -> (n, k))."""

    @property
    def t(self) -> npt.ArrayLike: ...
    @property
    def X(self) -> npt.ArrayLike: ...
    @property
    def X_d(self) -> npt.ArrayLike: ...
    @property
    def q(self) -> npt.ArrayLike: ...
    @property
    def q_d(self) -> npt.ArrayLike: ...
    @property
    def torque(self) -> npt.ArrayLike: ...


def pyplot() -> ModuleType:
    """matplotlib's pyplot on the non-interactive Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _window(t: NDArray[np.float64], window: Sequence[float] | None) -> NDArray[np.bool_]:
    if window is None:
        window = THESIS_WINDOW if len(t) and t[-1] >= THESIS_WINDOW[1] else (0.0, np.inf)
    return (t >= window[0]) & (t <= window[1])


def _grid(
    plt: ModuleType,
    t: NDArray[np.float64],
    series: Mapping[str, NDArray[np.float64]],
    ylabel: str,
    title: str,
    path: Path,
    labels: Sequence[str],
) -> None:
    """Four stacked axes (one per coordinate ``labels[j]``) of every series (n, 4) against
    t (n,) s, written to ``path``."""
    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for j, ax in enumerate(axes):
        for name, values in series.items():
            ax.plot(t, values[:, j], label=name, lw=1.2)
        ax.set_ylabel(f"{labels[j]} [{ylabel}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def save_run_plots(
    result: RunArrays,
    out_dir: str | Path,
    window: Sequence[float] | None = None,
    title: str = "",
) -> list[Path]:
    """Write the run's plots to ``out_dir``; returns the written paths.

    Files: ``path_3d.png`` (desired vs actual end-effector path, Fig 2.9),
    ``cartesian.png`` (x, y, z, s desired vs actual, mm, Fig 2.11), ``cartesian_error.png``
    (mm, Fig 2.12), ``joint_error.png`` (deg), ``torques.png`` (N m, Fig 2.13) and, when the
    controller reports ``tau_adaptive``, ``adaptive_torques.png``.
    """
    plt = pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t = np.asarray(result.t)
    sel = _window(t, window)
    t = t[sel]
    X, Xd = 1e3 * np.asarray(result.X)[sel], 1e3 * np.asarray(result.X_d)[sel]
    q, qd = np.degrees(np.asarray(result.q)[sel]), np.degrees(np.asarray(result.q_d)[sel])
    written: list[Path] = []
    prefix = f"{title}: " if title else ""

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*Xd[:, :3].T, "--", label="desired", lw=1.2)
    ax.plot(*X[:, :3].T, label="actual", lw=1.0)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.legend()
    ax.set_title(prefix + "end-effector path")
    written.append(out / "path_3d.png")
    fig.savefig(written[-1], dpi=110)
    plt.close(fig)

    plots = [
        ("cartesian.png", {"desired": Xd, "actual": X}, "mm", "Cartesian coordinates", _AXES),
        ("cartesian_error.png", {"error": Xd - X}, "mm", "Cartesian tracking error", _AXES),
        (
            "joint_error.png",
            {"error": qd - q},
            "deg",
            "joint tracking error",
            ("q1", "q2", "q3", "q4"),
        ),
        (
            "torques.png",
            {"applied": np.asarray(result.torque)[sel]},
            "N m",
            "control torques",
            ("tau1", "tau2", "tau3", "tau4"),
        ),
    ]
    signals = getattr(result, "signals", {}) or {}
    if "tau_adaptive" in signals:
        adaptive = {"adaptive": np.asarray(signals["tau_adaptive"])[sel]}
        plots.append(
            (
                "adaptive_torques.png",
                adaptive,
                "N m",
                "adaptive torques",
                ("tau1", "tau2", "tau3", "tau4"),
            )
        )
    for fname, series, unit, what, labels in plots:
        written.append(out / fname)
        _grid(plt, t, series, unit, prefix + what, written[-1], labels)
    return written
