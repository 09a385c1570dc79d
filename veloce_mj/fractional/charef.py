r"""Charef's singularity-function approximations (thesis chapter 4, section 4).

All frequencies are in rad/s, the approximation error ``y`` in dB, the order ``beta`` is
dimensionless in (0, 1).

Fractional pole (thesis eqs 4.6-4.8, 4.10-4.11)
------------------------------------------------
``1 / (1 + s/p_T)^beta`` is approximated on ``[0, omega_max]`` by the rational function

    prod_{i=0}^{N-1} (1 + s/z_i) / prod_{i=0}^{N} (1 + s/p_i)        (eq 4.11: N zeros, N+1 poles)

    a = 10^(y / (10 (1 - beta))),  b = 10^(y / (10 beta))             (eq 4.7)
    p_0 = p_T sqrt(b),  p_i = (ab)^i p_0,  z_i = a p_i                 (eqs 4.6, 4.8)

so that the straight-line Bode asymptote of the rational function zigzags within +-y dB of the
fractional slope -20 beta dB/dec. The number of pairs is **Charef's original**

    N = floor( ln(omega_max / p_0) / ln(ab) ) + 1                      (thesis eq 4.9, corrected)

(also FOMCON's ``chapp.m``): every pole below ``omega_max`` gets its zero and the sequence closes
with the first pole above ``omega_max``. The thesis prints ``N = ceil(1 + ln(omega_max/p_0) /
ln(ab))``, which is one pair more (except when the ratio is an integer). Why Charef's: the thesis'
own rule places the band of interest two decades below ``omega_max`` (text after eq 4.5) and
with Charef's N the magnitude error is already within ``y`` over ``[0, omega_max / 10]`` and
the phase error below 1.5 deg up to ``omega_max / 100`` (tests/test_fractional.py); the extra pair
only moves the roll-off above ``omega_max``, i.e. it costs one more state for frequencies outside
the design band, and in a sampled filter it is one more pole above Nyquist. The thesis' count
stays available with ``n_rule="thesis"`` for comparison.

Fractional integrator (thesis eqs 4.3-4.5)
------------------------------------------
``1/s^beta`` is approximated on ``[omega_min, omega_max]`` by ``K_I / (1 + s/omega_c)^beta``
(eq 4.4) and that fractional pole by the rational function above with ``p_T = omega_c``. The gain
convention is that of eq 4.4: for ``omega >> omega_c``, ``K_I / (s/omega_c)^beta = 1/s^beta``, so
``K_I = omega_c^-beta`` (units s^-beta) and inside the band ``|H(j omega)|`` matches
``omega^-beta``. The corner is

    omega_c = omega_min sqrt(10^(y / (10 beta)) - 1)                   (thesis, corrected)

the frequency at which ``|K_I / (1 + j omega/omega_c)^beta|`` is exactly ``y`` dB below
``omega^-beta`` at ``omega = omega_min`` (the thesis prints ``sqrt(10^(y/10) - 1)``, which has
neither a frequency nor ``beta`` in it). The approximation therefore has a finite DC gain
``K_I``: as an integrator it levels off for ``t >~ 1/omega_c``; choose ``omega_min`` well below
1/(run length) (``omega_min <= 1e-3`` rad/s for a 10 s run keeps the beta = 0.8 step response
within 0.5 % of ``t^beta / Gamma(1 + beta)``). The phase reaches ``-beta 90 deg`` only for
``omega >> omega_c``: its error against ``1/s^beta`` is ``beta atan(omega_c/omega)`` (the
corner's, 24 deg at ``omega_min`` for beta = 0.8, y = 1 dB) plus the rational ripple.
As beta -> 1 the fractional target tends to ``1/(s + omega_c)``, but the rational function
tends to ``10^(y/20) / s`` inside the band (within y, not exact): its first pole sits y dB above
the asymptote and ``a -> inf`` leaves no zero in the band to bring the zigzag back (tested;
Oustaloup's approximation tends to 1/s exactly).

Corners more than 6 decades above ``omega_max`` are dropped with all that follow (a pair, or the
closing pole, that far up is 1 within y on the design range); this only happens for an order
within ~0.02 of 0 or 1, where those corners would otherwise overflow.

Fractional second-order system (thesis eqs 4.12-4.17)
-----------------------------------------------------
``G(s) = 1 / ((s/omega_n)^2 + 2 xi s/omega_n + 1)^beta`` (eq 4.12). With ``alpha = xi^beta``
the thesis splits it into an integer quadratic and a fractional first-order factor with the same
DC gain, the same high-frequency asymptote ``(s/omega_n)^(-2 beta)`` and the same magnitude
``(2 xi)^-beta`` at ``omega_n``:

* case 1, ``0 < beta < 0.5``, ``eta = 1 - 2 beta`` (eq 4.13, corrected: the printed
  ``(s/omega_{n+1})^eta`` is garbled, read ``(1 + s/omega_n)^eta``)::

      G(s) ~ (1 + s/omega_n) (1 + s/omega_n)^eta / ((s/omega_n)^2 + 2 alpha s/omega_n + 1)

  The fractional *zero* ``(1 + s/omega_n)^eta`` is approximated by zeros
  ``z_i = (ab)^i z_1`` and poles ``p_i = a z_i`` (eq 4.15), ``z_1 = omega_n sqrt(b)``,
  ``a = 10^(y/(10(1 - eta)))``, ``b = 10^(y/(10 eta))`` (eq 4.16; its ``eta = log a / log(ab)``
  is an identity, not a definition, so eta is taken from eq 4.13). Count (eq 4.14, corrected:
  the thesis pairs N-1 zeros with N poles): the same N formula as above with ``p_0 -> z_1``, i.e.
  every zero below ``omega_max`` with its pole, N zeros and N poles, so that the whole
  approximation stays strictly proper (roll-off -20 dB/dec above the last pole).
* case 2, ``0.5 < beta < 1``, ``eta = 2 beta - 1`` (eq 4.17, corrected likewise)::

      G(s) ~ (1 + s/omega_n) / (((s/omega_n)^2 + 2 alpha s/omega_n + 1) (1 + s/omega_n)^eta)

  The fractional pole ``(1 + s/omega_n)^-eta`` is the first-order approximation above with
  ``p_T = omega_n`` and order eta (eqs 4.15-4.16 with ``z_1 -> p_1``): N zeros, N+1 poles.
* ``beta = 0.5`` (covered by neither case in the thesis): both cases tend to ``eta = 0``, where
  the fractional factor is 1 and needs no singularity (``b -> inf`` pushes ``z_1`` beyond any
  ``omega_max``). The approximation is the rational ``(1 + s/omega_n) / ((s/omega_n)^2 +
  2 sqrt(xi) s/omega_n + 1)``, the continuous limit of both cases; near 0.5 the cases produce
  few or no sections for the same reason.

The split itself is an approximation independent of ``y``: it is exact at DC, at ``omega_n``,
asymptotically and for ``xi = 1``, and its error elsewhere grows as ``xi`` moves away from 1.
Its own worst error over frequency (for beta in {0.25, ..., 0.8}) is 0.006 dB / 0.02 deg for
the thesis' ``xi = 0.9``, 0.26 dB / 0.8 deg for ``xi = 0.5`` or 2, 0.74 dB / 2.5 deg for
``xi = 0.3`` and 2.4 dB / 7.8 deg for ``xi = 0.1``. It is computed for every design and
stored as :attr:`CharefSecondOrder.split_error_db`: the magnitude claim is ``y +
split_error_db``. For ``xi = 1`` the quadratic's double root cancels against the
``(1 + s/omega_n)`` zero.

Accuracy (tested for beta in {0.25, 0.5, 0.55, 0.75, 0.8})
----------------------------------------------------------
* Magnitude within ``y`` dB of :meth:`exact_response` over ``band`` (the integrator from
  ``omega_min``, the systems from DC, both up to ``omega_max / 10``), for y in {0.5, 1, 2} dB
  and any ``omega_max`` (the second-order system: within ``y + split_error_db``). At
  ``omega_min`` the integrator's error is the corner's ``y`` less the ripple.
* Phase, y = 1 dB, against the fractional target (for the integrator
  ``K_I / (1 + s/omega_c)^beta``; against ``1/s^beta`` add ``beta atan(omega_c/omega)``):
  within 5 deg over ``band`` (the largest errors sit in its top decade: 2.8 deg for the Table
  4.1 systems) and within 1.5 deg up to ``omega_max / 100``, the thesis' band of interest.

Only the pole-zero formulas are written by hand (no library implements Charef's method); the
ZPK evaluation is in :mod:`.approximation`, the discretization in :mod:`.discretize`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.fractional.approximation import ComplexArray, ZPKApproximation, gain_for_dc
from veloce_mj.fractional.validation import (
    BandError,
    FractionalOrderError,
    SystemParameterError,
    ToleranceError,
    check_band,
    check_order,
    check_positive,
    check_tolerance,
)

__all__ = [
    "CharefFirstOrder",
    "CharefIntegrator",
    "CharefSecondOrder",
    "charef_first_order",
    "charef_integrator",
    "charef_pairs",
    "charef_second_order",
]

#: Fraction of ``omega_max`` up to which the accuracy claims hold (upper edge of ``band``).
BAND_TOP_FRACTION = 0.1

_N_RULES = ("charef", "thesis")

#: Corners more than this many decades above ``omega_max`` are dropped (see charef_pairs).
_DROP_DECADES = 6.0


#: Most pole-zero pairs a design may take: the filters of the shipped scenarios have tens;
#: a thousand already costs a 2,000-state filter per joint per control tick.
MAX_PAIRS = 1000


def _count(n: int) -> str:
    """A count for a message: digits grouped, three significant digits when huge."""
    return f"{n:,}" if n < 10**9 else f"{n:.3g}"


def _n_pairs(log_ratio: float, log_ab: float, n_rule: str) -> int:
    """Number of pole-zero pairs from ``ln(omega_max / first corner)`` and ``ln(ab)``."""
    k = log_ratio / log_ab
    if n_rule == "charef":
        n = math.floor(k) + 1
    elif n_rule == "thesis":
        n = math.ceil(1.0 + k)
    else:
        raise FractionalOrderError(f"n_rule must be one of {_N_RULES}, got {n_rule!r}")
    return max(int(n), 0)


def charef_pairs(
    order: float,
    corner: float,
    y_db: float,
    omega_max: float,
    *,
    first: str = "pole",
    n_rule: str = "charef",
) -> tuple[np.ndarray, np.ndarray]:
    """Corner frequencies of Charef's approximation of ``(1 + s/corner)^(-order)`` or ``^(+order)``.

    Parameters
    ----------
    order : float
        Fractional order in (0, 1) of the factor (beta, or eta for eq 4.12).
    corner : float
        Corner frequency p_T (or omega_c, omega_n), rad/s.
    y_db : float
        Approximation error y, dB.
    omega_max : float
        Upper design frequency, rad/s.
    first : str, optional
        ``"pole"`` for the fractional pole ``1/(1 + s/corner)^order`` (eqs 4.6-4.8):
        N+1 poles ``p_i = (ab)^i corner sqrt(b)`` and N zeros ``z_i = a p_i``;
        ``"zero"`` for the fractional zero ``(1 + s/corner)^order`` (eq 4.15): N zeros
        ``z_i = (ab)^i corner sqrt(b)`` and N poles ``p_i = a z_i``.
    n_rule : str, optional
        ``"charef"`` (default, Charef's original N) or ``"thesis"`` (eq 4.9 as printed).

    Returns
    -------
    pole_freqs, zero_freqs : ndarray
        Positive corner frequencies (rad/s) in increasing order, the s-plane roots being
        their negatives.
    """
    log_a = y_db / (10.0 * (1.0 - order)) * math.log(10.0)
    log_b = y_db / (10.0 * order) * math.log(10.0)
    log_ab = log_a + log_b
    log_first = math.log(corner) + 0.5 * log_b
    n = _n_pairs(math.log(omega_max) - log_first, log_ab, n_rule)
    if n > MAX_PAIRS:  # before any allocation: y -> 0 needs ln(range) / ln(ab) -> inf pairs
        raise ToleranceError(
            f"y = {y_db:g} dB needs {_count(n)} pole-zero pairs over the band: more than "
            f"{MAX_PAIRS:,} (a larger y, or a narrower band)"
        )
    # ln of every corner in order: first, second (= first * a), first * ab, ...
    idx = np.arange(n + (1 if first == "pole" else 0))
    log_firsts = log_first + log_ab * idx
    log_seconds = log_firsts[:n] + log_a
    # Drop corners beyond _DROP_DECADES above omega_max together with all that follow: the
    # pair (or the lone closing pole) is 1 within y over [0, omega_max] and such corners only
    # appear for an order within ~1e-2 of 0 or 1, where they would overflow.
    limit = math.log(omega_max) + _DROP_DECADES * math.log(10.0)
    seq = np.empty(log_firsts.size + log_seconds.size)
    seq[0::2] = log_firsts
    seq[1::2] = log_seconds
    beyond = np.nonzero(seq > limit)[0]
    if beyond.size:
        keep = int(beyond[0])
        n_first = (keep + 1) // 2
        n_second = keep // 2
        if first == "pole" and keep % 2 == 0 and keep > 0:
            # a pole-first sequence must close with a pole: drop the zero before it too
            n_second -= 1
            n_first = n_second + 1
        log_firsts = log_firsts[:n_first]
        log_seconds = log_seconds[:n_second]
    if first == "pole":
        poles, zeros = np.exp(log_firsts), np.exp(log_seconds)
    elif first == "zero":
        zeros, poles = np.exp(log_firsts), np.exp(log_seconds)
        if zeros.size > poles.size:
            zeros = zeros[: poles.size]
    else:
        raise ValueError(f"first must be 'pole' or 'zero', got {first!r}")
    return poles, zeros


def _check_n_rule(n_rule: str) -> str:
    if n_rule not in _N_RULES:
        raise FractionalOrderError(f"n_rule must be one of {_N_RULES}, got {n_rule!r}")
    return n_rule


@dataclass(frozen=True, eq=False, repr=False)
class CharefIntegrator(ZPKApproximation):
    """Charef approximation of the fractional integrator ``1/s^beta`` (thesis eqs 4.3-4.9).

    Besides :class:`~veloce_mj.fractional.approximation.ZPKApproximation`'s attributes:

    Attributes
    ----------
    y_db : float
        Design error y, dB.
    omega_min : float
        Lower band edge, rad/s.
    omega_c : float
        Corner of eq 4.4, rad/s (corrected formula, module docstring).
    k_i : float
        K_I = omega_c^-beta, the DC gain, s^-beta.
    n_pairs : int
        Charef's N (N zeros, N+1 poles).
    """

    y_db: float
    omega_min: float
    omega_c: float
    k_i: float
    n_pairs: int

    def exact_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """``1 / (j omega)^beta``, the operator approximated (phase -beta 90 deg)."""
        w = np.asarray(omega, dtype=float)
        h: ComplexArray = (1j * w) ** (-self.beta)
        return h

    def fractional_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """``K_I / (1 + j omega/omega_c)^beta`` (eq 4.4), the function the rational one fits."""
        w = np.asarray(omega, dtype=float)
        h: ComplexArray = self.k_i * (1.0 + 1j * w / self.omega_c) ** (-self.beta)
        return h


@dataclass(frozen=True, eq=False, repr=False)
class CharefFirstOrder(ZPKApproximation):
    """Charef approximation of ``1 / (1 + s/p_t)^beta`` (thesis eqs 4.10-4.11).

    Besides :class:`~veloce_mj.fractional.approximation.ZPKApproximation`'s attributes:

    Attributes
    ----------
    p_t : float
        Corner frequency, rad/s (1/p_t is the time constant).
    y_db : float
        Design error y, dB.
    n_pairs : int
        Charef's N (N zeros, N+1 poles).
    """

    p_t: float
    y_db: float
    n_pairs: int

    def exact_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """``1 / (1 + j omega/p_t)^beta`` (principal branch)."""
        w = np.asarray(omega, dtype=float)
        h: ComplexArray = (1.0 + 1j * w / self.p_t) ** (-self.beta)
        return h


@dataclass(frozen=True, eq=False, repr=False)
class CharefSecondOrder(ZPKApproximation):
    """Charef approximation of ``1 / ((s/omega_n)^2 + 2 xi s/omega_n + 1)^beta`` (eq 4.12).

    Attributes
    ----------
    omega_n : float
        Natural frequency, rad/s (besides the base class' attributes).
    xi : float
        Damping ratio (> 0).
    y_db : float
        Design error y, dB.
    eta : float
        Order of the fractional factor (1 - 2 beta, 2 beta - 1, or 0 at beta = 0.5).
    case : int
        1 (beta < 0.5, fractional zero), 2 (beta > 0.5, fractional pole) or 0 (beta = 0.5).
    alpha : float
        xi^beta, damping of the integer quadratic.
    n_pairs : int
        N of the fractional factor.
    split_error_db : float
        Worst magnitude error (dB) of the thesis' split of eq 4.12 into a
        quadratic and a fractional first-order factor, before any rational approximation
        (module docstring); 0 for xi = 1.
    """

    omega_n: float
    xi: float
    y_db: float
    eta: float
    case: int
    alpha: float
    n_pairs: int
    split_error_db: float

    def exact_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """``1 / ((j omega/omega_n)^2 + 2 xi j omega/omega_n + 1)^beta`` (principal branch).

        For xi > 0 the base has a positive imaginary part at every omega > 0, so its principal
        argument runs continuously from 0 to pi and the phase from 0 to -beta 180 deg.
        """
        x = np.asarray(omega, dtype=float) / self.omega_n
        base: ComplexArray = 1.0 - x**2 + 2j * self.xi * x
        h: ComplexArray = base ** (-self.beta)
        return h


def charef_integrator(
    beta: float, y_db: float, omega_min: float, omega_max: float, *, n_rule: str = "charef"
) -> CharefIntegrator:
    """Charef approximation of ``1/s^beta`` over ``[omega_min, omega_max]``.

    Parameters
    ----------
    beta : float
        Order, 0 < beta < 1.
    y_db : float
        Approximation error y, dB (> 0); also the corner's error at ``omega_min``.
    omega_min : float
        Lower band edge, rad/s (> 0); ``omega_c = omega_min sqrt(10^(y/(10 beta)) - 1)``.
    omega_max : float
        Upper design frequency, rad/s (>= 10 omega_min).
    n_rule : str, optional
        ``"charef"`` (default) or ``"thesis"``, see the module docstring.

    Returns
    -------
    CharefIntegrator
        :class:`CharefIntegrator` with ``band = (omega_min, omega_max / 10)``: over it the
        magnitude is within ``y_db`` of ``omega^-beta``.

    Raises
    ------
    FractionalOrderError, ToleranceError, BandError
        Invalid beta, y or band.
    """
    b = check_order(beta)
    y = check_tolerance(y_db)
    lo, hi = check_band(omega_min, omega_max)
    _check_n_rule(n_rule)
    if hi < lo / BAND_TOP_FRACTION:
        raise BandError(
            f"band too narrow: omega_max = {hi:g} rad/s must be >= 10 omega_min = "
            f"{lo / BAND_TOP_FRACTION:g} rad/s (the top decade below omega_max is the "
            f"approximation's roll-off)"
        )
    exponent = y / (10.0 * b) * math.log(10.0)
    # a small order puts the first corner omega_c = omega_min sqrt(10^(y / (10 beta)) - 1)
    # beyond any design frequency (beta = 1e-6 at 1 dB: 10^(1e5)): nothing left to design
    if exponent > 2.0 * math.log(hi / lo) + 1.0:
        raise BandError(
            f"order beta = {b:g} too small for y = {y:g} dB over [{lo:g}, {hi:g}] rad/s: "
            f"the first corner omega_min sqrt(10^(y / (10 beta)) - 1) lies beyond omega_max "
            f"(raise beta or y, or widen the band)"
        )
    omega_c = lo * math.sqrt(math.expm1(exponent))
    k_i = omega_c ** (-b)
    pole_f, zero_f = charef_pairs(b, omega_c, y, hi, first="pole", n_rule=n_rule)
    zeros, poles = -zero_f.astype(complex), -pole_f.astype(complex)
    return CharefIntegrator(
        zeros=zeros,
        poles=poles,
        gain=gain_for_dc(zeros, poles, k_i),
        beta=b,
        omega_max=hi,
        band=(lo, hi * BAND_TOP_FRACTION),
        y_db=y,
        omega_min=lo,
        omega_c=omega_c,
        k_i=k_i,
        n_pairs=zero_f.size,
    )


def charef_first_order(
    beta: float, p_t: float, y_db: float, omega_max: float, *, n_rule: str = "charef"
) -> CharefFirstOrder:
    """Charef approximation of ``1 / (1 + s/p_t)^beta`` (unit DC gain) up to ``omega_max``.

    Parameters
    ----------
    beta : float
        Order, 0 < beta < 1.
    p_t : float
        Corner frequency, rad/s (> 0).
    y_db : float
        Approximation error y, dB (> 0).
    omega_max : float
        Upper design frequency, rad/s (> p_t).
    n_rule : str, optional
        ``"charef"`` (default) or ``"thesis"``.

    Returns
    -------
    CharefFirstOrder
        :class:`CharefFirstOrder` with ``band = (0, omega_max / 10)``.

    Raises
    ------
    FractionalOrderError, ToleranceError, BandError
        Invalid beta, y, p_t or omega_max.
    """
    b = check_order(beta)
    y = check_tolerance(y_db)
    pt, hi = check_band(p_t, omega_max, low_name="p_t")
    _check_n_rule(n_rule)
    pole_f, zero_f = charef_pairs(b, pt, y, hi, first="pole", n_rule=n_rule)
    zeros, poles = -zero_f.astype(complex), -pole_f.astype(complex)
    return CharefFirstOrder(
        zeros=zeros,
        poles=poles,
        gain=gain_for_dc(zeros, poles, 1.0),
        beta=b,
        omega_max=hi,
        band=(0.0, hi * BAND_TOP_FRACTION),
        p_t=pt,
        y_db=y,
        n_pairs=zero_f.size,
    )


def charef_second_order(
    beta: float, omega_n: float, xi: float, y_db: float, omega_max: float, *, n_rule: str = "charef"
) -> CharefSecondOrder:
    """Charef approximation of ``1 / ((s/omega_n)^2 + 2 xi s/omega_n + 1)^beta`` (eq 4.12).

    Parameters
    ----------
    beta : float
        Order, 0 < beta < 1 (0.5 included, see the module docstring).
    omega_n : float
        Natural frequency, rad/s (> 0).
    xi : float
        Damping ratio (> 0).
    y_db : float
        Approximation error y of the fractional factor, dB (> 0).
    omega_max : float
        Upper design frequency, rad/s (> omega_n).
    n_rule : str, optional
        ``"charef"`` (default) or ``"thesis"``.

    Returns
    -------
    CharefSecondOrder
        :class:`CharefSecondOrder` (unit DC gain) with ``band = (0, omega_max / 10)``.

    Raises
    ------
    FractionalOrderError, ToleranceError, BandError, SystemParameterError
        Invalid beta, y, omega_n / omega_max, or xi.
    """
    b = check_order(beta)
    y = check_tolerance(y_db)
    wn, hi = check_band(omega_n, omega_max, low_name="omega_n")
    z = check_positive(xi, "damping ratio xi", SystemParameterError)
    _check_n_rule(n_rule)
    alpha = z**b
    # roots of s^2/wn^2 + 2 alpha s/wn + 1: wn (-alpha +- sqrt(alpha^2 - 1))
    disc = np.sqrt(complex(alpha * alpha - 1.0))
    quad = wn * np.array([-alpha + disc, -alpha - disc])
    # complex roots; Any dtype: numpy's stubs type float * array as float64
    zeros: list[npt.NDArray[Any]] = [np.array([-wn], dtype=complex)]
    poles: list[npt.NDArray[Any]] = [quad]
    if b < 0.5:
        case, eta = 1, 1.0 - 2.0 * b
        pole_f, zero_f = charef_pairs(eta, wn, y, hi, first="zero", n_rule=n_rule)
    elif b > 0.5:
        case, eta = 2, 2.0 * b - 1.0
        pole_f, zero_f = charef_pairs(eta, wn, y, hi, first="pole", n_rule=n_rule)
    else:
        case, eta = 0, 0.0
        pole_f, zero_f = np.empty(0), np.empty(0)
    zeros.append(-zero_f.astype(complex))
    poles.append(-pole_f.astype(complex))
    zeros_arr = np.concatenate(zeros)
    poles_arr = np.concatenate(poles)
    if abs(alpha - 1.0) <= 1e-12:  # xi = 1: (1 + s/wn) cancels one root of (1 + s/wn)^2
        zeros_arr = zeros_arr[1:]
        poles_arr = poles_arr[1:]
    return CharefSecondOrder(
        zeros=zeros_arr,
        poles=poles_arr,
        gain=gain_for_dc(zeros_arr, poles_arr, 1.0),
        beta=b,
        omega_max=hi,
        band=(0.0, hi * BAND_TOP_FRACTION),
        omega_n=wn,
        xi=z,
        y_db=y,
        eta=eta,
        case=case,
        alpha=alpha,
        n_pairs=zero_f.size,
        split_error_db=_split_error_db(b, z, alpha, case, eta),
    )


def _split_error_db(beta: float, xi: float, alpha: float, case: int, eta: float) -> float:
    """Worst |dB| error of the split (eqs 4.13/4.17) against eq 4.12, on x = omega/omega_n in
    [1e-3, 1e3] (outside, both sides agree asymptotically)."""
    s = 1j * np.logspace(-3.0, 3.0, 4001)
    exact = (1.0 + 2.0 * xi * s + s * s) ** (-beta)
    quad = 1.0 + 2.0 * alpha * s + s * s
    if case == 1:
        split = (1.0 + s) ** (1.0 + eta) / quad
    else:
        split = (1.0 + s) ** (1.0 - eta) / quad
    return float(np.max(np.abs(20.0 * np.log10(np.abs(split / exact)))))
