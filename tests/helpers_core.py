"""Test-only helpers of the core tests (robot, dynamics, identification, design), imported as a
module like ``helpers``: the PSO test functions and the Pinocchio velocity map at joint angles."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import as_batch, velocity_map

# --------------------------------------------------------------------------- PSO test functions


def sphere(x: npt.ArrayLike) -> float:
    """``sum x_i^2``; minimum 0 at the origin."""
    a = np.asarray(x, dtype=float)
    return float(np.sum(a * a))


def rastrigin(x: npt.ArrayLike) -> float:
    """``10 d + sum (x_i^2 - 10 cos(2 pi x_i))``; minimum 0 at the origin, many local minima."""
    a = np.asarray(x, dtype=float)
    return float(10.0 * a.size + np.sum(a * a - 10.0 * np.cos(2.0 * np.pi * a)))


def rosenbrock(x: npt.ArrayLike) -> float:
    """``sum 100 (x_{i+1} - x_i^2)^2 + (1 - x_i)^2``; minimum 0 at (1, ..., 1)."""
    a = np.asarray(x, dtype=float)
    return float(np.sum(100.0 * (a[1:] - a[:-1] ** 2) ** 2 + (1.0 - a[:-1]) ** 2))


# --------------------------------------------------------------------------- Pinocchio model


def velocity_maps(dyn, q: npt.ArrayLike, X: npt.ArrayLike | None = None):
    """Phi (n, 28, 4) and the configurations Q (n, 29) of a
    :class:`~veloce_mj.dynamics.pinocchio_dynamics.PinocchioDynamics` ``dyn`` at joint angles
    q (n, 4), rad (poses X (n, 4), m, or forward kinematics of q)."""
    qb, _ = as_batch(q, "q")
    Q = dyn.configurations(dyn.poses(qb, X))
    Jc, _, _ = dyn.constraint_jacobians(Q)
    Phi, _ = velocity_map(Jc, dyn.layout)
    return Phi, Q
