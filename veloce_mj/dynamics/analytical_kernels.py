"""The analytical model (:mod:`veloce_mj.dynamics.analytical`) as compiled kernels.

One source, interpreted or compiled (:mod:`veloce_mj.jit`), serves the analytical plant
(:mod:`veloce_mj.plant.ode`, which integrates it) and any control law that needs the robot's
dynamics at the measured state (computed torque: ``veloce_mj.control.nominal_dynamics``).
At joint angles q (4,) rad and rates q_dot (4,) rad/s, with the pose X = [x, y, z, s] (m):

    BC_i = C_i(X) - B_i(q_i),  f_i = |BC_i|^2 - l^2 = 0             (2.7)   m, m^2
    J_x row i = [BC_i, BC_iz d_i],  J_q = diag(BC_i . t_i)            (2.9, corrected)
    J = J_x^-1 J_q,  X_dot = J q_dot                                 (2.8)   m/rad
    J_dot q_dot = J_x^-1 (J_q_dot q_dot - J_x_dot X_dot)              (2.11)  m/s^2
    M = diag(I_a) + J^T M_p J                                        (2.20)  kg m^2
    h = C q_dot + G = J^T M_p (J_dot q_dot + g e_z) + Ml_Ga g cos q   (2.19, 2.20)  N m

with t_i = L (-sin q_i u_i + cos q_i e_z), u_i the radial unit vector of chain i and d_i = 1
on the chains that hold the upper plate (2 and 4). The pose comes from Newton's method on
the sphere equations, warm started from the pose given (the previous one), to the tolerance
of :func:`veloce_mj.robot.kinematics.fk` (1e-13 m^2).

Data. Every kernel reads the model's constants from ``m`` and writes scratch in ``w``, two
named tuples with the attributes below (the analytical plant's own tuples have them, and so
do the params and state of a controller that declares
``veloce_mj.control.nominal_dynamics``'s fields; numba compiles one kernel per pair of
types):

``m``: ``dyn_geometry`` (6,) [R, L, l, r, h (m), g (m/s^2)]; ``dyn_U`` (4, 3) radial unit
vectors; ``dyn_D`` (4,) upper-plate flags d_i; ``dyn_I_a`` (4,) kg m^2; ``dyn_Ml_Ga`` (4,)
kg m; ``dyn_M_p`` (4, 4) kg (:func:`model_constants`).

``w``: ``dyn_BC``, ``dyn_BCd`` (4, 3) m, m/s; ``dyn_Jx``, ``dyn_A`` (elimination), ``dyn_J``
(4, 4); ``dyn_v`` (at least 6, 4) vectors (row 0 f / a unit column, 1 the Newton step,
2 a column of J, 3 X_dot, 5 J_dot q_dot; row 4 is left to the caller).
"""

from __future__ import annotations

import math
from collections import namedtuple
from typing import Any

import numpy as np
from numpy.typing import NDArray

from veloce_mj.jit import kernel
from veloce_mj.robot.params import CHAIN_ANGLES, UPPER_CHAINS, VeloceParams

FloatArray = NDArray[np.float64]

#: Newton tolerance of the forward kinematics, m^2 (as ``kinematics.fk``), and its cap.
FK_TOLERANCE = 1e-13
FK_MAX_ITERATIONS = 50

#: Rows of ``dyn_geometry``: arm R, rear arm L, forearm l, plate r, plate offset h (m), g.
R_, L_, LF_, RP_, HP_, G_ = range(6)
#: Rows of ``dyn_v`` the kernels use (row 4 stays the caller's).
V_ROWS = 6

#: The model's constants and the kernels' scratch as named tuples of this module, for a
#: caller whose own tuples are made at run time (a control law's): the kernels that are
#: compiled once and called (:func:`forward_kinematics`, :func:`mass_and_bias`) share one
#: on-disk cache index over every caller, and numba pickles the argument types in it by
#: reference, so they must be classes every process can import.
Model = namedtuple("Model", ["dyn_geometry", "dyn_U", "dyn_D", "dyn_I_a", "dyn_Ml_Ga", "dyn_M_p"])
Work = namedtuple("Work", ["dyn_BC", "dyn_BCd", "dyn_Jx", "dyn_A", "dyn_J", "dyn_v"])


def model_constants(params: VeloceParams, variant: str = "corrected") -> dict[str, FloatArray]:
    """The model's constants, under the names the kernels read.

    Parameters
    ----------
    params : VeloceParams
        Robot parameters.
    variant : str
        ``"corrected"`` or ``"thesis"``
        (:class:`~veloce_mj.dynamics.analytical.AnalyticalDynamics`).

    Returns
    -------
    dict
        ``dyn_geometry`` (6,), ``dyn_U`` (4, 3), ``dyn_D`` (4,), ``dyn_I_a`` (4,) kg m^2,
        ``dyn_Ml_Ga`` (4,) kg m, ``dyn_M_p`` (4, 4) kg (module docstring).
    """
    from veloce_mj.dynamics.analytical import AnalyticalDynamics

    dyn = AnalyticalDynamics(variant, params)
    beta = np.asarray(CHAIN_ANGLES)
    geometry = [params.R, params.L, params.l, params.r, params.h, params.g]
    return {
        "dyn_geometry": np.array(geometry, dtype=float),
        "dyn_U": np.stack([np.cos(beta), np.sin(beta), np.zeros(4)], axis=1),
        "dyn_D": np.asarray(UPPER_CHAINS, dtype=float),
        "dyn_I_a": np.full(4, float(dyn.I_a)),
        "dyn_Ml_Ga": np.full(4, float(dyn.Ml_Ga)),
        "dyn_M_p": np.ascontiguousarray(dyn.M_p, dtype=float),
    }


