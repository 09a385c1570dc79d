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
    """a^T b of two 1-D arrays (a loop: compiled kernels do not call BLAS)."""
    acc = 0.0
    for j in range(a.shape[0]):
        acc += a[j] * b[j]
    return acc


@kernel
def project_rate(
    theta: NDArray[np.float64], y: NDArray[np.float64], constants: NDArray[np.float64]
) -> None:
    """``y <- Proj(theta, y)`` in place (appendix 4). ``constants`` (4,): theta_max^2,
    1/(eps_theta theta_max^2), radius^2, radius (:meth:`ProjectionSet.constants`)."""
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


@kernel
def clip_to_set(theta: NDArray[np.float64], constants: NDArray[np.float64]) -> None:
    """Move ``theta`` (in place) radially onto ``f = 1`` if it lies outside ``Omega_1``."""
    tt = inner(theta, theta)
    if tt > constants[2]:
        f = constants[3] / math.sqrt(tt)
        for j in range(theta.shape[0]):
            theta[j] *= f


def bound_radius(theta_max: float, eps_theta: float) -> float:
    """Radius of ``Omega_1``: ``theta_max sqrt(1 + eps_theta)`` (the estimates' hard bound)."""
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
        """Convex function of eq 19 (dimensionless)."""
        return (float(np.dot(theta, theta)) - self.theta_max**2) * self._scale

    def grad(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """``grad f = 2 theta / (eps_theta theta_max^2)``."""
        return 2.0 * self._scale * np.asarray(theta, dtype=float)

    def constants(self) -> NDArray[np.float64]:
        """(4,) theta_max^2, 1/(eps_theta theta_max^2), radius^2, radius: the set as the
        kernels :func:`project_rate` and :func:`clip_to_set` take it."""
        return np.array([self.theta_max**2, self._scale, self._r2, self.radius])

    def proj(
        self,
        theta: npt.ArrayLike,
        y: npt.ArrayLike,
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``Proj(theta, y)`` (appendix 4). ``out`` may alias ``y``."""
        out = np.array(y, dtype=float) if out is None else out
        if out is not y:
            out[...] = y
        project_rate(np.asarray(theta, dtype=float), out, self.constants())
        return out

    def contains(self, theta: npt.ArrayLike, tol: float = 1e-12) -> bool:
        """True when ``f(theta) <= 1`` (within a relative ``tol``)."""
        return float(np.dot(theta, theta)) <= self._r2 * (1.0 + tol)

    def clip(self, theta: NDArray[np.float64]) -> NDArray[np.float64]:
        """Move ``theta`` (in place) radially onto ``f = 1`` if it lies outside ``Omega_1``."""
        clip_to_set(theta, self.constants())
        return theta

    def project_step(
        self, theta: NDArray[np.float64], increment: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """One sampled update ``theta <- theta + Proj(theta, increment)``, then :meth:`clip`.

        ``increment`` is ``dt gamma y`` (the integral of the unconstrained rate over the step);
        it is overwritten with the projected increment. Returns ``theta`` (updated in place).
        """
        self.proj(theta, increment, out=increment)
        theta += increment
        return self.clip(theta)


def proj(
    theta: npt.ArrayLike, y: npt.ArrayLike, theta_max: float, eps_theta: float = 0.1
) -> NDArray[np.float64]:
    """Functional form of :meth:`ProjectionSet.proj` (allocates; for tests and analysis)."""
    return ProjectionSet(theta_max, eps_theta).proj(np.asarray(theta, dtype=float), y)
