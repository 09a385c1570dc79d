"""Closed-loop multibody dynamics of VELOCE from Pinocchio, projected on the actuated joints.

Built from ``models/veloce.xml`` (:attr:`veloce_mj.robot.model.VeloceModel.pinocchio`): the tree
(nq 29, nv 28) and the 8 parsed rod-end point constraints (``CONTACT_3D``). Pinocchio's MJCF
parser ignores the ``<equality><joint>`` helical coupling, so its row
(p/pi) alpha_dot - s_dot = 0 (eq. 2.1, scaled to m/s like the loop rows) is added by hand.

Constraint Jacobian and drift. For each parsed constraint k (joint1, placement1 on the rod;
joint2, placement2 on the plate) two frames are added at the two anchor points; the world
Jacobian rows are

    J_c[k] = J_lin(p1) - J_lin(p2)    (3, 28), LOCAL_WORLD_ALIGNED linear parts, m/rad or 1,

which spans the same constraint as ``pin.getConstraintsJacobian`` (that one is expressed in
the contact frame 1, J_local = R1^T J_c[k]; ``tests/test_dynamics.py`` checks the identity).
The drift gamma = J_c_dot v (m/s^2) is the difference of the classical accelerations of the
two anchor points at zero tree acceleration (``forwardKinematics(q, v, 0)``,
``getFrameClassicalAcceleration``): analytic, no finite differences. The helical row is
linear with constant coefficients, so its drift is zero.

Reduced model (derivation in :mod:`veloce_mj.dynamics.base`), with Phi (28, 4) the map from
q_dot to the tree velocity, v = Phi q_dot and Phi_dot q_dot = [0; -J_p^+ gamma]:

    M = Phi^T M_f Phi                                   (M_f from pin.crba, kg m^2)
    G = Phi^T g_f                                       (pin.computeGeneralizedGravity, N m)
    C q_dot = Phi^T (rnea(q, v, Phi_dot q_dot) - g_f)   (N m)
    Gamma = Phi^T rnea(q, v, Phi q_ddot + Phi_dot q_dot)

C matrix: the Christoffel matrix of the reduced M. At fixed q, c(u) = C(q, u) u is exactly
quadratic in u, c(u) = B(u, u) with B_i(u, w) = sum_jk Gamma_ijk u_j w_k (Christoffel symbols
of the first kind of M, symmetric in j, k); the polarization identity gives it exactly:

    C[:, j] = B(e_j, q_dot) = (c(q_dot + e_j) - c(q_dot - e_j)) / 4.

For the Christoffel C, M_dot - 2C is skew-symmetric (tested, and C is tested against a
finite-difference Christoffel reference of the reduced M). The projection
Phi^T (C_f Phi + M_f Phi_dot) with Pinocchio's own C_f would be skew too, but
``computeCoriolisMatrix`` and ``getFrameJacobianTimeVariation`` are wrong for the composite
joints the MJCF parser creates (universal joints; plate slides + ball) in Pinocchio 4.1:
for a random tree velocity, C_f v + g_f differs from ``nonLinearEffects``, and the Jacobian
time variation from a finite difference, by far more than round-off on this model (cf.
pinocchio issues #2053, #2519; ``tests/test_dynamics.py`` keeps a canary of it),
while ``rnea``/``crba``/``forwardKinematics`` agree with MuJoCo to 1e-13. Only those are used.

The inverse dynamics takes a different path (one rnea per sample) from M and G, so their
consistency is a real check.

Performance: per sample, 2 passes (Jacobians; forward kinematics + 16 classical
accelerations + rnea) plus batched numpy for the QR solves; the trajectory is
processed in chunks of :data:`CHUNK` samples to bound memory. The feed-forward precompute
along a trajectory is timed by ``veloce bench`` (``docs/performance.md``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import (
    Dynamics,
    FloatArray,
    JointLayout,
    batch_slices,
    project,
    project_force,
    velocity_map,
)
from veloce_mj.errors import ModelError
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams


class PinocchioDynamics(Dynamics):
    """Reduced (actuated-joint) dynamics of the closed-chain Pinocchio model.

    Parameters
    ----------
    model_path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).
    params : VeloceParams, optional
        Parameters the file was generated from (kinematics and the screw ratio).

    Raises
    ------
    ModelError
        The file is missing, or its trees/constraints are not the VELOCE layout.
    """

    name = "pinocchio"

    def __init__(
        self, model_path: str | Path | None = None, params: VeloceParams = DEFAULT_PARAMS
    ) -> None:
        import pinocchio as pin

        from veloce_mj.robot.model import VeloceModel

        super().__init__(params)
        self._pin = pin
        vm = VeloceModel(model_path, params)
        self.model_path = vm.path
        self.layout = JointLayout(vm.mj)
        pmodel, cmodels = vm.pinocchio
        if pmodel.nq != self.layout.nq or pmodel.nv != self.layout.nv:
            raise ModelError(
                f"Pinocchio parsed nq/nv = {pmodel.nq}/{pmodel.nv}, MuJoCo "
                f"{self.layout.nq}/{self.layout.nv}: the files disagree"
            )
        if len(cmodels) != 8:
            raise ModelError(f"expected 8 loop constraints in {vm.path}, parsed {len(cmodels)}")
        self.pin_model = pmodel.copy()
        self.constraint_models = cmodels
        self.frames: list[tuple[int, ...]] = []  # (rod-side, plate-side) frame ids per loop
        for k, c in enumerate(cmodels):
            pair: list[int] = []
            for side, (joint, placement) in enumerate(
                ((c.joint1_id, c.joint1_placement), (c.joint2_id, c.joint2_placement))
            ):
                frame = pin.Frame(
                    f"loop_anchor_{k}_{side + 1}", joint, placement, pin.FrameType.OP_FRAME
                )
                pair.append(self.pin_model.addFrame(frame))
            self.frames.append(tuple(pair))
        self.pin_data = self.pin_model.createData()
        self.n_rows = 3 * len(cmodels) + 1
        self._helical = self.layout.helical_row(params)

    # -- per-sample passes (Pinocchio) --------------------------------------------------
    def configurations(self, X: FloatArray) -> FloatArray:
        """Pinocchio configurations (n, 29) (xyzw quaternion) at poses X (n, 4), m."""
        return self.layout.configurations(X, self.params, quaternion="xyzw")

    def constraint_jacobians(
        self, Q: FloatArray, mass: bool = False, gravity: bool = False
    ) -> tuple[FloatArray, FloatArray | None, FloatArray | None]:
        """J_c (n, 25, 28) at configurations Q (n, 29); M_f (n, 28, 28), kg m^2, if ``mass``
        and g_f (n, 28), N m, if ``gravity`` (else None)."""
        pin, m, d = self._pin, self.pin_model, self.pin_data
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        n = len(Q)
        Jc = np.empty((n, self.n_rows, m.nv))
        Jc[:, -1] = self._helical
        Mf: FloatArray | None = np.empty((n, m.nv, m.nv)) if mass else None
        gf: FloatArray | None = np.empty((n, m.nv)) if gravity else None
        for k in range(n):
            qk = Q[k]
            pin.computeJointJacobians(m, d, qk)
            for c, (f1, f2) in enumerate(self.frames):
                Jc[k, 3 * c : 3 * c + 3] = (
                    pin.getFrameJacobian(m, d, f1, LWA)[:3]
                    - pin.getFrameJacobian(m, d, f2, LWA)[:3]
                )
            if Mf is not None:  # mass
                Mf[k] = pin.crba(m, d, qk)
            if gf is not None:  # gravity
                gf[k] = pin.computeGeneralizedGravity(m, d, qk)
        if Mf is not None:  # crba fills the upper triangle only
            Mf = np.triu(Mf) + np.swapaxes(np.triu(Mf, 1), 1, 2)
        return Jc, Mf, gf

    def drift_terms(
        self,
        Q: FloatArray,
        Phi: FloatArray,
        P: FloatArray,
        U: FloatArray,
        A: FloatArray | None = None,
        gravity: FloatArray | None = None,
    ) -> FloatArray:
        """Per sample: tree velocity, constraint drift and one rnea, for joint rates U (n, 4).

        With v = Phi u: gamma = J_c_dot v from the classical accelerations of the anchor
        points at zero tree acceleration (``forwardKinematics(q, v, 0)`` then
        ``getFrameClassicalAcceleration``, m/s^2), a0 = Phi_dot u = [0; -J_p^+ gamma], and

            tau_f = rnea(q, v, a0 + A)      (A: extra tree acceleration (n, 28), default 0)

        minus ``gravity`` (n, 28) if given. Returns Phi^T tau_f (n, 4), N m.

        (``getFrameJacobianTimeVariation`` and ``computeCoriolisMatrix`` are not used: with
        the composite joints the MJCF parser makes (universal joints, plate slides + ball)
        they disagree with ``rnea``/``forwardKinematics`` in Pinocchio 4.1, far beyond
        round-off here, cf. pinocchio issues #2519 and #2053.)
        """
        pin, m, d = self._pin, self.pin_model, self.pin_data
        zero = np.zeros(m.nv)
        V = np.einsum("nvi,ni->nv", Phi, U)
        out = np.empty((len(Q), 4))
        for k in range(len(Q)):
            qk, vk = Q[k], V[k]
            a = self.with_drift(d, qk, vk, zero if A is None else A[k], P[k])
            tau_f = pin.rnea(m, d, qk, vk, a)
            if gravity is not None:
                tau_f = tau_f - gravity[k]
            out[k] = Phi[k].T @ tau_f
        return out

    def with_drift(
        self, data: Any, q: FloatArray, v: FloatArray, a: FloatArray, P: FloatArray
    ) -> FloatArray:
        """The tree acceleration ``a`` (28,) plus Phi_dot u = [0; -P gamma] at the tree
        configuration ``q`` (29,) and velocity ``v`` (28,), with ``P`` (k, 24) the passive
        map of :func:`~veloce_mj.dynamics.base.velocity_map` (see :meth:`drift_terms`).

        gamma is the loops' drift J_c_dot v, from the anchor points' classical accelerations
        at zero tree acceleration (``forwardKinematics(q, v, 0)`` on the Pinocchio ``data``
        given, which it leaves at that state); the helical row has constant coefficients, so
        its drift is 0.
        """
        pin, m = self._pin, self.pin_model
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        pin.forwardKinematics(m, data, q, v, np.zeros(m.nv))
        pin.updateFramePlacements(m, data)
        gamma = np.zeros(self.n_rows)
        for c, (f1, f2) in enumerate(self.frames):
            gamma[3 * c : 3 * c + 3] = (
                pin.getFrameClassicalAcceleration(m, data, f1, LWA)
                - pin.getFrameClassicalAcceleration(m, data, f2, LWA)
            ).linear
        out = a.copy()
        out[self.layout.dof_p] -= P @ gamma
        return out

    # -- reduced model ------------------------------------------------------------------
    def mass_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        qb, Xb = self.states(q, X=X)
        out = np.empty((len(qb), 4, 4))
        for sl in batch_slices(len(qb)):
            Jc, Mf, _ = self.constraint_jacobians(self.configurations(Xb[sl]), mass=True)
            assert Mf is not None  # mass=True
            out[sl] = project(velocity_map(Jc, self.layout)[0], Mf)
        return out

    def gravity_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        qb, Xb = self.states(q, X=X)
        out = np.empty((len(qb), 4))
        for sl in batch_slices(len(qb)):
            Jc, _, gf = self.constraint_jacobians(self.configurations(Xb[sl]), gravity=True)
            assert gf is not None  # gravity=True
            out[sl] = project_force(velocity_map(Jc, self.layout)[0], gf)
        return out

    def coriolis_matrix_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """Christoffel matrix of the reduced M (n, 4, 4), kg m^2/s, by polarization.

        c(u) = Phi^T (rnea(q, Phi u, Phi_dot u) - g_f) is exactly quadratic in u at fixed q,
        c(u) = B(u, u) with B the Christoffel form of M, so
        C[:, j] = B(e_j, q_dot) = (c(q_dot + e_j) - c(q_dot - e_j)) / 4 exactly.
        """
        qb, qd, Xb = self.states(q, q_dot, X=X)
        out = np.empty((len(qb), 4, 4))
        for sl in batch_slices(len(qb)):
            Q = self.configurations(Xb[sl])
            Jc, _, gf = self.constraint_jacobians(Q, gravity=True)
            Phi, P = velocity_map(Jc, self.layout)
            for j in range(4):
                e = np.zeros(4)
                e[j] = 1.0
                plus = self.drift_terms(Q, Phi, P, qd[sl] + e, gravity=gf)
                minus = self.drift_terms(Q, Phi, P, qd[sl] - e, gravity=gf)
                out[sl, :, j] = (plus - minus) / 4.0
        return out

    def coriolis_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """C q_dot = Phi^T (rnea(q, v, Phi_dot q_dot) - g_f) (n, 4), N m."""
        qb, qd, Xb = self.states(q, q_dot, X=X)
        out = np.empty((len(qb), 4))
        for sl in batch_slices(len(qb)):
            Q = self.configurations(Xb[sl])
            Jc, _, gf = self.constraint_jacobians(Q, gravity=True)
            Phi, P = velocity_map(Jc, self.layout)
            out[sl] = self.drift_terms(Q, Phi, P, qd[sl], gravity=gf)
        return out

    def inverse_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """Gamma = Phi^T rnea(q, v, Phi q_ddot + Phi_dot q_dot) (n, 4), N m (see module doc)."""
        qb, qd, qdd, Xb = self.states(q, q_dot, q_ddot, X=X)
        out = np.empty((len(qb), 4))
        for sl in batch_slices(len(qb)):
            Q = self.configurations(Xb[sl])
            Jc, _, _ = self.constraint_jacobians(Q)
            Phi, P = velocity_map(Jc, self.layout)
            A = np.einsum("nvi,ni->nv", Phi, qdd[sl])
            out[sl] = self.drift_terms(Q, Phi, P, qd[sl], A=A)
        return out

    def terms_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M, G, Gamma) sharing one Jacobian pass; see :meth:`Dynamics.terms_batch`."""
        qb, qd, qdd, Xb = self.states(q, q_dot, q_ddot, X=X)
        n = len(qb)
        M, G, tau = np.empty((n, 4, 4)), np.empty((n, 4)), np.empty((n, 4))
        for sl in batch_slices(n):
            Q = self.configurations(Xb[sl])
            Jc, Mf, gf = self.constraint_jacobians(Q, mass=True, gravity=True)
            assert Mf is not None and gf is not None  # mass=True, gravity=True
            Phi, P = velocity_map(Jc, self.layout)
            M[sl] = project(Phi, Mf)
            G[sl] = project_force(Phi, gf)
            A = np.einsum("nvi,ni->nv", Phi, qdd[sl])
            tau[sl] = self.drift_terms(Q, Phi, P, qd[sl], A=A)
        return M, G, tau
