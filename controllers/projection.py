"""Projection operator of the L1 adaptation laws (thesis appendix 4; eqs 3.34, 6.11-6.13).

Convex set with a smooth boundary (appendix 4, eq 19, as printed)::

    f(theta) = (theta^T theta - theta_max^2) / (eps_theta theta_max^2)
    Omega_c  = {theta : f(theta) <= c},  0 <= c <= 1

so ``f = 0`` on the sphere ``|theta| = theta_max`` and ``f = 1`` on the sphere
``|theta| = theta_max sqrt(1 + eps_theta)``: the estimates may use a tolerance band of
relative width ``sqrt(1 + eps_theta) - 1`` beyond ``theta_max`` and never leave
``Omega_1``. (Lavretsky's textbook form puts ``f = 1`` on ``|theta| = theta_max``; the thesis'
form is implemented as printed, the difference is the location of the tolerance band. Use
:func:`bound_radius` for the hard radius.)

Operator (appendix 4)::

    Proj(theta, y) = y                                   if f < 0 or grad f^T y <= 0
                   = y - grad f grad f^T y / |grad f|^2 * f(theta)   otherwise

``grad f = 2 theta / (eps_theta theta_max^2)``. In continuous time, ``theta_dot = gamma
Proj(theta, y)`` keeps ``theta`` in ``Omega_1`` (at ``f = 1`` the outward component of y is
removed entirely). A sampled law can still step over the boundary within one sample, so
:func:`project_step` adds the discrete safeguard: after the update, a point with ``f > 1`` is
moved radially back onto ``f = 1`` (the closest point of the ball ``Omega_1``). With it,
estimates never leave ``Omega_1`` whatever the step size (tested).

Vectors here are the 4-vectors of the L1-FF estimates (one component per joint); the norm is
the Euclidean norm of the whole vector, as in eq 19. The operator and the safeguard are
written once, as kernels (:func:`project_rate`, :func:`clip_to_set`) over a set's constants
:meth:`ProjectionSet.constants`; the class and the L1 law both call them.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.errors import ParameterError
from veloce_mj.jit import kernel

__all__ = ["ProjectionSet", "bound_radius", "clip_to_set", "proj", "project_rate"]


@kernel
def inner(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    """``a^T b`` of two 1-D arrays (a loop: compiled kernels do not call BLAS).

    Parameters
    ----------
    a, b : ndarray
        float64, the same length.

    Returns
    -------
    float
        The inner product.
    """
    acc = 0.0
    for j in range(a.shape[0]):
        acc += a[j] * b[j]
    return acc


@kernel(inline=False)  # arrays only, shared by the adaptive laws: compiled once, called
def project_rate(
    theta: NDArray[np.float64], y: NDArray[np.float64], constants: NDArray[np.float64]
) -> None:
    """``y <- Proj(theta, y)`` in place (appendix 4).

    Parameters
    ----------
    theta : ndarray
        The estimate, float64 (n,).
    y : ndarray
        The unconstrained rate, float64 (n,), overwritten with the projected one.
    constants : ndarray
        The set, float64 (4,): theta_max^2, 1/(eps_theta theta_max^2), radius^2, radius
        (:meth:`ProjectionSet.constants`).
    """
    tt = inner(theta, theta)
    ff = (tt - constants[0]) * constants[1]
    if ff < 0.0 or tt == 0.0:  # inside Omega_0 (or at the origin): y unchanged
        return
    ty = inner(theta, y)
    if ty <= 0.0:  # pointing inwards: y unchanged
        return
    # grad f is parallel to theta: the projection removes f times the radial component
    f = ff * ty / tt
    for j in range(y.shape[0]):
        y[j] -= f * theta[j]


@kernel(inline=False)  # arrays only: compiled once, called
def clip_to_set(theta: NDArray[np.float64], constants: NDArray[np.float64]) -> None:
    """Move ``theta`` (in place) radially onto ``f = 1`` if it lies outside ``Omega_1``.

    Parameters
    ----------
    theta : ndarray
        The estimate, float64 (n,).
    constants : ndarray
        The set (:meth:`ProjectionSet.constants`).
    """
    tt = inner(theta, theta)
    if tt > constants[2]:
        f = constants[3] / math.sqrt(tt)
        for j in range(theta.shape[0]):
            theta[j] *= f


def bound_radius(theta_max: float, eps_theta: float) -> float:
    """Radius of ``Omega_1``, the estimates' hard bound.

    Parameters
    ----------
    theta_max : float
        Norm bound theta_max.
    eps_theta : float
        Projection tolerance.

    Returns
    -------
    float
        ``theta_max sqrt(1 + eps_theta)``.
    """
    return float(theta_max) * math.sqrt(1.0 + float(eps_theta))


class ProjectionSet:
    """The set ``Omega_1`` of appendix 4 and its projection operator.

    Parameters
    ----------
    theta_max : float
        Norm bound theta_max (> 0), in the unit of the estimate.
    eps_theta : float, optional
        Projection tolerance 0 < eps_theta < 1 (appendix 4).

    Raises
    ------
    ParameterError
        theta_max <= 0 or eps_theta outside (0, 1).
    """

    def __init__(self, theta_max: float, eps_theta: float = 0.1):
        theta_max = float(theta_max)
        eps_theta = float(eps_theta)
        if not (math.isfinite(theta_max) and theta_max > 0):
            raise ParameterError(f"projection bound theta_max must be > 0, got {theta_max!r}")
        if not 0.0 < eps_theta < 1.0:
            raise ParameterError(
                f"projection tolerance eps_theta must be in (0, 1), got {eps_theta!r}"
            )
        self.theta_max = theta_max
        self.eps_theta = eps_theta
        self._scale = 1.0 / (eps_theta * theta_max * theta_max)
        self.radius = bound_radius(theta_max, eps_theta)
        self._r2 = self.radius * self.radius

    def f(self, theta: npt.ArrayLike) -> float:
        """Convex function of eq 19 (dimensionless).

        Parameters
        ----------
        theta : array_like
            The estimate (n,).

        Returns
        -------
        float
            ``(theta^T theta - theta_max^2) / (eps_theta theta_max^2)``.
        """
        return (float(np.dot(theta, theta)) - self.theta_max**2) * self._scale

    def constants(self) -> NDArray[np.float64]:
        """The set as the kernels :func:`project_rate` and :func:`clip_to_set` take it.

        Returns
        -------
        ndarray
            float64 (4,): theta_max^2, 1/(eps_theta theta_max^2), radius^2, radius.
        """
        return np.array([self.theta_max**2, self._scale, self._r2, self.radius])

    def proj(
        self,
        theta: npt.ArrayLike,
        y: npt.ArrayLike,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``Proj(theta, y)`` (appendix 4).

        Parameters
        ----------
        theta : array_like
            The estimate (n,).
        y : array_like
            The unconstrained rate (n,).
        out : ndarray or None, optional
            Where to write the result (may alias ``y``); default a new array.

        Returns
        -------
        ndarray
            The projected rate, float64 (n,).
        """
        out = np.array(y, dtype=float) if out is None else out
        if out is not y:
            out[...] = y
        project_rate(np.asarray(theta, dtype=float), out, self.constants())
        return out

    def contains(self, theta: npt.ArrayLike, tol: float = 1e-12) -> bool:
        """Whether an estimate lies in ``Omega_1``.

        Parameters
        ----------
        theta : array_like
            The estimate (n,).
        tol : float, optional
            Relative tolerance.

        Returns
        -------
        bool
            True when ``f(theta) <= 1`` (within ``tol``).
        """
        return float(np.dot(theta, theta)) <= self._r2 * (1.0 + tol)

    def clip(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Move ``theta`` (in place) radially onto ``f = 1`` if it lies outside ``Omega_1``.

        Parameters
        ----------
        theta : ndarray
            The estimate, float64 (n,).

        Returns
        -------
        ndarray
            ``theta``.
        """
        clip_to_set(theta, self.constants())
        return theta

    def project_step(
        self, theta: NDArray[np.float64], increment: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """One sampled update ``theta <- theta + Proj(theta, increment)``, then :meth:`clip`.

        Parameters
        ----------
        theta : ndarray
            The estimate, float64 (n,), updated in place.
        increment : ndarray
            ``dt gamma y`` (the integral of the unconstrained rate over the step), float64 (n,);
            overwritten with the projected increment.

        Returns
        -------
        ndarray
            ``theta``.
        """
        self.proj(theta, increment, out=increment)
        theta += increment
        return self.clip(theta)


def proj(
    theta: npt.ArrayLike, y: npt.ArrayLike, theta_max: float, eps_theta: float = 0.1
) -> NDArray[np.float64]:
    """Functional form of :meth:`ProjectionSet.proj` (allocates; for tests and analysis).

    Parameters
    ----------
    theta, y : array_like
        The estimate and the unconstrained rate (n,).
    theta_max : float
        Norm bound.
    eps_theta : float, optional
        Projection tolerance.

    Returns
    -------
    ndarray
        The projected rate.
    """
    return ProjectionSet(theta_max, eps_theta).proj(np.asarray(theta, dtype=float), y)
