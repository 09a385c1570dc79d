"""Figures of the fractional toolkit: thesis Figs 4.2-4.4 and 6.8, integrator step response.

Rendering only; the data come from :mod:`.studies`. matplotlib is imported lazily, and the
figures are drawn on the Agg canvas outside pyplot, so importing :mod:`veloce_mj.fractional`
never needs it. Fixed margins replace ``tight_layout``, whose extra draw of these log axes
cost as much as saving the figure.
Magnitudes in dB, phases in degrees, frequencies in rad/s on log axes; the exact fractional
response is dashed, the rational approximation solid in the same colour.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from veloce_mj.fractional.studies import BodeCase, StepStudy

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["save_bode_case", "save_step_figure"]

_DPI = 110
#: PNG zlib level 3: ~30 % less encoding time than Pillow's default 6 for ~8 % larger files
#: (level 1 is no faster on these figures).
_PNG = {"compress_level": 3}
#: Margins of the two-panel 8 x 7 in figures (fractions): room for the y label, tick labels
#: up to 5 characters ("-1000") and the 10^k labels of the log time/frequency axis.
_MARGINS = {"left": 0.11, "right": 0.98, "top": 0.955, "bottom": 0.075, "hspace": 0.08}


def _two_panels() -> tuple[Figure, Axes, Axes]:
    """An 8 x 7 in figure on the Agg canvas (no pyplot registry, nothing to close) with two
    stacked axes sharing x."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8, 7))
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True)
    fig.subplots_adjust(**_MARGINS)
    return fig, top, bottom


def _db(h: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
    """|h| in dB."""
    db: npt.NDArray[np.float64] = 20.0 * np.log10(np.abs(h))
    return db


def save_bode_case(case: BodeCase, out_dir: Path) -> Path:
    """Draw one Bode case (magnitude and phase, exact vs approximation).

    Parameters
    ----------
    case : BodeCase
        The case (:func:`~veloce_mj.fractional.studies.thesis_bode_cases`).
    out_dir : Path
        The folder; the figure is ``out_dir/<case name>.png``.

    Returns
    -------
    Path
        The PNG path.
    """
    w = case.omega
    fig, ax_m, ax_p = _two_panels()
    for k, curve in enumerate(case.curves):
        a = curve.approximation
        color = f"C{k}"
        h = a.frequency_response(w)
        e = a.exact_response(w)
        ax_m.semilogx(w, _db(h), color=color, label=f"{curve.label} ({a.n_sections} poles)")
        ax_m.semilogx(w, _db(e), color=color, ls="--", lw=1.0)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(h))), color=color)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(e))), color=color, ls="--", lw=1.0)
        ax_m.axvline(a.omega_max, color=color, ls=":", lw=0.8)
    if case.extra is not None:
        label, fn = case.extra
        h = fn(w)
        ax_m.semilogx(w, _db(h), color="k", lw=1.2, label=label)
        ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(h))), color="k", lw=1.2)
    ax_m.plot([], [], color="0.4", ls="--", lw=1.0, label="exact fractional")
    ax_m.set_ylabel("magnitude (dB)")
    ax_p.set_ylabel("phase (deg)")
    ax_p.set_xlabel("omega (rad/s)")
    ax_m.set_title(case.title, fontsize=10)
    ax_m.legend(fontsize=8)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    out = Path(out_dir) / f"{case.name}.png"
    fig.savefig(out, dpi=_DPI, pil_kwargs=_PNG)
    return out


def save_step_figure(studies: list[StepStudy], beta: float, path: Path) -> Path:
    """Step responses (log-log) and their relative errors against ``t^beta/Gamma(1+beta)``.

    Parameters
    ----------
    studies : list of StepStudy
        One study per sampling period (:func:`~veloce_mj.fractional.studies.integrator_step_study`).
    beta : float
        The order (the reference curve's label and the title).
    path : Path
        The PNG to write.

    Returns
    -------
    Path
        ``path``.
    """
    fig, ax_y, ax_e = _two_panels()
    for k, st in enumerate(studies):
        m = st.t > 0
        ax_y.loglog(
            st.t[m],
            st.y[m],
            color=f"C{k}",
            label=f"ZOH Charef, dt = {st.dt:g} s ({st.n_sections} poles)",
        )
        mm = st.t >= st.t_min * (1.0 - 1e-12)
        ax_e.semilogx(
            st.t[mm],
            100.0 * (st.y[mm] / st.reference[mm] - 1.0),
            color=f"C{k}",
            label=f"dt = {st.dt:g} s: max {100.0 * st.max_rel_error:.3f} %",
        )
    st = studies[0]
    m = st.t > 0
    ax_y.loglog(st.t[m], st.reference[m], "k--", lw=1.0, label=f"t^{beta:g}/Gamma(1+{beta:g})")
    ax_y.set_ylabel("step response")
    ax_e.set_ylabel("relative error (%)")
    ax_e.set_xlabel("t (s)")
    ax_y.set_title(f"Fractional integrator 1/s^{beta:g}: step response", fontsize=10)
    for ax in (ax_y, ax_e):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.savefig(path, dpi=_DPI, pil_kwargs=_PNG)
    return Path(path)
