"""Exact discretizations shared by the adaptive controllers (computed once, in ``reset``).

* :func:`zoh_foh` -- exact zero-order-hold and first-order-hold matrices of ``x' = A x + B u``
  over one sample ``h`` from one matrix exponential of the augmented system
  ``d/dt [x, u, v] = [[A, B, 0], [0, 0, 1], [0, 0, 0]] [x, u, v]``::

      x[k+1] = Phi x[k] + Gamma0 u[k] + Gamma1 (u[k+1] - u[k]) / h

  (``Gamma1 = 0`` term dropped: ZOH). Exact for a piecewise-constant (ZOH) or piecewise-linear
  (FOH) input, for any stiffness ``|lambda h|`` (no Euler anywhere).
* :func:`first_order_zoh` -- the scalar case ``x' = a x + b u``: ``exp(a h)`` and
  ``expm1(a h)/a`` (accurate for |a h| from 1e-12 to 1e3).
* :func:`rational_zoh` -- a strictly proper SISO transfer function (numerator/denominator
  polynomials) as a controllable-canonical state space, exact ZOH; the L1 low-pass filter
  ``C(s)`` when it is given as a general rational function (stepped by the L1 law's
  ``low_pass_step``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.errors import ParameterError


def zoh_foh(
    A: npt.ArrayLike, B: npt.ArrayLike, h: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """``(Phi, Gamma0, Gamma1)`` of ``x' = A x + B u`` over one sample ``h`` (module docstring).

    Parameters
    ----------
    A : array_like
        (n, n) state matrix, 1/s.
    B : array_like
        (n,) or (n, m) input matrix.
    h : float
        Sample period, s.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A
    M[:n, n : n + m] = B
    M[n : n + m, n + m :] = np.eye(m)
    from scipy.linalg import expm  # here: importing the controllers must not pay scipy

    E = expm(M * h)
    return E[:n, :n], E[:n, n : n + m], E[:n, n + m :]


def first_order_zoh(a: float, h: float) -> tuple[float, float]:
    """Exact ZOH of the scalar ``x' = a x + u`` over one sample.

    Parameters
    ----------
    a : float
        The pole, 1/s.
    h : float
        Sample period, s.

    Returns
    -------
    tuple of float
        ``(exp(a h), (exp(a h) - 1)/a)`` (``(1, h)`` for a = 0).
    """
    if a == 0.0:
        return 1.0, h
    return math.exp(a * h), math.expm1(a * h) / a


def rational_zoh(
    num: npt.ArrayLike, den: npt.ArrayLike, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Exact ZOH of ``C(s) = num(s)/den(s)`` (strictly proper, Hurwitz) in controllable
    canonical form, as the rows a multi-channel state ``x`` (channels, n) is stepped with.

    One sample of the filter is ``y = x c`` (from the state only: the filter is strictly
    proper), then ``x <- x Phi^T + u g0`` with the input ``u`` held.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first (``den[0] != 0``).
    dt : float
        Sample period, s.

    Returns
    -------
    phi_t : ndarray, shape (n, n)
        ``Phi^T``, C-contiguous.
    g0 : ndarray, shape (n,)
        ZOH input column.
    c : ndarray, shape (n,)
        Output row.

    Raises
    ------
    ParameterError
        Not strictly proper, or ``den`` not Hurwitz.
    """
    num, den = check_rational(num, den, "filter")
    n = len(den) - 1
    # controllable canonical form of num/den (den monic)
    A = np.zeros((n, n))
    A[:-1, 1:] = np.eye(n - 1)
    A[-1, :] = -den[1:][::-1]
    B = np.zeros(n)
    B[-1] = 1.0
    C = np.zeros(n)
    C[: len(num)] = num[::-1]
    Phi, G0, _ = zoh_foh(A, B, dt)
    return np.ascontiguousarray(Phi.T), G0[:, 0].copy(), C


def check_rational(
    num: npt.ArrayLike, den: npt.ArrayLike, name: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validate a strictly proper, Hurwitz ``num/den``.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients, highest power first.
    name : str
        What the function is, for the messages.

    Returns
    -------
    num, den : ndarray
        Normalized (leading zeros trimmed, den monic).

    Raises
    ------
    ParameterError
        Not finite 1-D coefficient lists, a zero numerator, not strictly proper, or ``den`` not
        Hurwitz.
    """
    try:
        num = np.atleast_1d(np.asarray(num, dtype=float))
        den = np.atleast_1d(np.asarray(den, dtype=float))
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: numerator/denominator must be lists of numbers") from None
    if (
        num.ndim != 1
        or den.ndim != 1
        or not (np.all(np.isfinite(num)) and np.all(np.isfinite(den)))
    ):
        raise ParameterError(f"{name}: numerator/denominator must be finite 1-D coefficient lists")
    den = np.trim_zeros(den, "f")
    num = np.trim_zeros(num, "f")
    if den.size < 2 or num.size == 0:
        raise ParameterError(f"{name}: need a denominator of degree >= 1 and a non-zero numerator")
    if num.size >= den.size:
        raise ParameterError(
            f"{name}: must be strictly proper (numerator degree "
            f"{num.size - 1} >= denominator degree {den.size - 1})"
        )
    lead = float(den[0])  # the same division as by the float64 element
    num, den = num / lead, den / lead
    roots = np.roots(den)
    if np.any(roots.real >= 0):
        raise ParameterError(
            f"{name}: denominator {den.tolist()} is not Hurwitz (poles "
            f"{np.round(roots, 6).tolist()})"
        )
    return num, den
