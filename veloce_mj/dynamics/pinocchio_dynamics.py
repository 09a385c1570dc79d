"""Closed-loop multibody dynamics of VELOCE from Pinocchio, projected on the actuated joints.

Built from ``models/veloce.xml`` (:attr:`veloce_mj.model.VeloceModel.pinocchio`): the tree
(nq 29, nv 28) and the 8 parsed rod-end point constraints (``CONTACT_3D``). Pinocchio's MJCF
parser ignores the ``<equality><joint>`` helical coupling, so its row
alpha_dot - (pi/p) s_dot = 0 (eq. 2.1) is added by hand.

Constraint Jacobian and drift. For each parsed constraint k (joint1, placement1 on the rod;
joint2, placement2 on the plate) two frames are added at the two anchor points; the world
Jacobian rows are

    J_c[k] = J_lin(p1) - J_lin(p2)    (3, 28), LOCAL_WORLD_ALIGNED linear parts, m/rad or 1,

which spans the same constraint as ``pin.getConstraintsJacobian`` (that one is expressed in
the contact frame 1, J_local = R1^T J_c[k]; ``tests/test_dynamics.py`` checks the identity).
The drift gamma = J_c_dot v (m/s^2) uses ``getFrameJacobianTimeVariation`` of the same frames
(no finite differences); the helical row is linear with constant coefficients, so its drift
is zero.

Reduced model (see :mod:`veloce_mj.dynamics.base` for the derivation), with Phi (28, 4) the
map from q_dot to the tree velocity:

    M = Phi^T M_f Phi                          (M_f from pin.crba, kg m^2)
    G = Phi^T g_f                              (g_f from pin.computeGeneralizedGravity, N m)
    C = Phi^T (C_f Phi + M_f Phi_dot)          (C_f from pin.computeCoriolisMatrix)
    Phi_dot = [0; -J_p^+ J_c_dot Phi]          (from d/dt (J_c Phi) = 0)
    Gamma = Phi^T rnea(q, v, Phi q_ddot + Phi_dot q_dot),   v = Phi q_dot.

Skew symmetry. Pinocchio's C_f satisfies M_f_dot = C_f + C_f^T. With M = Phi^T M_f Phi,
M_dot - 2C = (Phi_dot^T M_f Phi - Phi^T M_f Phi_dot) + Phi^T (M_f_dot - 2 C_f) Phi: both terms
are skew, so M_dot - 2C is skew-symmetric for this C (tested). The inverse dynamics takes a
different path (one rnea per sample) from M, C, G, so their consistency is a real check.

Performance: per sample, 3 passes (Jacobians; Jacobian time variation; rnea) of ~10 us of
Pinocchio each plus batched numpy for the QR solves; the trajectory is processed in chunks
of :data:`CHUNK` samples to bound memory.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from veloce_mj.dynamics.base import (
    Dynamics,
    JointLayout,
    as_batch,
    passive_acceleration,
    project,
    project_force,
    velocity_map,
)
from veloce_mj.errors import ModelError
from veloce_mj.params import DEFAULT_PARAMS, VeloceParams

#: Samples processed per batch (bounds the (n, 25, 28) temporaries to ~6 MB).
CHUNK = 1024


class PinocchioDynamics(Dynamics):
    """Reduced (actuated-joint) dynamics of the closed-chain Pinocchio model.

    Args:
        model_path: MJCF file (default: the shipped ``models/veloce.xml``).
        params: parameters the file was generated from (kinematics and the screw ratio).

    Raises:
        ModelError: the file is missing, or its trees/constraints are not the VELOCE layout.
    """

    name = "pinocchio"

    def __init__(self, model_path: str | Path | None = None,
                 params: VeloceParams = DEFAULT_PARAMS):
        import pinocchio as pin

        from veloce_mj.model import VeloceModel

        super().__init__(params)
        self._pin = pin
        vm = VeloceModel(model_path, params)
        self.model_path = vm.path
        self.layout = JointLayout(vm.mj)
        pmodel, cmodels = vm.pinocchio
        if pmodel.nq != self.layout.nq or pmodel.nv != self.layout.nv:
            raise ModelError(f"Pinocchio parsed nq/nv = {pmodel.nq}/{pmodel.nv}, MuJoCo "
                             f"{self.layout.nq}/{self.layout.nv}: the files disagree")
        if len(cmodels) != 8:
            raise ModelError(f"expected 8 loop constraints in {vm.path}, parsed {len(cmodels)}")
        self.pin_model = pmodel.copy()
        self.constraint_models = cmodels
        self.frames = []
        for k, c in enumerate(cmodels):
            pair = []
            for side, (joint, placement) in enumerate(
                    ((c.joint1_id, c.joint1_placement), (c.joint2_id, c.joint2_placement))):
                frame = pin.Frame(f"loop_anchor_{k}_{side + 1}", joint, placement,
                                  pin.FrameType.OP_FRAME)
                pair.append(self.pin_model.addFrame(frame))
            self.frames.append(tuple(pair))
        self.pin_data = self.pin_model.createData()
        self.n_rows = 3 * len(cmodels) + 1
        self._helical = self.layout.helical_row(params)

    # -- per-sample passes (Pinocchio) --------------------------------------------------
    def configurations(self, X: np.ndarray) -> np.ndarray:
        """Pinocchio configurations (n, 29) (xyzw quaternion) at poses X (n, 4), m."""
        return self.layout.configurations(X, self.params, quaternion="xyzw")

    def constraint_jacobians(self, Q: np.ndarray, mass: bool = False, gravity: bool = False):
        """J_c (n, 25, 28) at configurations Q (n, 29); optionally M_f (n, 28, 28), g_f (n, 28)."""
        pin, m, d = self._pin, self.pin_model, self.pin_data
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        n = len(Q)
        Jc = np.empty((n, self.n_rows, m.nv))
        Jc[:, -1] = self._helical
        Mf = np.empty((n, m.nv, m.nv)) if mass else None
        gf = np.empty((n, m.nv)) if gravity else None
        for k in range(n):
            qk = Q[k]
            pin.computeJointJacobians(m, d, qk)
            for c, (f1, f2) in enumerate(self.frames):
                Jc[k, 3 * c:3 * c + 3] = (pin.getFrameJacobian(m, d, f1, LWA)[:3]
                                          - pin.getFrameJacobian(m, d, f2, LWA)[:3])
            if mass:
                Mf[k] = pin.crba(m, d, qk)
            if gravity:
                gf[k] = pin.computeGeneralizedGravity(m, d, qk)
        if mass:  # crba fills the upper triangle only
            Mf = np.triu(Mf) + np.swapaxes(np.triu(Mf, 1), 1, 2)
        return Jc, Mf, gf

    def jacobian_derivatives(self, Q: np.ndarray, V: np.ndarray, coriolis: bool = False):
        """J_c_dot (n, 25, 28), 1/s, at (Q, V); optionally Pinocchio's C_f (n, 28, 28)."""
        pin, m, d = self._pin, self.pin_model, self.pin_data
        LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        n = len(Q)
        dJ = np.zeros((n, self.n_rows, m.nv))  # helical row: constant, derivative 0
        Cf = np.empty((n, m.nv, m.nv)) if coriolis else None
        for k in range(n):
            pin.computeJointJacobiansTimeVariation(m, d, Q[k], V[k])
            pin.updateFramePlacements(m, d)
            for c, (f1, f2) in enumerate(self.frames):
                dJ[k, 3 * c:3 * c + 3] = (pin.getFrameJacobianTimeVariation(m, d, f1, LWA)[:3]
                                          - pin.getFrameJacobianTimeVariation(m, d, f2, LWA)[:3])
            if coriolis:
                Cf[k] = pin.computeCoriolisMatrix(m, d, Q[k], V[k])
        return dJ, Cf

    # -- reduced model ------------------------------------------------------------------
    def _chunks(self, n: int):
        return (slice(i, min(i + CHUNK, n)) for i in range(0, n, CHUNK))

    def velocity_maps(self, q, X=None):
        """Phi (n, 28, 4) and the configurations Q (n, 29) at joint angles q (n, 4), rad."""
        qb, _ = as_batch(q, "q")
        Q = self.configurations(self.poses(qb, X))
        Jc, _, _ = self.constraint_jacobians(Q)
        Phi, _ = velocity_map(Jc, self.layout)
        return Phi, Q

    def mass_batch(self, q, X=None) -> np.ndarray:
        qb, _ = as_batch(q, "q")
        X = self.poses(qb, X)
        out = np.empty((len(qb), 4, 4))
        for sl in self._chunks(len(qb)):
            Jc, Mf, _ = self.constraint_jacobians(self.configurations(X[sl]), mass=True)
            out[sl] = project(velocity_map(Jc, self.layout)[0], Mf)
        return out

    def gravity_batch(self, q, X=None) -> np.ndarray:
        qb, _ = as_batch(q, "q")
        X = self.poses(qb, X)
        out = np.empty((len(qb), 4))
        for sl in self._chunks(len(qb)):
            Jc, _, gf = self.constraint_jacobians(self.configurations(X[sl]), gravity=True)
            out[sl] = project_force(velocity_map(Jc, self.layout)[0], gf)
        return out

    def coriolis_matrix_batch(self, q, q_dot, X=None) -> np.ndarray:
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        X = self.poses(qb, X)
        out = np.empty((len(qb), 4, 4))
        for sl in self._chunks(len(qb)):
            Q = self.configurations(X[sl])
            Jc, Mf, _ = self.constraint_jacobians(Q, mass=True)
            Phi, P = velocity_map(Jc, self.layout)
            V = np.einsum("nvi,ni->nv", Phi, qd[sl])
            dJ, Cf = self.jacobian_derivatives(Q, V, coriolis=True)
            Phi_dot = np.zeros_like(Phi)
            Phi_dot[:, self.layout.dof_p] = -P @ (dJ @ Phi)
            out[sl] = np.swapaxes(Phi, 1, 2) @ (Cf @ Phi + Mf @ Phi_dot)
        return out

    def coriolis_batch(self, q, q_dot, X=None) -> np.ndarray:
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        return np.einsum("nij,nj->ni", self.coriolis_matrix_batch(qb, qd, X), qd)

    def inverse_batch(self, q, q_dot, q_ddot, X=None) -> np.ndarray:
        """Gamma = Phi^T rnea(q, v, Phi q_ddot + Phi_dot q_dot) (n, 4), N m (see module doc)."""
        pin, m, d = self._pin, self.pin_model, self.pin_data
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        qdd, _ = as_batch(q_ddot, "q_ddot", len(qb))
        X = self.poses(qb, X)
        out = np.empty((len(qb), 4))
        for sl in self._chunks(len(qb)):
            Q = self.configurations(X[sl])
            Jc, _, _ = self.constraint_jacobians(Q)
            Phi, P = velocity_map(Jc, self.layout)
            V = np.einsum("nvi,ni->nv", Phi, qd[sl])
            dJ, _ = self.jacobian_derivatives(Q, V)
            gamma = np.einsum("nrv,nv->nr", dJ, V)
            A = np.einsum("nvi,ni->nv", Phi, qdd[sl]) + passive_acceleration(P, gamma,
                                                                             self.layout)
            tau_f = np.empty_like(V)
            for k in range(len(Q)):
                tau_f[k] = pin.rnea(m, d, Q[k], V[k], A[k])
            out[sl] = project_force(Phi, tau_f)
        return out
