"""Weighted least squares with standard deviations, and the excitation check.

The stacked system A theta = b (A (m, k): one row per joint and sample; b the torques, N m)
is solved in two passes (Gautier's per-joint weighting):

1. ordinary least squares; the residual of each joint j gives its noise level
   sigma_j^2 = ||r_j||^2 / (m_j - k / 4) (m_j rows of joint j);
2. rows of joint j are divided by sigma_j and the system is solved again. The covariance is
   sigma_w^2 (A_w^T A_w)^-1 with sigma_w^2 = ||r_w||^2 / (m - k), and the standard
   deviations are the square roots of its diagonal (Gauss-Markov, white residual assumed).

Both solves work on unit-norm columns (units of the parameters differ by orders of
magnitude) through an SVD. The condition number reported is that of the column-normalized A.

Model error (:func:`block_jackknife`): the standard deviations above hold for a white
residual. A residual correlated in time (an effect the model lacks, or noise shaped by the
filter) makes them optimistic; the delete-a-block jackknife refits with each of g contiguous
blocks of samples left out in turn and takes the spread of the g estimates,
var_J = (g - 1) / g sum_b (theta_(b) - mean)^2, which holds for residuals correlated within
a block.

Excitation: the column-pivoted QR of the normalized A gives |R_ii| / |R_00|; a parameter
whose ratio is below :data:`EXCITATION_TOLERANCE` is not identifiable from these samples
(the motion does not excite it independently of the others).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np

from veloce_mj.dynamics.base import FloatArray, IdArray
from veloce_mj.errors import ParameterError

#: |R_ii| / |R_00| of the normalized observation matrix below this: not identifiable.
EXCITATION_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Fit:
    """A least-squares solution.

    Attributes
    ----------
    values : FloatArray
        (k,) parameters.
    std : FloatArray
        (k,) their standard deviations (same units).
    covariance : FloatArray
        (k, k).
    joint_sigma : FloatArray
        (4,) per-joint residual std of the unweighted fit, N m (the weights).
    rmse : float
        Residual RMS of the unweighted torques, N m, all rows.
    condition : float
        2-norm condition number of the column-normalized A.
    rows : int
        m.
    """

    values: FloatArray
    std: FloatArray
    covariance: FloatArray
    joint_sigma: FloatArray
    rmse: float
    condition: float
    rows: int

    @property
    def relative_std(self) -> FloatArray:
        """std / |value| (inf where the value is 0)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            out: FloatArray = np.where(self.values != 0, self.std / np.abs(self.values), np.inf)
        return out


