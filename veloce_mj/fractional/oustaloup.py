r"""Oustaloup's recursive approximation of the fractional integrator, for cross-checks.

An approximation independent of Charef's (not in the thesis, which only names the CRONE method
in chapter 4 section 2): Oustaloup, Levron, Mathieu and Nanot, "Frequency-band complex
noninteger differentiator: characterization and synthesis", IEEE TCAS-I 47 (2000), in the
form used by Xue and Chen (FOMCON's ``oustapp``). For ``s^gamma`` on ``[omega_b, omega_h]``
(rad/s) with ``order`` = N pole-zero pairs::

    G(s) = K prod_{k=1}^{N} (s + omega'_k) / (s + omega_k),      K = omega_h^gamma
    omega'_k = omega_b omega_u^((2k - 1 - gamma) / N)          (zeros)
    omega_k  = omega_b omega_u^((2k - 1 + gamma) / N)          (poles)
    omega_u  = sqrt(omega_h / omega_b)

Here ``gamma = -beta``: the approximation of ``1/s^beta``. All corners lie inside the band
(geometric, ``(omega_h/omega_b)^(1/N)`` apart), the function is biproper (direct feedthrough
``K``) and its DC gain is ``K prod omega'_k / omega_k = omega_b^-beta``, its high-frequency gain
``omega_h^-beta``: unlike Charef's it flattens *at both ends*. Its accuracy is claimed on the
inner band ``[10 omega_b, omega_h / 10]`` (the edge decades are its transitions), which is the
``band`` attribute; ``omega_max = omega_h`` for the sampling rule.

Only the corner formula is written by hand (it is four lines); evaluation and discretization
reuse :mod:`.approximation` and :mod:`.discretize`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.fractional.approximation import ComplexArray, ZPKApproximation
from veloce_mj.fractional.validation import (
    BandError,
    FractionalOrderError,
    check_band,
    check_count,
    check_order,
)

__all__ = ["OustaloupIntegrator", "oustaloup"]

#: Decades at each band edge excluded from the accuracy claim.
EDGE_DECADES = 1.0


@dataclass(frozen=True, eq=False, repr=False)
class OustaloupIntegrator(ZPKApproximation):
    """Oustaloup approximation of ``1/s^beta`` (module docstring).

    Besides :class:`~veloce_mj.fractional.approximation.ZPKApproximation`'s attributes:

    Attributes
    ----------
    omega_min : float
        Lower band edge omega_b, rad/s.
    order : int
        Number N of pole-zero pairs.
    """

    omega_min: float
    order: int

    def exact_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """``1 / (j omega)^beta``."""
        w = np.asarray(omega, dtype=float)
        h: ComplexArray = (1j * w) ** (-self.beta)
        return h


def oustaloup(beta: float, omega_min: float, omega_max: float, order: int) -> OustaloupIntegrator:
    """Oustaloup approximation of the fractional integrator ``1/s^beta``.

    Parameters
    ----------
    beta : float
        Order, 0 < beta < 1.
    omega_min : float
        Lower band edge omega_b, rad/s (> 0).
    omega_max : float
        Upper band edge omega_h, rad/s (> 100 omega_min, so that the inner band
        ``[10 omega_b, omega_h / 10]`` is not empty).
    order : int
        Number N of pole-zero pairs (integer >= 1); about two per decade gives
        0.1 dB and 1 deg over the inner band.

    Returns
    -------
    OustaloupIntegrator
        :class:`OustaloupIntegrator` with ``band = (10 omega_min, omega_max / 10)``.

    Raises
    ------
    FractionalOrderError
        Beta outside (0, 1) or order not an integer >= 1.
    BandError
        Invalid band.
    """
    b = check_order(beta)
    lo, hi = check_band(omega_min, omega_max)
    n = check_count(order, "order", FractionalOrderError)
    edge = 10.0**EDGE_DECADES
    if hi <= lo * edge * edge:
        raise BandError(
            f"band too narrow for Oustaloup: omega_max = {hi:g} rad/s must be > "
            f"100 omega_min = {lo * edge * edge:g} rad/s"
        )
    gamma = -b
    k = np.arange(1, n + 1)
    log_u = 0.5 * (math.log(hi) - math.log(lo))
    zero_f = np.exp(math.log(lo) + log_u * (2 * k - 1 - gamma) / n)
    pole_f = np.exp(math.log(lo) + log_u * (2 * k - 1 + gamma) / n)
    return OustaloupIntegrator(
        zeros=-zero_f.astype(complex),
        poles=-pole_f.astype(complex),
        gain=hi**gamma,
        beta=b,
        omega_max=hi,
        band=(lo * edge, hi / edge),
        omega_min=lo,
        order=n,
    )
