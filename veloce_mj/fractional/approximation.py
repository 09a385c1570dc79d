"""Rational (zero-pole-gain) approximations of fractional-order operators: the shared base.

Every approximation in this package is a real, stable, proper rational transfer function in the
zero-pole-gain (ZPK) form used by :mod:`scipy.signal`::

    H(s) = gain * prod_j (s - zeros[j]) / prod_i (s - poles[i])

with ``zeros`` and ``poles`` the roots in the s-plane (rad/s; negative real parts, complex roots
in conjugate pairs) and ``gain`` the high-frequency coefficient k. Charef writes the same function
in the normalized form ``K prod (1 + s/z_i) / prod (1 + s/p_i)`` (thesis eqs 4.5, 4.11, 4.14)
with corner frequencies z_i, p_i > 0; :attr:`ZPKApproximation.dc_gain` gives that K-side view.

Frequency responses are evaluated by hand as ``exp(log k + sum log(s - z) - sum log(s - p))``
rather than with :func:`scipy.signal.freqs_zpk`: the direct products of freqs_zpk overflow for the
40-odd singularities up to 1e6-1e7 rad/s that a small ``y`` or a wide band produces
((1e7)^44 > 1.8e308), while the sum of logarithms stays finite. The two agree where freqs_zpk
does not overflow (tested).

Each concrete approximation (:mod:`.charef`, :mod:`.oustaloup`) adds its design parameters and
:meth:`~ZPKApproximation.exact_response`, the fractional-order target it approximates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["ZPKApproximation", "gain_for_dc", "log_response"]

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]
#: A complex128 array (s-plane roots, frequency responses).
ComplexArray = npt.NDArray[np.complex128]


def _frozen_array(values: npt.ArrayLike, dtype: npt.DTypeLike) -> npt.NDArray[Any]:
    """A read-only, flattened copy of ``values`` as ``dtype``."""
    arr = np.array(values, dtype=dtype).ravel()
    arr.setflags(write=False)
    return arr


def log_response(
    zeros: ComplexArray, poles: ComplexArray, gain: float, s: npt.ArrayLike
) -> ComplexArray:
    """Natural logarithm of ``gain * prod(s - zeros) / prod(s - poles)``, elementwise in ``s``.

    Parameters
    ----------
    zeros : ndarray
        s-plane zeros, rad/s, shape (nz,).
    poles : ndarray
        s-plane poles, rad/s, shape (np,).
    gain : float
        ZPK gain k (> 0 for every approximation here).
    s : array_like
        Complex frequencies, any shape.

    Returns
    -------
    ndarray
        Complex array of the shape of ``s``; its real part is ln|H|, its imaginary part the phase
        (rad) unwrapped as a sum of the factors' principal arguments.
    """
    sc = np.asarray(s, dtype=complex)
    flat = sc.reshape(-1, 1)
    out = np.full(flat.shape[0], np.log(complex(gain)))
    if zeros.size:
        out = out + np.log(flat - zeros[None, :]).sum(axis=1)
    if poles.size:
        out = out - np.log(flat - poles[None, :]).sum(axis=1)
    return out.reshape(sc.shape)


def gain_for_dc(zeros: npt.ArrayLike, poles: npt.ArrayLike, dc_gain: float) -> float:
    """ZPK gain k that gives ``H(0) = dc_gain`` for zeros and poles off the origin.

    ``k = dc_gain * prod(-poles) / prod(-zeros)``, summed in logarithms so that dozens of
    corners up to 1e7 rad/s neither overflow nor underflow. Conjugate pairs make it real.

    Parameters
    ----------
    zeros, poles : array_like
        s-plane zeros and poles, rad/s.
    dc_gain : float
        The DC gain wanted.

    Returns
    -------
    float
        The gain k.
    """
    z = np.asarray(zeros, dtype=complex)
    p = np.asarray(poles, dtype=complex)
    log_k = np.log(complex(dc_gain)) + np.log(-p).sum() - np.log(-z).sum()
    return float(np.exp(log_k.real))


@dataclass(frozen=True, eq=False)
class ZPKApproximation:
    """Immutable rational approximation ``H(s) = gain prod(s - zeros) / prod(s - poles)``.

    Attributes
    ----------
    zeros : ndarray
        s-plane zeros, rad/s, complex array of shape (n_zeros,), read-only.
    poles : ndarray
        s-plane poles, rad/s, complex array of shape (n_poles,), read-only.
    gain : float
        ZPK gain k (the coefficient of the highest power of s), real.
    beta : float
        Fractional order of the target (dimensionless, 0 < beta < 1).
    omega_max : float
        Upper design frequency of the approximation, rad/s; a sampled filter needs
        ``omega_max <= pi / dt`` (see :func:`~veloce_mj.fractional.validation.check_sampling`).
    band : tuple[float, float]
        ``(low, high)`` in rad/s, the band over which the approximation's accuracy claims
        (magnitude within ``y_db`` of :meth:`exact_response`, phase bound in the
        constructor's docstring) hold and are tested; ``low`` is 0 for systems with a finite
        DC gain.
    """

    zeros: ComplexArray
    poles: ComplexArray
    gain: float
    beta: float
    omega_max: float
    band: tuple[float, float]

    def __post_init__(self) -> None:
        zeros = _frozen_array(self.zeros, complex)
        poles = _frozen_array(self.poles, complex)
        if zeros.size > poles.size:
            raise ValueError("an approximation must be proper: more zeros than poles")
        object.__setattr__(self, "zeros", zeros)
        object.__setattr__(self, "poles", poles)
        object.__setattr__(self, "gain", float(self.gain))
        object.__setattr__(self, "band", (float(self.band[0]), float(self.band[1])))

    # -- structure ------------------------------------------------------------------------
    @property
    def n_sections(self) -> int:
        """Number of first-order sections = number of poles = states of the streaming filter."""
        return int(self.poles.size)

    @property
    def n_zeros(self) -> int:
        """Number of zeros."""
        return int(self.zeros.size)

    @property
    def n_poles(self) -> int:
        """Number of poles (same as :attr:`n_sections`)."""
        return int(self.poles.size)

    @property
    def dc_gain(self) -> float:
        """H(0) (the K of Charef's normalized form); inf if a pole sits at s = 0."""
        if np.any(self.poles == 0):
            return float("inf")
        return float(
            np.exp(log_response(self.zeros, self.poles, self.gain, np.array([0.0j]))[0].real)
        )

    def zpk(self) -> tuple[ComplexArray, ComplexArray, float]:
        """``(zeros, poles, gain)`` as accepted by :mod:`scipy.signal` (copies)."""
        return self.zeros.copy(), self.poles.copy(), self.gain

    # -- responses ------------------------------------------------------------------------
    def frequency_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """H(j omega) of the rational approximation.

        Parameters
        ----------
        omega : array_like
            Angular frequencies, rad/s, any shape (>= 0).

        Returns
        -------
        ndarray
            Complex array of the shape of ``omega``.
        """
        w = np.asarray(omega, dtype=float)
        h: ComplexArray = np.exp(log_response(self.zeros, self.poles, self.gain, 1j * w))
        return h

    def exact_response(self, omega: npt.ArrayLike) -> ComplexArray:
        """The fractional-order target evaluated at j omega (principal branch).

        Parameters
        ----------
        omega : array_like
            Angular frequencies, rad/s, any shape (> 0 for an integrator).

        Returns
        -------
        ndarray
            Complex array of the shape of ``omega``.
        """
        raise NotImplementedError

    def error_db(self, omega: npt.ArrayLike) -> FloatArray:
        """Magnitude error against the fractional target.

        Parameters
        ----------
        omega : array_like
            Angular frequencies, rad/s, any shape.

        Returns
        -------
        ndarray
            ``20 log10 |H / H_exact|``, dB, of the shape of ``omega``.
        """
        w = np.asarray(omega, dtype=float)
        err: FloatArray = 20.0 * np.log10(
            np.abs(self.frequency_response(w) / self.exact_response(w))
        )
        return err

    def error_deg(self, omega: npt.ArrayLike) -> FloatArray:
        """Phase error against the fractional target.

        Parameters
        ----------
        omega : array_like
            Angular frequencies, rad/s, any shape.

        Returns
        -------
        ndarray
            ``arg(H / H_exact)``, degrees in (-180, 180], of the shape of ``omega``.
        """
        w = np.asarray(omega, dtype=float)
        err: FloatArray = np.degrees(np.angle(self.frequency_response(w) / self.exact_response(w)))
        return err

    def __repr__(self) -> str:
        return (
            f"{type(self).__name__}(beta={self.beta:g}, n_sections={self.n_sections}, "
            f"n_zeros={self.n_zeros}, band=({self.band[0]:g}, {self.band[1]:g}) rad/s, "
            f"omega_max={self.omega_max:g} rad/s)"
        )
