"""The common interface of the three dynamic models, and the closed-loop projection they share.

Every model gives the joint-space dynamics of VELOCE in the thesis' form (eq. 2.20)

    M(q) q_ddot + C(q, q_dot) q_dot + G(q) = Gamma

for the actuated joint angles q (4,), rad, q_dot in rad/s, q_ddot in rad/s^2, torques Gamma in
N m: M is (4, 4) in kg m^2, C (4, 4) in kg m^2/s, G (4,) in N m. Every function exists for one
sample (shape (4,)) and for a batch over a trajectory (shape (n, 4)); the batched forms are
what the engine calls once per run to precompute the feed-forward (``feedforward``); per-step
control code only reads the precomputed array.

Multibody projection (used by :mod:`~veloce_mj.dynamics.pinocchio_dynamics` and
:mod:`~veloce_mj.dynamics.mujoco_dynamics`). The tree of ``models/veloce.xml`` has nv = 28
velocities v, of which the actuated ones are v_a = q_dot; the 8 rod-end ``connect`` points and
the helical coupling alpha_dot = (pi/p) s_dot (eq. 2.1) give the constraint Jacobian
J_c (25, 28), rank 24 (the parallelograms lock the plate's yaw twice). Its passive part
J_p (25, 24) has full column rank away from singularities, so

    J_c v = J_a q_dot + J_p v_p = 0   =>   v = Phi(q) q_dot,   Phi = [I; -J_p^+ J_a]  (28, 4)

(Phi is the map the issue calls G; here G is the gravity). The least-squares pseudo-inverse
J_p^+ = R^-1 Q^T (thin QR) is exact because the redundant row is consistent. Differentiating
the constraint J_c v = 0 in time,

    J_c v_dot + J_c_dot v = 0   =>   v_dot = Phi q_ddot + Phi_dot q_dot,
    Phi_dot q_dot = [0; -J_p^+ gamma],  gamma = J_c_dot v  (the constraint drift, m/s^2).

The tree dynamics M_f v_dot + h(q, v) = S^T Gamma + J_c^T lambda projected with Phi^T
(Phi^T J_c^T = 0, Phi^T S^T = I) give the reduced model:

    M = Phi^T M_f Phi,   C q_dot = Phi^T (h - g_f + M_f Phi_dot q_dot),   G = Phi^T g_f.

Units throughout: m, rad, s, kg, N m.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ParameterError
from veloce_mj.robot import kinematics, names
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

if TYPE_CHECKING:
    from veloce_mj.trajectory import Trajectory

#: A float64 array (shapes and units in each docstring).
FloatArray = npt.NDArray[np.float64]
#: An integer array of qpos/qvel addresses.
IdArray = npt.NDArray[np.int_]


#: Samples per call of the batched engines (Pinocchio, MuJoCo, the regressor): bounds the
#: temporaries at no cost in speed.
CHUNK = 1024


def batch_slices(n: int, size: int = CHUNK) -> Iterator[slice]:
    """Slices of at most ``size`` samples covering ``range(n)``, in order."""
    return (slice(i, min(i + size, n)) for i in range(0, n, size))


def as_batch(a: npt.ArrayLike, name: str, n: int | None = None) -> tuple[FloatArray, bool]:
    """(n, 4) float array from a (4,) or (n, 4) input; the flag says the input was one sample.

    Raises
    ------
    ParameterError
        Wrong shape, a row count other than ``n``, or non-finite values.
    """
    arr = np.asarray(a, dtype=float)
    if arr.ndim not in (1, 2) or arr.shape[-1] != 4:
        raise ParameterError(f"{name} must have shape (4,) or (n, 4), got {arr.shape}")
    single = arr.ndim == 1
    arr = np.atleast_2d(arr)
    if n is not None and len(arr) != n:
        raise ParameterError(f"{name} has {len(arr)} rows, expected {n}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains non-finite values")
    return arr, single


class Dynamics(ABC):
    """Joint-space dynamics of VELOCE (eq. 2.20), one sample or a batch.

    Subclasses implement the four batched primitives; the single-sample methods and the
    inverse dynamics follow. Poses X = [x, y, z, s] (m) may be passed along with q to skip the
    forward kinematics (``feedforward`` passes the trajectory's own X).

    Attributes
    ----------
    name : str
        Short model name used in reports (``thesis``, ``corrected``, ``pinocchio``, ``mujoco``).
    params : VeloceParams
        The robot parameters the model was built from.
    """

    name = "dynamics"

    def __init__(self, params: VeloceParams = DEFAULT_PARAMS) -> None:
        if not isinstance(params, VeloceParams):
            raise ParameterError(f"params must be a VeloceParams, got {type(params).__name__}")
        self.params = params

    # -- batched primitives -------------------------------------------------------------
    @abstractmethod
    def mass_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        """M(q) for q (n, 4) rad: (n, 4, 4), kg m^2 (symmetric positive definite)."""

    @abstractmethod
    def gravity_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        """G(q) for q (n, 4) rad: (n, 4), N m (the static holding torque)."""

    @abstractmethod
    def coriolis_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """C(q, q_dot) q_dot for q (n, 4) rad, q_dot (n, 4) rad/s: (n, 4), N m."""

    @abstractmethod
    def coriolis_matrix_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """C(q, q_dot) (n, 4, 4), kg m^2/s, with C q_dot = :meth:`coriolis_batch`."""

    def inverse_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """Inverse dynamics Gamma = M q_ddot + C q_dot + G (eq. 2.20, Gamma_d = 0).

        Parameters
        ----------
        q, q_dot, q_ddot : array_like
            (n, 4) joint angles (rad), rates (rad/s), accelerations (rad/s^2).
        X : array_like or None, optional
            Optional (n, 4) poses matching q (m); computed by forward kinematics if None.

        Returns
        -------
        FloatArray
            (n, 4) joint torques, N m.
        """
        qb, qd, qdd, X = self.states(q, q_dot, q_ddot, X=X)
        M = self.mass_batch(qb, X)
        tau: FloatArray = (
            np.einsum("nij,nj->ni", M, qdd)
            + self.coriolis_batch(qb, qd, X)
            + self.gravity_batch(qb, X)
        )
        return tau

    def terms_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M (n, 4, 4), G (n, 4), Gamma (n, 4)) together, for comparisons along a trajectory.

        Subclasses override it to share the per-sample work; the default calls
        :meth:`mass_batch`, :meth:`gravity_batch` and :meth:`inverse_batch`.
        """
        qb, X = self.states(q, X=X)
        return (
            self.mass_batch(qb, X),
            self.gravity_batch(qb, X),
            self.inverse_batch(qb, q_dot, q_ddot, X),
        )

    def feedforward(self, trajectory: Trajectory) -> FloatArray:
        """Feed-forward torque (n, 4), N m, along a :class:`~veloce_mj.trajectory.Trajectory`.

        Uses the trajectory's q, q_dot, q_ddot (n, 4) and its poses X (no forward
        kinematics). Precompute this once per run; per-step code indexes the result.
        """
        return self.inverse_batch(trajectory.q, trajectory.q_dot, trajectory.q_ddot, X=trajectory.X)

    # -- single sample ------------------------------------------------------------------
    def M(self, q: npt.ArrayLike) -> FloatArray:
        """Mass matrix (4, 4), kg m^2, at joint angles q (4,), rad."""
        return self._one(self.mass_batch, q)

    def C(self, q: npt.ArrayLike, q_dot: npt.ArrayLike) -> FloatArray:
        """Coriolis/centrifugal matrix (4, 4), kg m^2/s: C(q, q_dot) q_dot is the torque."""
        return self._one(self.coriolis_matrix_batch, q, q_dot)

    def G(self, q: npt.ArrayLike) -> FloatArray:
        """Gravity torque (4,), N m, at q (4,), rad."""
        return self._one(self.gravity_batch, q)

    def coriolis(self, q: npt.ArrayLike, q_dot: npt.ArrayLike) -> FloatArray:
        """C(q, q_dot) q_dot (4,), N m."""
        return self._one(self.coriolis_batch, q, q_dot)

    def inverse(self, q: npt.ArrayLike, q_dot: npt.ArrayLike, q_ddot: npt.ArrayLike) -> FloatArray:
        """Torque (4,), N m, for q (rad), q_dot (rad/s), q_ddot (rad/s^2), each (4,)."""
        return self._one(self.inverse_batch, q, q_dot, q_ddot)

    def _one(self, func: Callable[..., FloatArray], *arrays: npt.ArrayLike) -> FloatArray:
        """``func`` (a batched primitive) on one sample: each array (4,), the result's row 0."""
        rows = []
        for k, a in enumerate(arrays):
            arr, single = as_batch(a, ("q", "q_dot", "q_ddot")[k])
            if not single or len(arr) != 1:
                raise ParameterError(f"expected one sample of shape (4,), got {np.shape(a)}")
            rows.append(arr)
        one: FloatArray = func(*rows)[0]
        return one

    # -- helpers ------------------------------------------------------------------------
    def states(
        self, q: npt.ArrayLike, *rates: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> tuple[FloatArray, ...]:
        """``q``, the ``rates`` (q_dot, then q_ddot) and the poses as (n, 4) batches: rad,
        rad/s, rad/s^2 (each checked against q's length) and m (``X`` if given, else FK(q)).

        Raises
        ------
        ParameterError
            Bad shapes or non-finite values.
        ConvergenceError
            The forward kinematics failed (q outside the workspace).
        """
        if len(rates) > 2:
            raise TypeError(f"states takes q_dot and q_ddot at most, got {len(rates)} rates")
        qb, _ = as_batch(q, "q")
        names = ("q_dot", "q_ddot")[: len(rates)]
        batches = [as_batch(r, name, len(qb))[0] for r, name in zip(rates, names, strict=True)]
        return (qb, *batches, self.poses(qb, X))

    def poses(self, q: FloatArray, X: npt.ArrayLike | None = None) -> FloatArray:
        """Poses X (n, 4), m, for joint angles q (n, 4): ``X`` if given, else FK(q).

        Raises
        ------
        ConvergenceError
            The forward kinematics failed (q outside the workspace).
        """
        if X is not None:
            Xb, _ = as_batch(X, "X", len(q))
            return Xb
        return np.atleast_2d(kinematics.fk(q, params=self.params))

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"


# ----------------------------------------------------------------------------- multibody


class JointLayout:
    """Addresses of every joint of ``models/veloce.xml`` in qpos/qvel, resolved by name.

    MuJoCo and Pinocchio order the joints identically (``tests/test_model.py``); only the
    ball quaternion differs (w, x, y, z in MuJoCo, x, y, z, w in Pinocchio).

    Parameters
    ----------
    mj_model : Any
        A ``mujoco.MjModel`` of the file (read by name only; mujoco is untyped).
    """

    def __init__(self, mj_model: Any) -> None:
        m = mj_model
        self.nq, self.nv = int(m.nq), int(m.nv)

        def jq(n: str) -> int:
            return int(m.joint(n).qposadr[0])

        def jd(n: str) -> int:
            return int(m.joint(n).dofadr[0])

        self.q_adr: IdArray = np.array([jq(n) for n in names.ACTUATED_JOINTS])
        self.dof_a: IdArray = np.array([jd(n) for n in names.ACTUATED_JOINTS])
        self.dof_p: IdArray = np.array(
            [i for i in range(self.nv) if i not in set(self.dof_a.tolist())]
        )
        self.rod_adr: IdArray = np.array(
            [[[jq(j) for j in names.rod_joints(i, k)] for k in names.RODS] for i in names.CHAINS]
        )  # (4, 2, 2): chain, rod, (u, v)
        self.slide_adr: IdArray = np.array([jq(n) for n in names.PLATE_SLIDES])
        self.slide_dof: IdArray = np.array([jd(n) for n in names.PLATE_SLIDES])
        self.ball_adr = jq(names.PLATE_BALL)
        self.ball_dof = jd(names.PLATE_BALL)
        self.s_adr = jq(names.SCREW_SLIDE)
        self.alpha_adr = jq(names.SCREW_HINGE)
        self.s_dof = jd(names.SCREW_SLIDE)
        self.alpha_dof = jd(names.SCREW_HINGE)
        self.qpos0: FloatArray = np.array(m.qpos0, dtype=float)

    def configurations(
        self, X: npt.ArrayLike, params: VeloceParams, quaternion: str = "wxyz"
    ) -> FloatArray:
        """Full configurations (n, nq) with every loop closed at poses X (n, 4), m.

        The batched equivalent of :func:`veloce_mj.robot.kinematics.configuration` (same joint
        values: IK angles, rod universal-joint angles, plate slides, s, alpha = (pi/p) s,
        identity ball); ``quaternion`` is ``"wxyz"`` (MuJoCo) or ``"xyzw"`` (Pinocchio).
        """
        Xb = np.atleast_2d(np.asarray(X, dtype=float))
        q = kinematics.ik(Xb, params)
        ab = kinematics.rod_angles(Xb, q, params)  # (n, 4, 2)
        Q = np.tile(self.qpos0, (len(Xb), 1))
        Q[:, self.q_adr] = q
        for c in range(4):
            for r in range(2):
                Q[:, self.rod_adr[c, r]] = ab[:, c, :]
        Q[:, self.slide_adr] = Xb[:, :3]
        Q[:, self.s_adr] = Xb[:, 3]
        Q[:, self.alpha_adr] = Xb[:, 3] * params.screw_ratio
        quat = (1.0, 0.0, 0.0, 0.0) if quaternion == "wxyz" else (0.0, 0.0, 0.0, 1.0)
        Q[:, self.ball_adr : self.ball_adr + 4] = quat
        return Q

    def helical_row(self, params: VeloceParams) -> FloatArray:
        """Constraint row (nv,) of the helical coupling alpha = (pi/p) s (eq. 2.1).

        Written as (p/pi) alpha_dot - s_dot = 0 (coefficients p/pi m/rad and -1), a velocity
        in m/s like the loop rows, which keeps J_c well scaled.
        """
        row = np.zeros(self.nv)
        row[self.alpha_dof] = 1.0 / params.screw_ratio
        row[self.s_dof] = -1.0
        return row


def velocity_map(
    Jc: FloatArray, layout: JointLayout, rcond: float = 1e-9
) -> tuple[FloatArray, FloatArray]:
    """Phi (n, nv, 4) and the passive pseudo-inverse J_p^+ (n, nv - 4, m) from J_c (n, m, nv).

    Phi maps q_dot (rad/s) to the full tree velocity v; J_p^+ = R^-1 Q^T from the thin QR of
    the passive columns J_p (exact for the consistent, rank-deficient row set).

    Raises
    ------
    ParameterError
        J_p is (numerically) rank deficient: the pose is singular.
    """
    Ja = Jc[:, :, layout.dof_a]
    Jp = Jc[:, :, layout.dof_p]
    Qm, R = np.linalg.qr(Jp)
    diag = np.abs(np.diagonal(R, axis1=1, axis2=2))
    if np.any(diag.min(axis=1) < rcond * diag.max(axis=1)):
        k = int(np.argmin(diag.min(axis=1) / diag.max(axis=1)))
        raise ParameterError(
            f"passive constraint Jacobian is singular at sample {k}: the pose "
            "is at a singularity of the closed chains"
        )
    P = np.linalg.solve(R, np.swapaxes(Qm, 1, 2))  # (n, nv-4, m)
    Phi = np.zeros((len(Jc), layout.nv, 4))
    Phi[:, layout.dof_a, :] = np.eye(4)
    Phi[:, layout.dof_p, :] = -P @ Ja
    return Phi, P


def project(Phi: FloatArray, Mf: FloatArray) -> FloatArray:
    """Phi^T M_f Phi (n, 4, 4), symmetrized, for Phi (n, nv, 4) and M_f (n, nv, nv)."""
    M = np.swapaxes(Phi, 1, 2) @ Mf @ Phi
    return 0.5 * (M + np.swapaxes(M, 1, 2))


def project_force(Phi: FloatArray, f: FloatArray) -> FloatArray:
    """Phi^T f (n, 4) for generalized forces f (n, nv)."""
    out: FloatArray = np.einsum("nvi,nv->ni", Phi, f)
    return out
