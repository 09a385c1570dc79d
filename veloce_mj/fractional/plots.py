"""Figures of the fractional toolkit: thesis Figs 4.2-4.4 and 6.8, integrator step response.

Rendering only; the data come from :mod:`.studies`. matplotlib is imported lazily with the
non-interactive Agg backend, so importing :mod:`veloce_mj.fractional` never needs it.
Magnitudes in dB, phases in degrees, frequencies in rad/s on log axes; the exact fractional
response is dashed, the rational approximation solid in the same colour.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import numpy as np
import numpy.typing as npt

from veloce_mj.fractional.studies import BodeCase, StepStudy

__all__ = ["save_bode_case", "save_step_figure"]


def _pyplot() -> ModuleType:
    """``matplotlib.pyplot`` on the non-interactive Agg backend."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _db(h: npt.NDArray[np.complex128]) -> npt.NDArray[np.float64]:
    """|h| in dB."""
    db: npt.NDArray[np.float64] = 20.0 * np.log10(np.abs(h))
    return db


def save_bode_case(case: BodeCase, out_dir: Path) -> Path:
    """Draw one Bode case (magnitude and phase, exact vs approximation) to ``out_dir/name.png``.

    Returns:
        The PNG path.
    """
    plt = _pyplot()
    w = case.omega
    fig, (ax_m, ax_p) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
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
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def save_step_figure(studies: list[StepStudy], beta: float, path: Path) -> Path:
    """Step responses (log-log) and their relative errors against ``t^beta/Gamma(1+beta)``."""
    plt = _pyplot()
    fig, (ax_y, ax_e) = plt.subplots(2, 1, sharex=True, figsize=(8, 7))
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
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
