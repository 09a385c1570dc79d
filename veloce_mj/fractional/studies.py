"""Reproducible studies behind the thesis' chapter-4 figures and the step-response check.

No plotting here (see :mod:`veloce_mj.fractional.plots`): each function returns the data a
figure or a test needs.

Bode cases (thesis Table 4.1, Figs 4.2-4.4, Fig 6.8). Where the thesis is silent the values are
assumptions, listed here:

* Fig 4.2 (varying ``omega_max``) and Fig 4.3 (varying ``y``) use the first-order system of
  Table 4.1, ``1/(1 + s/100)^beta``, with ``beta = 0.5`` (assumed; the thesis does not say
  which beta), ``omega_max in {1e3, 1e4, 1e5}`` rad/s at y = 1 dB, and ``y in {0.5, 1, 3}`` dB
  at ``omega_max = 1e5`` rad/s.
* Fig 4.4 varies ``beta in {0.25, 0.5, 0.75}`` for (a) the first-order system (y = 1 dB,
  ``omega_max = 1e5``), (b) the second-order system ``1/(s^2/1e4 + 2 (0.9/100) s + 1)^beta``
  (``omega_n = 100`` rad/s, ``xi = 0.9``, y = 1 dB, ``omega_max = 1e6``) and (c) the integrator
  (y = 1 dB, ``omega_max = 1e6``, ``omega_min = 1e-2`` rad/s assumed: Table 4.1 gives none).
* Fig 6.8: the FO low-pass filter ``1/(1 + s/37)^0.55`` (eq 6.14, section 6.1.3) against the IO
  filter ``50/(s + 50)``; the Charef approximation uses y = 1 dB and ``omega_max = 3000`` rad/s
  (assumed: the largest round value that a 1 ms control period admits, ``pi/dt = 3141``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import FractionalError
from veloce_mj.fractional.approximation import ComplexArray, FloatArray, ZPKApproximation
from veloce_mj.fractional.charef import (
    charef_first_order,
    charef_integrator,
    charef_second_order,
)
from veloce_mj.fractional.filter import FractionalFilter

__all__ = ["BodeCase", "BodeCurve", "StepStudy", "integrator_step_study", "thesis_bode_cases"]

#: Assumed order of Figs 4.2-4.3.
FIG42_BETA = 0.5
#: Assumed lower band edge of the Fig 4.4(c) integrator, rad/s.
FIG44_OMEGA_MIN = 1e-2
#: FO low-pass filter of section 6.1.3: corner (rad/s), order, IO corner (rad/s).
FO_FILTER = {"omega_c": 37.0, "beta": 0.55, "io_omega_c": 50.0}
#: Assumed Charef design of the FO low-pass filter: y (dB), omega_max (rad/s).
FO_FILTER_DESIGN = {"y_db": 1.0, "omega_max": 3000.0}


@dataclass(frozen=True)
class BodeCurve:
    """One approximation with its label (exact response drawn from the approximation)."""

    label: str
    approximation: ZPKApproximation


@dataclass(frozen=True)
class BodeCase:
    """One figure: curves, frequency grid (rad/s), and an optional extra reference.

    ``extra`` is a ``(label, callable omega -> complex)`` pair (the IO filter of Fig 6.8).
    """

    name: str
    title: str
    curves: tuple[BodeCurve, ...]
    omega: FloatArray
    extra: tuple[str, Callable[[npt.ArrayLike], ComplexArray]] | None = None


def _grid(lo: float, hi: float, n: int = 800) -> FloatArray:
    """``n`` log-spaced frequencies from ``lo`` to ``hi``, rad/s."""
    return np.logspace(math.log10(lo), math.log10(hi), n)


def thesis_bode_cases() -> list[BodeCase]:
    """The Bode figures of Table 4.1 / Figs 4.2-4.4 and Fig 6.8 (module docstring)."""
    cases = []
    b = FIG42_BETA
    cases.append(
        BodeCase(
            "fig4_2_omega_max",
            f"Fig 4.2: 1/(1+s/100)^{b:g}, y = 1 dB, varying omega_max",
            tuple(
                BodeCurve(f"omega_max = {wm:g} rad/s", charef_first_order(b, 100.0, 1.0, wm))
                for wm in (1e3, 1e4, 1e5)
            ),
            _grid(1e-1, 1e7),
        )
    )
    cases.append(
        BodeCase(
            "fig4_3_y",
            f"Fig 4.3: 1/(1+s/100)^{b:g}, omega_max = 1e5 rad/s, varying y",
            tuple(
                BodeCurve(f"y = {y:g} dB", charef_first_order(b, 100.0, y, 1e5))
                for y in (0.5, 1.0, 3.0)
            ),
            _grid(1e-1, 1e7),
        )
    )
    betas = (0.25, 0.5, 0.75)
    cases.append(
        BodeCase(
            "fig4_4a_first_order",
            "Fig 4.4(a): 1/(1+s/100)^beta, y = 1 dB, omega_max = 1e5 rad/s",
            tuple(
                BodeCurve(f"beta = {x:g}", charef_first_order(x, 100.0, 1.0, 1e5)) for x in betas
            ),
            _grid(1e-1, 1e7),
        )
    )
    cases.append(
        BodeCase(
            "fig4_4b_second_order",
            "Fig 4.4(b): 1/(s^2/1e4 + 2(0.9/100)s + 1)^beta, y = 1 dB, omega_max = 1e6 rad/s",
            tuple(
                BodeCurve(f"beta = {x:g}", charef_second_order(x, 100.0, 0.9, 1.0, 1e6))
                for x in betas
            ),
            _grid(1e-1, 1e8),
        )
    )
    cases.append(
        BodeCase(
            "fig4_4c_integrator",
            f"Fig 4.4(c): 1/s^beta, y = 1 dB, band [{FIG44_OMEGA_MIN:g}, 1e6] rad/s",
            tuple(
                BodeCurve(f"beta = {x:g}", charef_integrator(x, 1.0, FIG44_OMEGA_MIN, 1e6))
                for x in betas
            ),
            _grid(1e-4, 1e8),
        )
    )
    wc, beta, wio = FO_FILTER["omega_c"], FO_FILTER["beta"], FO_FILTER["io_omega_c"]
    fo = charef_first_order(beta, wc, FO_FILTER_DESIGN["y_db"], FO_FILTER_DESIGN["omega_max"])
    cases.append(
        BodeCase(
            "fig6_8_fo_filter",
            f"Fig 6.8: FO filter 1/(1+s/{wc:g})^{beta:g} vs IO filter {wio:g}/(s+{wio:g})",
            (BodeCurve(f"FO, Charef y = 1 dB, omega_max = {FO_FILTER_DESIGN['omega_max']:g}", fo),),
            _grid(1e-1, 1e5),
            extra=(f"IO {wio:g}/(s+{wio:g})", lambda w: wio / (1j * np.asarray(w) + wio)),
        )
    )
    return cases


@dataclass(frozen=True)
class StepStudy:
    """Step response of the discretized integrator against ``t^beta / Gamma(1 + beta)``.

    Attributes
    ----------
    dt : float
        Sampling period, s.
    t : ndarray
        Sample times, s, (n,).
    y : ndarray
        Filter output, (n,).
    reference : ndarray
        ``t^beta / Gamma(1 + beta)``, (n,).
    t_min : float
        Start of the window of the error, s.
    max_rel_error : float
        Max |y/ref - 1| over ``t >= t_min`` (dimensionless).
    t_at_max : float
        Time of that maximum, s.
    n_sections : int
        Sections of the approximation.
    """

    dt: float
    t: FloatArray
    y: FloatArray
    reference: FloatArray
    t_min: float
    max_rel_error: float
    t_at_max: float
    n_sections: int


#: Most samples a step study computes (t_end / dt + 1).
MAX_STEP_SAMPLES = 10_000_000


def integrator_step_study(
    beta: float,
    y_db: float,
    omega_min: float,
    omega_max: float,
    dt: float,
    t_end: float = 10.0,
    t_min: float = 0.01,
    *,
    backend: str = "auto",
) -> StepStudy:
    """Unit step through the ZOH-discretized Charef integrator, against the exact response.

    Parameters
    ----------
    beta, y_db, omega_min, omega_max : float
        As :func:`~veloce_mj.fractional.charef_integrator`.
    dt : float
        Sampling period, s.
    t_end : float, optional
        End of the run, s.
    t_min : float, optional
        The error is taken over ``[t_min, t_end]``, s.
    backend : str, optional
        Filter backend.

    Returns
    -------
    StepStudy
        :class:`StepStudy`.

    Raises
    ------
    FractionalError
        Invalid design, dt, or time window.
    """
    if not (math.isfinite(t_end) and math.isfinite(t_min) and 0.0 < t_min <= t_end):
        raise FractionalError(
            f"need 0 < t_min <= t_end, got t_min = {t_min!r} s, t_end = {t_end!r} s"
        )
    approx = charef_integrator(beta, y_db, omega_min, omega_max)
    filt = FractionalFilter(approx, dt, 1, backend=backend)
    n = int(round(t_end / dt)) + 1
    if n > MAX_STEP_SAMPLES:  # refuse before allocating: ~6 arrays of n doubles
        raise FractionalError(
            f"t_end = {t_end:g} s at dt = {dt:g} s is {n:.3g} samples, more than "
            f"{MAX_STEP_SAMPLES:.0e} (~{6 * 8 * MAX_STEP_SAMPLES / 2**30:.1f} GiB of arrays): "
            f"shorten t_end or raise dt"
        )
    t = np.arange(n, dtype=float) * dt
    y = filt.run(np.ones(n))
    ref = t**approx.beta / math.gamma(1.0 + approx.beta)
    mask = t >= t_min * (1.0 - 1e-12)
    rel = np.abs(y[mask] / ref[mask] - 1.0)
    i = int(np.argmax(rel))
    return StepStudy(
        dt=filt.dt,
        t=t,
        y=y,
        reference=ref,
        t_min=t_min,
        max_rel_error=float(rel[i]),
        t_at_max=float(t[mask][i]),
        n_sections=approx.n_sections,
    )
