"""Kinematics of VELOCE: closed-form IK, Newton FK, Jacobians and singularity measures.

Pure numpy (never imports mujoco or pinocchio). Poses X = [x, y, z, s] (m), where (x, y, z)
is the end-effector point E and s = (p / pi) alpha (thesis eq. 2.1) the screw travel of the
upper plate; joint angles q (rad). Every function accepts one pose (shape (4,)) or a batch
(shape (n, 4)) and returns matching shapes.

Geometry (appendix 1, corrected per ``seed-errata.md``):

    A_i = R u_i,  u_i = [cos b_i, sin b_i, 0],  v_i = [-sin b_i, cos b_i, 0],  b_i = (i-1) pi/2
    B_i = A_i + L (cos q_i u_i + sin q_i e_z)              (app. 1 eq. 7, corrected)
    C_i = E + r u_i + (h + d_i s) e_z,  d = (0, 1, 0, 1)   (app. 1 eq. 9, d_i = p_i / p)
    f_i = |C_i - B_i|^2 - l^2 = 0                          (eq. 2.7 / app. 1 eq. 10)

Inverse kinematics (app. 1 eqs. 11-17, solved in the actuator frame): with c = C_i - A_i in
(u_i, v_i, e_z) coordinates, c_u cos q + c_z sin q = K = (L^2 + |c|^2 - l^2) / (2 L), so
q = atan2(c_z, c_u) + acos(K / sqrt(c_u^2 + c_z^2)); the ``+`` is the elbow-out branch (rear
arm below the horizontal, elbow outward), the physical one.

Differential kinematics (eqs. 2.8-2.10, corrected: the 4th column is d_i, the derivative with
respect to s, not p_i / pi which is the derivative with respect to alpha):

    J_x row i = [(C_i - B_i)^T, (z_Ci - z_Bi) d_i],   J_q = diag((C_i - B_i)^T t_i),
    t_i = dB_i/dq_i = L (-sin q_i u_i + cos q_i e_z),   X_dot = J q_dot,  J = J_x^-1 J_q.

Its derivative (eq. 2.11) follows from J_x J = J_q: J_dot = J_x^-1 (J_q_dot - J_x_dot J).
"""

from __future__ import annotations

from typing import Any, cast

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ConvergenceError, UnreachablePoseError
from veloce_mj.robot.params import CHAIN_ANGLES, DEFAULT_PARAMS, UPPER_CHAINS, VeloceParams

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]

_BETA = np.asarray(CHAIN_ANGLES, dtype=float)
#: u_i (4, 3): radial unit vector of chain i.
U: FloatArray = np.stack([np.cos(_BETA), np.sin(_BETA), np.zeros(4)], axis=1)
#: v_i (4, 3): tangential unit vector of chain i (parallel to the actuated axis).
V: FloatArray = np.stack([-np.sin(_BETA), np.cos(_BETA), np.zeros(4)], axis=1)
#: d_i (4,): 1 for the chains on the upper plate (2, 4), which moves with z + s.
D: FloatArray = np.asarray(UPPER_CHAINS, dtype=float)
#: e_z (3,): the vertical unit vector.
EZ: FloatArray = np.array([0.0, 0.0, 1.0])


def _batch(a: npt.ArrayLike) -> tuple[FloatArray, bool]:
    """(n, 4) float array from a (4,) or (n, 4) input; the flag says it was one sample."""
    a = np.asarray(a, dtype=float)
    if a.shape[-1] != 4 or a.ndim not in (1, 2):
        raise ValueError(f"expected shape (4,) or (n, 4), got {a.shape}")
    return np.atleast_2d(a), a.ndim == 1


