r"""Exact zero-order-hold discretization of a ZPK approximation in parallel (modal) form.

Continuous system (rad/s, s): a proper ZPK function with distinct poles is expanded in partial
fractions (the Foster/parallel form)

    H(s) = d + sum_i r_i / (s - p_i),    r_i = k prod_j (p_i - z_j) / prod_{l != i} (p_i - p_l)

(``d = k`` if biproper, else 0). Each mode ``x_i' = p_i x_i + u`` driven by an input held
constant over ``[t_n, t_n + dt)`` has the exact solution

    x_i[n+1] = exp(p_i dt) x_i[n] + (exp(p_i dt) - 1) / p_i * u[n]        (ZOH, exact)
    y[n]     = Re( sum_i c_i x_i[n] ) + d u[n]

with ``c_i = r_i`` for a real pole and ``c_i = 2 r_i`` for the upper member of a conjugate pair
(the lower one is dropped: its state is the conjugate). This is the exact ZOH equivalent of the
whole H(s), i.e. what :func:`scipy.signal.cont2discrete` with ``method="zoh"`` gives, but with
no matrix exponential: for stiff poles (Charef's reach 1e5-1e7 rad/s, ``|p dt|`` up to 1e4)
``exp(p dt)`` underflows cleanly to 0 and ``expm1`` keeps ``(exp(p dt) - 1)/p`` accurate for the
slowest poles (``|p dt|`` down to 1e-8). Explicit Euler (``1 + p dt``) would be unstable for
``|p dt| > 2`` and is never used. Cascading per-section ZOH equivalents would *not* be exact
(the signals between sections are not piecewise constant).

The residues are computed by hand from the roots, as sums of complex logarithms, not with
:func:`scipy.signal.residue`: that one goes through polynomial coefficients, which for 15-40
roots spread over 10 decades lose all precision. Charef's and Oustaloup's interlaced real
singularities give residues of one sign (an RC-type Foster form), so the output sum has no
cancellation. Poles must be distinct (relative gap > 1e-6): Charef's are by construction;
coincident ones raise :class:`~veloce_mj.fractional.validation.FractionalError` subclass
:class:`RepeatedPoleError`.

Sample convention: ``y[n]`` is the output at ``t_n`` (before the input ``u[n]`` acts on the
state, plus the direct feedthrough), as in :func:`scipy.signal.dlsim`; for a step input the
samples equal the continuous step response at ``t_n = n dt`` exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import FractionalError
from veloce_mj.fractional.approximation import ComplexArray, ZPKApproximation
from veloce_mj.fractional.validation import check_sampling

__all__ = ["ModalZOH", "RepeatedPoleError", "parallel_form", "zoh_modal"]

#: Relative distance below which two poles count as repeated.
POLE_SEPARATION = 1e-6


class RepeatedPoleError(FractionalError):
    """Two poles (nearly) coincide: the parallel form needs distinct poles."""


@dataclass(frozen=True, eq=False)
class ModalZOH:
    """Exact ZOH discretization of a ZPK system in complex modal form (module docstring).

    Attributes
    ----------
    poles : ndarray
        Continuous modal poles p_i, rad/s, complex (m,) (one per real pole, one per
        conjugate pair).
    ad : ndarray
        exp(p_i dt), complex (m,).
    bd : ndarray
        (exp(p_i dt) - 1)/p_i, s, complex (m,).
    c : ndarray
        Output weights (r_i, or 2 r_i for a pair), complex (m,).
    d : float
        Direct feedthrough, real.
    dt : float
        Sampling period, s.
    """

    poles: ComplexArray
    ad: ComplexArray
    bd: ComplexArray
    c: ComplexArray
    d: float
    dt: float

    def __post_init__(self) -> None:
        for name in ("poles", "ad", "bd", "c"):
            arr = np.ascontiguousarray(getattr(self, name), dtype=np.complex128)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "d", float(self.d))

    @property
    def n_modes(self) -> int:
        """Number of complex modal states per channel."""
        return int(self.ad.size)


def _log_prod_diff(x: complex, roots: ComplexArray) -> complex:
    """``log prod(x - roots)`` as a sum of logarithms (0 for no roots)."""
    return complex(np.log(x - roots).sum()) if roots.size else 0j


def parallel_form(
    zeros: npt.ArrayLike, poles: npt.ArrayLike, gain: float
) -> tuple[ComplexArray, ComplexArray, float]:
    """Partial-fraction expansion ``H(s) = d + sum r_i / (s - p_i)`` of a proper ZPK function.

    Parameters
    ----------
    zeros : array_like
        s-plane zeros, rad/s, (nz,).
    poles : array_like
        s-plane poles, rad/s, (np,), distinct, conjugate pairs complete.
    gain : float
        ZPK gain k.

    Returns
    -------
    modal_poles : ndarray, complex
        One entry per real pole and per conjugate pair (upper member, Im > 0).
    weights : ndarray, complex
        The residues, already doubled for pairs, so that
        ``H(s) = d + sum Re-completed weights / (s - p)``.
    d : float
        Direct feed-through.

    Raises
    ------
    RepeatedPoleError
        Two poles closer than :data:`POLE_SEPARATION` (relative).
    ValueError
        Improper function (more zeros than poles).
    """
    z = np.asarray(zeros, dtype=complex).ravel()
    p = np.asarray(poles, dtype=complex).ravel()
    if z.size > p.size:
        raise ValueError("parallel_form needs a proper function (n_zeros <= n_poles)")
    scale = np.maximum(np.abs(p)[:, None], np.abs(p)[None, :])
    gap = np.abs(p[:, None] - p[None, :]) / np.where(scale > 0, scale, 1.0)
    np.fill_diagonal(gap, np.inf)
    if p.size > 1 and gap.min() < POLE_SEPARATION:
        i1, i2 = np.unravel_index(np.argmin(gap), gap.shape)
        raise RepeatedPoleError(
            f"poles {p[i1]:.6g} and {p[i2]:.6g} rad/s coincide (relative gap {gap[i1, i2]:.1e} < "
            f"{POLE_SEPARATION:g}); the parallel form needs distinct poles"
        )
    d = float(gain) if z.size == p.size else 0.0
    modal, weights = [], []
    log_k = np.log(complex(gain))
    for i, pi in enumerate(p):
        if pi.imag < 0.0:
            continue  # represented by its conjugate
        others = np.delete(p, i)
        r = np.exp(log_k + _log_prod_diff(pi, z) - _log_prod_diff(pi, others))
        if pi.imag > 0.0:
            if not np.any(np.isclose(p, np.conj(pi), rtol=1e-12, atol=0.0)):
                raise ValueError(f"complex pole {pi} has no conjugate")
            r = 2.0 * r
        else:
            r = complex(r.real, 0.0)
        modal.append(pi)
        weights.append(r)
    return np.array(modal, dtype=complex), np.array(weights, dtype=complex), d


def zoh_modal(approximation: ZPKApproximation, dt: float, *, check: bool = True) -> ModalZOH:
    """Exact ZOH discretization of an approximation at sampling period ``dt`` (s).

    Parameters
    ----------
    approximation : ZPKApproximation
        Any :class:`~veloce_mj.fractional.approximation.ZPKApproximation`.
    dt : float
        Sampling period, s.
    check : bool, optional
        Apply the sampling rule of
        :func:`~veloce_mj.fractional.validation.check_sampling` (``omega_max <= pi/dt``);
        ``False`` only discretizes (for studies of what a too coarse dt does).

    Returns
    -------
    ModalZOH
        :class:`ModalZOH`.

    Raises
    ------
    SamplingError
        dt not positive, or too coarse for the band (with ``check``).
    RepeatedPoleError
        Coincident poles.
    """
    if check:
        h = check_sampling(dt, approximation.omega_max)
    else:
        h = check_sampling(dt, 0.0)
    modal, weights, d = parallel_form(approximation.zeros, approximation.poles, approximation.gain)
    pdt = modal * h
    ad = np.exp(pdt)
    bd = np.empty_like(modal)
    nonzero = modal != 0
    bd[nonzero] = np.expm1(pdt[nonzero]) / modal[nonzero]
    bd[~nonzero] = h  # pure integrator mode
    # real poles: keep the imaginary parts exactly zero
    real = modal.imag == 0
    ad[real] = ad[real].real
    bd[real] = bd[real].real
    return ModalZOH(poles=modal, ad=ad, bd=bd, c=weights, d=d, dt=h)
