"""Base (identifiable) parameters of the closed chain, by QR decomposition with pivoting.

The closed-chain regressor W (:mod:`~veloce_mj.dynamics.regressor`) has p = 150
columns, but the loops and the joint axes make many of them zero or linear combinations of
others: only r base parameters act on the actuated torques. They are found numerically
(Gautier's method) on W stacked over random samples of the workspace (poses uniformly in
:data:`SAMPLE_BOX`, rates and accelerations standard normal, :data:`SAMPLES` samples, seeded):

1. Columns with norm <= :data:`ZERO_TOLERANCE` x the largest are structurally zero (their
   norms are round-off on ``models/veloce.xml``, orders of magnitude below the smallest
   non-zero one).
2. The other columns are scaled to unit norm (the rank then does not depend on the units of
   the parameters) and factored W_s P = Q R with column pivoting (taken on the triangular
   factor of a plain QR of W_s: same pivots, same R, :func:`least_squares.triangular`); the
   rank r is the number of |R_ii| > :data:`RANK_TOLERANCE` x |R_00| (on the shipped model
   the diagonal falls from 2.9e-2 to 2.9e-15 between r = 47 and 48: any tolerance in between
   gives the same r).
3. The first r pivoted columns are independent (W_1), the others W_2 = W_1 K with
   K = R_11^-1 R_12 (rescaled to the original units), so that

       W theta = W_1 theta_b,    theta_b = theta_1 + K theta_2.

Each base parameter is named after its independent standard parameter, and carries the
combination it stands for (:meth:`BaseParameters.combination`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import FloatArray, IdArray
from veloce_mj.dynamics.regressor import ClosedChainRegressor
from veloce_mj.identification.least_squares import pivoted_qr, triangular

#: A column whose norm is below this fraction of the largest is structurally zero.
ZERO_TOLERANCE = 1e-10
#: |R_ii| / |R_00| (unit-norm columns) below this: column i depends on the previous ones.
RANK_TOLERANCE = 1e-8
#: Random samples of the structural analysis, and their pose box [x, y, z, s] lo/hi (m).
SAMPLES = 200
SAMPLE_BOX = ((-0.15, -0.15, -0.72, -0.02), (0.15, 0.15, -0.58, 0.02))


@dataclass(frozen=True)
class BaseParameters:
    """The base-parameter structure of a closed-chain regressor.

    Attributes
    ----------
    columns : IdArray
        (r,) indices of the independent standard parameters (in pivot order).
    dependent : IdArray
        (p - r,) indices of the other non-zero standard parameters.
    zero : IdArray
        Indices of the structurally zero columns.
    K : FloatArray
        (r, p - r - len(zero)) with W_dependent = W_columns K.
    names : tuple[str, ...]
        (r,) names of the base parameters (their independent standard parameter).
    n_standard : int
        p.
    diagonal : FloatArray
        |R_ii| / |R_00| of the structural QR (unit-norm columns), for the record.
    """

    columns: IdArray
    dependent: IdArray
    zero: IdArray
    K: FloatArray
    names: tuple[str, ...]
    n_standard: int
    diagonal: FloatArray

    @property
    def rank(self) -> int:
        """r, the number of base parameters."""
        return len(self.columns)

    def base_values(self, theta: npt.ArrayLike) -> FloatArray:
        """theta_b = theta_1 + K theta_2 (r,) of a standard parameter vector theta (p,)."""
        th = np.asarray(theta, dtype=float)
        out: FloatArray = th[self.columns] + self.K @ th[self.dependent]
        return out

    def reduce(self, W: FloatArray) -> FloatArray:
        """The base regressor W_1 (..., r) of a full regressor W (..., p)."""
        out: FloatArray = W[..., self.columns]
        return out

    def combination(self, i: int, standard_names: tuple[str, ...], tol: float = 1e-9) -> str:
        """Base parameter i as the combination of standard parameters it stands for."""
        terms = [standard_names[int(self.columns[i])]]
        for j, c in zip(self.dependent, self.K[i], strict=True):
            if abs(c) > tol:
                terms.append(f"{c:+.6g} {standard_names[int(j)]}")
        return " ".join(terms)


def find_base_parameters(
    regressor: ClosedChainRegressor,
    samples: int = SAMPLES,
    seed: int = 0,
    rank_tolerance: float = RANK_TOLERANCE,
) -> BaseParameters:
    """The base parameters of ``regressor``'s chain from random samples (module docstring).

    Raises
    ------
    ParameterError
        The sampled poses are unreachable or singular (a model other than VELOCE's geometry).
    """
    from veloce_mj.robot import kinematics

    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(SAMPLE_BOX[0]), np.asarray(SAMPLE_BOX[1])
    X = lo + (hi - lo) * rng.random((samples, 4))
    q = kinematics.ik(X, regressor.params)
    qd = rng.standard_normal((samples, 4))
    qdd = rng.standard_normal((samples, 4))
    W = regressor.matrix(q, qd, qdd, X=X).reshape(-1, regressor.n_parameters)
    return structure_of(W, regressor.names, rank_tolerance)


def structure_of(
    W: FloatArray, names: tuple[str, ...], rank_tolerance: float = RANK_TOLERANCE
) -> BaseParameters:
    """The base-parameter structure of a stacked regressor W (m, p) (module docstring)."""

    norms = np.linalg.norm(W, axis=0)
    nonzero = np.flatnonzero(norms > ZERO_TOLERANCE * norms.max())
    zero = np.flatnonzero(norms <= ZERO_TOLERANCE * norms.max())
    scale = norms[nonzero]
    Ws = W[:, nonzero] / scale
    diag, perm = pivoted_qr(triangular(Ws) if Ws.shape[0] > Ws.shape[1] else Ws)
    r = int(np.sum(diag > rank_tolerance * diag[0]))
    independent, dependent = nonzero[perm[:r]], nonzero[perm[r:]]
    # K from a least-squares fit of the dependent columns on the independent ones (exact up
    # to round-off; equal to R_11^-1 R_12 rescaled to the original units)
    K, *_ = np.linalg.lstsq(W[:, independent], W[:, dependent], rcond=None)
    return BaseParameters(
        columns=independent,
        dependent=dependent,
        zero=zero,
        K=np.asarray(K, dtype=float),
        names=tuple(names[int(i)] for i in independent),
        n_standard=W.shape[1],
        diagonal=diag / diag[0],
    )