def scratch(rows: int = V_ROWS) -> dict[str, FloatArray]:
    """Zeroed scratch arrays ``w`` (module docstring); ``rows`` of ``dyn_v`` (at least 6)."""
    z = np.zeros
    return {
        "dyn_BC": z((4, 3)),
        "dyn_BCd": z((4, 3)),
        "dyn_Jx": z((4, 4)),
        "dyn_A": z((4, 4)),
        "dyn_J": z((4, 4)),
        "dyn_v": z((max(rows, V_ROWS), 4)),
    }


@kernel(inline=False)  # called five times per evaluation: compiled once (compile time)
def solve4(A: FloatArray, b: FloatArray, x: FloatArray, work: FloatArray) -> bool:
    """Solve A x = b for a (4, 4) A by Gaussian elimination with partial pivoting.

    ``A`` and ``b`` are left untouched (copied into ``work`` (4, 4) and ``x`` (4,)).
    Returns False when A is singular (a zero pivot).
    """
    for i in range(4):
        x[i] = b[i]
        for j in range(4):
            work[i, j] = A[i, j]
    for c in range(4):
        p = c
        for i in range(c + 1, 4):
            if abs(work[i, c]) > abs(work[p, c]):
                p = i
        if work[p, c] == 0.0:
            return False
        if p != c:
            for j in range(4):
                work[c, j], work[p, j] = work[p, j], work[c, j]
            x[c], x[p] = x[p], x[c]
        for i in range(c + 1, 4):
            f = work[i, c] / work[c, c]
            for j in range(c, 4):
                work[i, j] -= f * work[c, j]
            x[i] -= f * x[c]
    for i in range(3, -1, -1):
        acc = x[i]
        for j in range(i + 1, 4):
            acc -= work[i, j] * x[j]
        x[i] = acc / work[i, i]
    return True


@kernel
def chain_vectors(q: FloatArray, X: FloatArray, m: Any, BC: FloatArray) -> None:
    """BC_i = C_i - B_i (4, 3), m, for joint angles q (rad) and pose X (m) (eq. 2.7)."""
    g = m.dyn_geometry
    for i in range(4):
        cq, sq = math.cos(q[i]), math.sin(q[i])
        for k in range(3):
            B = (g[R_] + g[L_] * cq) * m.dyn_U[i, k]
            C = X[k] + g[RP_] * m.dyn_U[i, k]
            if k == 2:
                B += g[L_] * sq
                C += g[HP_] + m.dyn_D[i] * X[3]
            BC[i, k] = C - B


@kernel
def parallel_jacobian(m: Any, BC: FloatArray, Jx: FloatArray) -> None:
    """J_x (4, 4), m: row i = [BC_i, BC_iz d_i] (eq. 2.9, corrected)."""
    for i in range(4):
        for k in range(3):
            Jx[i, k] = BC[i, k]
        Jx[i, 3] = BC[i, 2] * m.dyn_D[i]


@kernel(inline=False)  # large: called, not merged (compile time)
def forward_kinematics(q: FloatArray, X: FloatArray, m: Any, w: Any) -> bool:
    """Newton on f_i = |C_i - B_i|^2 - l^2 (eq. 2.7) from the pose in ``X`` (updated in place).

    Returns False when it does not converge in :data:`FK_MAX_ITERATIONS` (singular pose)."""
    f = w.dyn_v[0]
    dX = w.dyn_v[1]
    lf = m.dyn_geometry[LF_]
    for _ in range(FK_MAX_ITERATIONS):
        chain_vectors(q, X, m, w.dyn_BC)
        worst = 0.0
        for i in range(4):
            # f_i / 2, so that the Newton matrix is J_x itself. Products, not ** 2: Python's
            # float power calls C pow(), which may round differently from x * x (numba's).
            b0, b1, b2 = w.dyn_BC[i, 0], w.dyn_BC[i, 1], w.dyn_BC[i, 2]
            f[i] = 0.5 * (b0 * b0 + b1 * b1 + b2 * b2 - lf * lf)
            worst = max(worst, abs(2.0 * f[i]))
        if worst < FK_TOLERANCE:
            return True
        parallel_jacobian(m, w.dyn_BC, w.dyn_Jx)
        if not solve4(w.dyn_Jx, f, dX, w.dyn_A):
            return False
        for k in range(4):
            X[k] -= dX[k]
    return False