def normalized(A: FloatArray) -> tuple[FloatArray, FloatArray]:
    """(A with unit-norm columns, the column norms (k,)); zero columns keep norm 1."""
    norms = np.linalg.norm(A, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    return A / norms, norms


def pivoted_qr(W: FloatArray) -> tuple[FloatArray, IdArray]:
    """(|diag R|, permutation) of the column-pivoted QR of W (m, k): |R_ii| non-increasing."""
    import scipy.linalg

    _, R, perm = scipy.linalg.qr(W, mode="economic", pivoting=True)
    return np.abs(np.diag(R)), np.asarray(perm, dtype=np.int_)


def triangular(A: FloatArray) -> FloatArray:
    """R (k, k) of a QR of A (m, k), m >= k: R^T R = A^T A.

    A column-pivoted QR and the SVD of A depend on A only through A^T A, so they are taken
    on R (k x k) instead of A: one blocked Householder pass over the m rows
    (LAPACK geqrf) instead of the slow, unblocked pivoted one (geqp3), and small
    factorizations after it.
    """
    # numpy's stubs type every mode as QRResult; mode "r" returns the R array alone
    return cast(FloatArray, np.linalg.qr(A, mode="r"))


def unexcited(A: FloatArray, tolerance: float = EXCITATION_TOLERANCE) -> IdArray:
    """Indices of the columns of A (m, k) that are not identifiable (module docstring)."""

    An, _ = normalized(A)
    diag, perm = pivoted_qr(triangular(An) if An.shape[0] > An.shape[1] else An)
    if diag[0] == 0:
        return np.arange(A.shape[1])
    bad: IdArray = np.sort(perm[diag <= tolerance * diag[0]])
    return bad


def _solve(A: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """(x, (A^T A)^-1, condition) for A (m, k) of full column rank, via the SVD of the
    column-normalized A."""
    An, norms = normalized(A)
    R = triangular(np.column_stack([An, b]))  # [R_A, Q^T b] in one pass (see triangular)
    k = An.shape[1]
    U, s, Vt = np.linalg.svd(R[:k, :k])
    x = (Vt.T @ ((U.T @ R[:k, k]) / s)) / norms
    inv = (Vt.T / s**2) @ Vt
    return x, inv / np.outer(norms, norms), float(s[0] / s[-1])


def solve(A: FloatArray, b: FloatArray, joint: IdArray, weighted: bool = True) -> Fit:
    """Weighted least squares of A (m, k) theta = b (m,), rows of joint ``joint`` (m,) in 0..3.

    Raises
    ------
    ParameterError
        Fewer rows than 2 k (too short a log).
    """
    m, k = A.shape
    if m < 2 * k:
        raise ParameterError(
            f"{m} usable equations for {k} parameters: the log is too short (at least "
            f"{2 * k} are needed; use a longer excitation run)"
        )
    x, inv, cond = _solve(A, b)
    r = b - A @ x
    sigma = np.ones(4)
    for j in range(4):
        rows = joint == j
        dof = max(int(rows.sum()) - k / 4, 1.0)
        sigma[j] = float(np.sqrt(np.sum(r[rows] ** 2) / dof)) if rows.any() else 1.0
    sigma = np.where(sigma > 0, sigma, 1.0)
    if weighted:
        w = 1.0 / sigma[joint]
        x, inv, cond = _solve(A * w[:, None], b * w)
        rw = (b - A @ x) * w
        s2 = float(rw @ rw) / (m - k)
    else:
        s2 = float(r @ r) / (m - k)
    cov = s2 * inv
    res = b - A @ x
    return Fit(
        values=x,
        std=np.sqrt(np.maximum(np.diag(cov), 0.0)),
        covariance=cov,
        joint_sigma=sigma,
        rmse=float(np.sqrt(np.mean(res**2))),
        condition=cond,
        rows=m,
    )


def block_jackknife(
    A: FloatArray, b: FloatArray, block: IdArray, row_weight: FloatArray | None = None
) -> FloatArray:
    """Delete-a-block jackknife standard deviations (k,) of the least squares A theta = b.

    Parameters
    ----------
    A : FloatArray
        (m, k) observation rows.
    b : FloatArray
        (m,) right-hand side.
    block : IdArray
        (m,) block index of each row (contiguous time spans), g distinct values.
    row_weight : FloatArray or None, optional
        (m,) fixed row weights (the weighted fit's 1 / sigma_j); None: unweighted.

    Returns
    -------
    FloatArray
        (k,) sqrt((g - 1) / g sum_b (theta_(b) - mean_b theta_(b))^2), in the units of the
        parameters; NaN for every parameter when there are fewer than 3 blocks.

    Notes
    -----
    The normal equations of the weighted, column-normalized rows are summed per block
    once; the fit without block b solves (G - G_b) theta = h - h_b (k x k), so the g refits
    cost g small solves. Unit-norm columns keep G's condition number the square of the
    (reported) condition number of A.
    """
    w = np.ones(len(b)) if row_weight is None else np.asarray(row_weight, dtype=float)
    An, norms = normalized(A * w[:, None])
    bw = b * w
    ids = np.unique(block)
    k = A.shape[1]
    if len(ids) < 3:
        return np.full(k, np.nan)
    Gb = np.empty((len(ids), k, k))
    hb = np.empty((len(ids), k))
    for i, g in enumerate(ids):
        rows = block == g
        Gb[i] = An[rows].T @ An[rows]
        hb[i] = An[rows].T @ bw[rows]
    G, h = Gb.sum(axis=0), hb.sum(axis=0)
    estimates = np.empty((len(ids), k))
    for i in range(len(ids)):
        estimates[i] = np.linalg.lstsq(G - Gb[i], h - hb[i], rcond=None)[0] / norms
    g = len(ids)
    spread = np.sum((estimates - estimates.mean(axis=0)) ** 2, axis=0)
    out: FloatArray = np.sqrt((g - 1) / g * spread)
    return out