def points_B(q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> FloatArray:
    """Elbow points B_i (n, 4, 3) or (4, 3), m, for joint angles q (4,) or (n, 4), rad."""
    qb, single = _batch(q)
    c, s = np.cos(qb)[..., None], np.sin(qb)[..., None]
    B: FloatArray = params.R * U + params.L * (c * U + s * EZ)
    return B[0] if single else B


def points_C(X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> FloatArray:
    """Plate attachment points C_i (n, 4, 3) or (4, 3), m, for poses X (4,) or (n, 4), m."""
    Xb, single = _batch(X)
    E = Xb[:, None, :3]
    C: FloatArray = E + params.r * U + (params.h + D * Xb[:, 3:4])[..., None] * EZ
    return C[0] if single else C


def ik(X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> FloatArray:
    """Inverse kinematics, elbow-out branch.

    Parameters
    ----------
    X : array_like
        Pose(s) [x, y, z, s], shape (4,) or (n, 4), m.
    params : VeloceParams, optional
        Robot parameters.

    Returns
    -------
    q : FloatArray
        Actuated joint angles, same shape as X, rad.

    Raises
    ------
    UnreachablePoseError
        A chain cannot reach its attachment point, the plate is above the base plane, or X is not
        finite (names chain, pose).
    """
    Xb, single = _batch(X)
    finite = np.isfinite(Xb).all(axis=1)
    if not finite.all():
        n = int(np.argmin(finite))
        raise UnreachablePoseError(
            f"pose X = {np.array2string(Xb[n], precision=4)} m is not finite",
            chain=0,
            pose=Xb[n].copy(),
        )
    C = points_C(Xb, params)
    above = C[..., 2] >= 0.0  # the plate's attachment points above the actuated axes' plane
    if above.any():
        n, i = np.argwhere(above)[0]
        raise UnreachablePoseError(
            f"pose X = {np.array2string(Xb[n], precision=4)} m puts chain {i + 1}'s plate "
            f"attachment above the base plane (z = {C[n, i, 2]:.4f} m >= 0): outside the "
            f"workspace",
            chain=int(i + 1),
            pose=Xb[n].copy(),
        )
    c = C - params.R * U  # (n, 4, 3), relative to A_i
    cu = np.einsum("nik,ik->ni", c, U)
    cz = c[..., 2]
    rho = np.hypot(cu, cz)
    K = (params.L**2 + np.einsum("nik,nik->ni", c, c) - params.l**2) / (2 * params.L)
    ratio = np.divide(K, rho, out=np.full_like(K, np.inf), where=rho > 0)
    bad = ~(np.abs(ratio) <= 1.0)
    if bad.any():
        n, i = np.argwhere(bad)[0]
        raise UnreachablePoseError(
            f"pose X = {np.array2string(Xb[n], precision=4)} m is unreachable by chain {i + 1} "
            f"(|K/rho| = {abs(ratio[n, i]):.4f} > 1)",
            chain=int(i + 1),
            pose=Xb[n].copy(),
        )
    q: FloatArray = np.arctan2(cz, cu) + np.arccos(ratio)
    q = (q + np.pi) % (2 * np.pi) - np.pi
    return q[0] if single else q


def constraint_residual(
    X: npt.ArrayLike, q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> FloatArray:
    """Loop-closure residuals f_i = |C_i - B_i|^2 - l^2 (eq. 2.7), shape (..., 4), m^2."""
    return _residual(points_C(X, params) - points_B(q, params), params)


def _residual(BC: FloatArray, params: VeloceParams) -> FloatArray:
    """f_i = |C_i - B_i|^2 - l^2 (..., 4), m^2, from the vectors C_i - B_i (..., 4, 3), m."""
    f: FloatArray = np.einsum("...k,...k->...", BC, BC) - params.l**2
    return f


def _parallel_jacobian(BC: FloatArray) -> FloatArray:
    """J_x (n, 4, 4), m, from the vectors C_i - B_i (n, 4, 3), m: row i is
    [(C_i - B_i)^T, (C_i - B_i)_z D_i] (eq. 2.9, corrected)."""
    Jx: FloatArray = np.concatenate([BC, (BC[..., 2] * D)[..., None]], axis=-1)
    return Jx


def jacobians(
    X: npt.ArrayLike, q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> tuple[FloatArray, FloatArray]:
    """Parallel and serial Jacobians (eqs. 2.9-2.10, corrected): J_x X_dot = J_q q_dot.

    Parameters
    ----------
    X : array_like
        Pose(s), (4,) or (n, 4), m.
    q : array_like
        Joint angles, same shape, rad.

    Returns
    -------
    J_x : FloatArray
        (4, 4) or (n, 4, 4), m.
    J_q : FloatArray
        (4, 4) or (n, 4, 4), m^2/rad (diagonal).
    """
    Xb, single = _batch(X)
    qb, _ = _batch(q)
    BC = points_C(Xb, params) - points_B(qb, params)  # (n, 4, 3)
    Jx = _parallel_jacobian(BC)
    t = _tangent(qb, params)
    Jq = np.zeros_like(Jx)
    idx = np.arange(4)
    Jq[:, idx, idx] = np.einsum("nik,nik->ni", BC, t)
    return (Jx[0], Jq[0]) if single else (Jx, Jq)


def _tangent(q: FloatArray, params: VeloceParams) -> FloatArray:
    """t_i = dB_i/dq_i (n, 4, 3), m/rad, for q (n, 4), rad."""
    t: FloatArray = params.L * (-np.sin(q)[..., None] * U + np.cos(q)[..., None] * EZ)
    return t


def jacobian(
    X: npt.ArrayLike, q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> FloatArray:
    """J = J_x^-1 J_q (eq. 2.8), X_dot = J q_dot; shape (4, 4) or (n, 4, 4), m/rad."""
    Jx, Jq = jacobians(X, q, params)
    # cast: numpy's stubs type solve() of float64 arrays as floating[Any]
    return cast(FloatArray, np.linalg.solve(Jx, Jq))


def jacobian_dot(
    X: npt.ArrayLike,
    q: npt.ArrayLike,
    X_dot: npt.ArrayLike,
    params: VeloceParams = DEFAULT_PARAMS,
) -> FloatArray:
    """Time derivative of J for a pose X (m) moving with X_dot (m/s); (4, 4) or (n, 4, 4), 1/s.

    From J_x J = J_q: J_dot = J_x^-1 (J_q_dot - J_x_dot J), with q_dot = J^-1 X_dot.
    """
    Xb, single = _batch(X)
    qb, _ = _batch(q)
    Xdb, _ = _batch(X_dot)
    Jx, Jq = jacobians(Xb, qb, params)
    J = np.linalg.solve(Jx, Jq)
    q_dot = np.linalg.solve(J, Xdb[..., None])[..., 0]
    t = _tangent(qb, params)
    BC = points_C(Xb, params) - points_B(qb, params)
    C_dot = Xdb[:, None, :3] + (D * Xdb[:, 3:4])[..., None] * EZ
    BC_dot = C_dot - t * q_dot[..., None]
    Jx_dot = _parallel_jacobian(BC_dot)  # J_x is linear in C_i - B_i
    t_dot = -params.L * q_dot[..., None] * (np.cos(qb)[..., None] * U + np.sin(qb)[..., None] * EZ)
    Jq_dot = np.zeros_like(Jx)
    idx = np.arange(4)
    Jq_dot[:, idx, idx] = np.einsum("nik,nik->ni", BC_dot, t) + np.einsum("nik,nik->ni", BC, t_dot)
    Jd = cast(FloatArray, np.linalg.solve(Jx, Jq_dot - Jx_dot @ J))  # numpy stubs: floating
    return Jd[0] if single else Jd


def fk(
    q: npt.ArrayLike,
    guess: npt.ArrayLike | None = None,
    params: VeloceParams = DEFAULT_PARAMS,
    tol: float = 1e-13,
    max_iter: int = 50,
) -> np.ndarray:
    """Forward kinematics: Newton's method on the four sphere equations (eq. 2.7).

    Parameters
    ----------
    q : array_like
        Joint angles (4,) or (n, 4), rad.
    guess : array_like or None, optional
        Starting pose(s), same shape, m; default: centre of the workspace.
    tol : float, optional
        Convergence tolerance on max |f_i|, m^2.

    Returns
    -------
    X : np.ndarray
        Pose(s) [x, y, z, s], m.

    Raises
    ------
    ConvergenceError
        Newton did not converge (pose outside the workspace or singular).
    """
    qb, single = _batch(q)
    if not np.isfinite(qb).all():
        raise ConvergenceError(
            f"forward kinematics: q = {np.array2string(qb, precision=4)} rad is not finite"
        )
    X = np.tile(HOME_POSE, (len(qb), 1)) if guess is None else _batch(guess)[0].copy()
    B = points_B(qb, params)  # fixed by q: computed once, not at every iteration
    for _ in range(max_iter):
        BC = points_C(X, params) - B  # the residual and J_x from one C_i - B_i
        f = _residual(BC, params)
        if np.all(np.abs(f) < tol) and np.all(np.isfinite(X)):
            return X[0] if single else X
        X = X - np.linalg.solve(2 * _parallel_jacobian(BC), f[..., None])[..., 0]
    raise ConvergenceError(
        f"forward kinematics did not converge for q = {np.array2string(qb, precision=4)} rad "
        f"(max |f| = {float(np.max(np.abs(f))):.2e} m^2 after {max_iter} iterations)"
    )


def joint_rates(
    X: npt.ArrayLike,
    q: npt.ArrayLike,
    X_dot: npt.ArrayLike,
    X_ddot: npt.ArrayLike,
    params: VeloceParams = DEFAULT_PARAMS,
) -> tuple[FloatArray, FloatArray]:
    """Joint velocity and acceleration from Cartesian ones (analytically, eqs. 2.8, 2.11).

    q_dot = J^-1 X_dot,  q_ddot = J^-1 (X_ddot - J_dot q_dot). Inputs (4,) or (n, 4): X in m,
    q in rad, X_dot in m/s, X_ddot in m/s^2; outputs shaped as X, rad/s and rad/s^2.
    """
    Xb, single = _batch(X)
    qb, _ = _batch(q)
    Xd, _ = _batch(X_dot)
    Xdd, _ = _batch(X_ddot)
    J = jacobian(Xb, qb, params)
    q_dot = cast(FloatArray, np.linalg.solve(J, Xd[..., None])[..., 0])
    Jd = jacobian_dot(Xb, qb, Xd, params)
    rhs = Xdd - np.einsum("nij,nj->ni", Jd, q_dot)
    q_ddot = cast(FloatArray, np.linalg.solve(J, rhs[..., None])[..., 0])
    return (q_dot[0], q_ddot[0]) if single else (q_dot, q_ddot)


def singularity_measures(
    X: npt.ArrayLike, q: npt.ArrayLike | None = None, params: VeloceParams = DEFAULT_PARAMS
) -> dict[str, float] | dict[str, FloatArray]:
    """Singularity indicators at pose(s) X (section 2.8).

    Returns a dict of arrays (scalars for a single pose):
        ``det_Jx`` (m^4; 0 at a parallel singularity), ``det_Jq`` (m^8/rad^4; 0 at a serial
        singularity), ``cond_J`` (2-norm condition number of J = J_x^-1 J_q, mixed units
        m vs rad, so only comparable between poses), ``internal`` (eq. 2.23, dimensionless,
        0 at an internal singularity of the two-part plate).

    Eq. 2.23 reads (((d_1 x l_1) x (d_2 x l_2)) x ((d_3 x l_3) x (d_4 x l_4)))^T e_z != 0 with
    d_i "the vectors linking the two opposite parts of the travelling platform" and l_i the
    forearm vectors. Here d_i is the plate-side bar of parallelogram i (unit v_i, the
    direction joining its two rod ends) and l_i the unit vector B_i -> C_i, so that d_i x l_i
    is the axis of the moment parallelogram i can transmit; the value is dimensionless.
    The chains are paired by plate part, (1, 3) on the lower and (2, 4) on the upper part:
    m_1 x m_3 is the axis about which the lower part's own chains leave it free, m_2 x m_4 the
    upper part's, and the plate is locked unless the two coincide (the printed pairing (1, 2),
    (3, 4) follows a numbering where chains 1 and 2 share a part; with the thesis' chain
    angles it vanishes identically at every centred pose, which is not singular).
    """
    Xb, single = _batch(X)
    qb = ik(Xb, params) if q is None else _batch(q)[0]
    Jx, Jq = jacobians(Xb, qb, params)
    J = np.linalg.solve(Jx, Jq)
    BC = points_C(Xb, params) - points_B(qb, params)
    lu = BC / np.linalg.norm(BC, axis=-1, keepdims=True)
    m = np.cross(V[None], lu)  # (n, 4, 3)
    internal = np.cross(np.cross(m[:, 0], m[:, 2]), np.cross(m[:, 1], m[:, 3]))[:, 2]
    out: dict[str, FloatArray] = {
        "det_Jx": np.linalg.det(Jx),
        "det_Jq": np.linalg.det(Jq),
        "cond_J": np.linalg.cond(J),
        "internal": internal,
    }
    return {k: float(v[0]) for k, v in out.items()} if single else out


def rod_angles(
    X: npt.ArrayLike, q: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> FloatArray:
    """Universal-joint angles (a1, a2) of each forearm rod at pose X, joint angles q.

    The rod frame, at zero angles, is the rear-arm frame translated to the elbow, with the rod
    along -z. The universal joint rotates first about y (parallel to the actuated axis v_i)
    by a1, then about the rotated x by a2, giving the rod direction
    d = [-cos a2 sin a1, sin a2, -cos a2 cos a1] in the rear-arm frame. Both rods of a
    parallelogram share the angles.

    Returns
    -------
    FloatArray
        (4, 2) or (n, 4, 2) array of (a1, a2), rad.
    """
    Xb, single = _batch(X)
    qb, _ = _batch(q)
    BC = points_C(Xb, params) - points_B(qb, params)
    d = BC / params.l
    # Rear-arm frame axes in the world: x' = cos q u + sin q z, y' = v, z' = -sin q u + cos q z.
    c, s = np.cos(qb)[..., None], np.sin(qb)[..., None]
    ex = c * U + s * EZ
    ez = -s * U + c * EZ
    dx = np.einsum("nik,nik->ni", d, ex)
    dy = np.einsum("nik,ik->ni", d, V)
    dz = np.einsum("nik,nik->ni", d, ez)
    a2 = np.arcsin(np.clip(dy, -1, 1))
    a1 = np.arctan2(-dx, -dz)
    out: FloatArray = np.stack([a1, a2], axis=-1)
    return out[0] if single else out


#: Default home pose of the model (``home`` keyframe), m: centre of the Appendix 6 workspace.
HOME_POSE: FloatArray = np.array([0.0, 0.0, -0.65, 0.0])


def joint_values(X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS) -> dict[str, float]:
    """Every joint of ``models/veloce.xml`` at pose X (4,), by name (rad or m).

    The plate's ball joint is absent (identity: the plate does not tilt); the slides take
    (x, y, z), the screw slide s and its hinge alpha = (pi / p) s (eq. 2.1).
    """
    from veloce_mj.robot import names

    Xa = np.asarray(X, dtype=float)
    q = ik(Xa, params)
    ab = rod_angles(Xa, q, params)
    values = dict(zip(names.ACTUATED_JOINTS, q.tolist(), strict=True))
    for n, i in enumerate(names.CHAINS):
        for k in names.RODS:
            ju, jv = names.rod_joints(i, k)
            values[ju], values[jv] = float(ab[n, 0]), float(ab[n, 1])
    values.update(zip(names.PLATE_SLIDES, Xa[:3].tolist(), strict=True))
    values[names.SCREW_SLIDE] = float(Xa[3])
    values[names.SCREW_HINGE] = float(Xa[3] * params.screw_ratio)
    return values


def configuration(
    model: Any, X: npt.ArrayLike, params: VeloceParams = DEFAULT_PARAMS
) -> FloatArray:
    """Full MuJoCo configuration qpos (model.nq,) with every loop closed at pose X (m).

    ``model`` is a ``mujoco.MjModel`` of ``models/veloce.xml``; it is only read by name
    (duck-typed, so this module does not import mujoco).
    """
    from veloce_mj.robot import names

    qpos = np.array(model.qpos0, dtype=float)
    for name, value in joint_values(X, params).items():
        qpos[model.joint(name).qposadr[0]] = value
    adr = model.joint(names.PLATE_BALL).qposadr[0]
    qpos[adr : adr + 4] = (1.0, 0.0, 0.0, 0.0)
    return qpos