@kernel(inline=False)  # large: called, not merged (compile time)
def mass_and_bias(
    q: FloatArray,
    q_dot: FloatArray,
    X: FloatArray,
    m: Any,
    w: Any,
    M: FloatArray,
    bias: FloatArray,
) -> bool:
    """M (4, 4) kg m^2 and the plate's part of h, J^T M_p (J_dot q_dot + g e_z) (4,) N m.

    ``X`` must be the pose of ``q`` (:func:`forward_kinematics`). The rear arms' gravity
    Ml_Ga g cos q (:func:`arm_gravity`) completes h. Returns False on a singular J_x.
    """
    BC, BCd, Jx, J = w.dyn_BC, w.dyn_BCd, w.dyn_Jx, w.dyn_J
    unit, col, X_dot, a = w.dyn_v[0], w.dyn_v[2], w.dyn_v[3], w.dyn_v[5]
    L, g = m.dyn_geometry[L_], m.dyn_geometry[G_]
    chain_vectors(q, X, m, BC)
    parallel_jacobian(m, BC, Jx)
    # J = J_x^-1 diag(jq), jq_i = BC_i . t_i, t_i = L (-sin q_i u_i + cos q_i e_z)
    for j in range(4):
        sj, cj = math.sin(q[j]), math.cos(q[j])
        jq = L * (-sj * (BC[j, 0] * m.dyn_U[j, 0] + BC[j, 1] * m.dyn_U[j, 1]) + cj * BC[j, 2])
        for i in range(4):
            unit[i] = jq if i == j else 0.0
        if not solve4(Jx, unit, col, w.dyn_A):
            return False
        for i in range(4):
            J[i, j] = col[i]
    for i in range(4):
        acc = 0.0
        for j in range(4):
            acc += J[i, j] * q_dot[j]
        X_dot[i] = acc
    # J_dot q_dot = J_x^-1 (jq_dot * q_dot - J_x_dot X_dot), the right side in ``unit``
    for i in range(4):
        si, ci = math.sin(q[i]), math.cos(q[i])
        for k in range(3):
            t_k = L * (-si * m.dyn_U[i, k] + (ci if k == 2 else 0.0))
            C_dot = X_dot[k] + (m.dyn_D[i] * X_dot[3] if k == 2 else 0.0)
            BCd[i, k] = C_dot - t_k * q_dot[i]
        jq_dot = 0.0
        for k in range(3):
            t_k = L * (-si * m.dyn_U[i, k] + (ci if k == 2 else 0.0))
            t_dot_k = -L * q_dot[i] * (ci * m.dyn_U[i, k] + (si if k == 2 else 0.0))
            jq_dot += BCd[i, k] * t_k + BC[i, k] * t_dot_k
        Jx_dot_X_dot = 0.0
        for k in range(3):
            Jx_dot_X_dot += BCd[i, k] * X_dot[k]
        Jx_dot_X_dot += BCd[i, 2] * m.dyn_D[i] * X_dot[3]
        unit[i] = jq_dot * q_dot[i] - Jx_dot_X_dot
    if not solve4(Jx, unit, a, w.dyn_A):
        return False
    # M = diag(I_a) + J^T M_p J; bias = J^T M_p (a + g e_z)
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                for n in range(4):
                    acc += J[k, i] * m.dyn_M_p[k, n] * J[n, j]
            M[i, j] = acc + (m.dyn_I_a[i] if i == j else 0.0)
    for i in range(4):
        acc = 0.0
        for k in range(4):
            f_k = 0.0
            for n in range(4):
                f_k += m.dyn_M_p[k, n] * (a[n] + (g if n == 2 else 0.0))
            acc += J[k, i] * f_k
        bias[i] = acc
    return True


@kernel
def arm_gravity(q: FloatArray, m: Any, i: int) -> float:
    """The rear arm's gravity torque Ml_Ga g cos q_i of joint i, N m (eq. 2.16)."""
    torque: float = m.dyn_Ml_Ga[i] * m.dyn_geometry[G_] * math.cos(q[i])
    return torque


@kernel
def dynamics_terms(
    q: FloatArray,
    q_dot: FloatArray,
    X: FloatArray,
    m: Any,
    w: Any,
    M: FloatArray,
    h: FloatArray,
) -> bool:
    """M(q) (4, 4) kg m^2 and h = C(q, q_dot) q_dot + G(q) (4,) N m at a measured state.

    ``X`` (4,) m holds a pose near that of ``q`` (the previous one) and is updated to it
    (:func:`forward_kinematics`). Returns False when the pose cannot be found (``X`` then
    holds Newton's last iterate) or J_x is singular; ``M`` and ``h`` are then as they were.
    """
    if not forward_kinematics(q, X, m, w):
        return False
    if not mass_and_bias(q=q, q_dot=q_dot, X=X, m=m, w=w, M=M, bias=h):
        return False
    for i in range(4):
        h[i] += arm_gravity(q, m, i)
    return True
