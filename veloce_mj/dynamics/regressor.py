"""The closed-chain inertial regressor of VELOCE: torques linear in the standard parameters.

For a rigid multibody tree, the inverse dynamics is linear in the 10 standard inertial
parameters of each body (its ``pin.Inertia.toDynamicParameters`` order: m, m c_x, m c_y,
m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz, the first moment in kg m and the inertia about the
joint frame's origin, in that frame, kg m^2):

    tau_f = rnea(q, v, v_dot) = Y(q, v, v_dot) theta      (Y: pin.computeJointTorqueRegressor)

Y is (nv, 10 n_b) = (28, 150) on ``models/veloce.xml`` (15 moving bodies). On the closed
chain, v = Phi q_dot and v_dot = Phi q_ddot + Phi_dot q_dot (:mod:`veloce_mj.dynamics.base`;
Phi is the loop-closure map the issue calls G), and the actuated torques are the projection
(Phi^T J_c^T = 0 removes the loop forces, Phi^T S^T = I selects the actuators):

    Gamma = Phi^T Y(q, Phi q_dot, Phi q_ddot + Phi_dot q_dot) theta = W(q, q_dot, q_ddot) theta

W is (4, 150) per sample. The tree velocity, the drift Phi_dot q_dot and Phi come from the
same passes as :class:`~veloce_mj.dynamics.pinocchio_dynamics.PinocchioDynamics` (Jacobians,
``forwardKinematics(q, v, 0)`` and the anchor points' classical accelerations); Pinocchio's
``computeJointTorqueRegressor`` reproduces ``rnea`` to 1e-15 on this model, so
W theta equals ``PinocchioDynamics.inverse_batch`` to round-off (``tests/test_identification.py``
checks 1e-9 relative).

Cost per sample: the Jacobian pass, the drift pass and Pinocchio's regressor, plus the batched
projection.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import (
    FloatArray,
    IdArray,
    as_batch,
    batch_slices,
    velocity_map,
)
from veloce_mj.errors import ModelError

if TYPE_CHECKING:
    from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics
    from veloce_mj.robot.params import VeloceParams

#: The 10 standard parameters of a body, in Pinocchio's ``toDynamicParameters`` order
#: (m kg; m c kg m; inertia about the joint origin kg m^2).
BODY_PARAMETERS = ("m", "mx", "my", "mz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


class ClosedChainRegressor:
    """W(q, q_dot, q_ddot) (n, 4, p) of the closed chain, p = 10 per moving body.

    Parameters
    ----------
    model_path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).
    params : VeloceParams or None, optional
        The parameters the file was generated from (kinematics, screw ratio).
    dynamics : PinocchioDynamics or None, optional
        An existing :class:`PinocchioDynamics` of the file to share (its Pinocchio model and frames
        are used, never modified).

    Attributes
    ----------
    dynamics : PinocchioDynamics
        The Pinocchio model of the chain (its inertias are the file's values).
    bodies : tuple[str, ...]
        Body name of each Pinocchio joint 1..n_b (MJCF body names).
    names : tuple[str, ...]
        (p,) standard parameter names ``"<body>.<parameter>"``.
    """

    def __init__(
        self,
        model_path: str | Path | None = None,
        params: VeloceParams | None = None,
        dynamics: PinocchioDynamics | None = None,
    ) -> None:
        import pinocchio as pin

        from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics
        from veloce_mj.robot.params import DEFAULT_PARAMS

        if dynamics is None:
            dynamics = PinocchioDynamics(model_path, DEFAULT_PARAMS if params is None else params)
        self._pin = pin
        self.dynamics = dynamics
        self.params = dynamics.params
        model = dynamics.pin_model
        self._data = model.createData()
        joint_body: dict[int, str] = {}
        for frame in model.frames:
            if frame.type == pin.FrameType.BODY:
                joint_body.setdefault(int(frame.parentJoint), str(frame.name))
        self.bodies: tuple[str, ...] = tuple(joint_body[j] for j in range(1, model.njoints))
        self.names: tuple[str, ...] = tuple(
            f"{b}.{p}" for b in self.bodies for p in BODY_PARAMETERS
        )

    @property
    def model_path(self) -> Path:
        """The MJCF file (a regressor always comes from a file: Pinocchio parses files)."""
        path = self.dynamics.model_path
        if path is None:
            raise ModelError("the identification needs the model as a file")
        return Path(path)

    @property
    def n_parameters(self) -> int:
        """p, the number of standard parameters (10 per moving body)."""
        return len(self.names)

    def standard_parameters(self, inertias: Any | None = None) -> FloatArray:
        """The standard parameter vector theta (p,) of the file (or of ``inertias``, a
        sequence of ``pin.Inertia`` indexed by joint like ``pin.Model.inertias``)."""
        model = self.dynamics.pin_model
        source = model.inertias if inertias is None else inertias
        rows = [
            np.asarray(source[j].toDynamicParameters(), dtype=float)
            for j in range(1, model.njoints)
        ]
        return np.concatenate(rows)

    def passive_dofs(self) -> IdArray:
        """Tree velocity indices of the passive hinges the plant damps (``[plant]
        passive_damping``): the rods' universal joints and the screw's rotation."""
        from veloce_mj.robot import names

        model = self.dynamics.pin_model
        out: list[int] = []
        for body in (*names.ROD_BODIES, names.SCREW):
            joint = model.joints[self.body_index(body) + 1]
            out.extend(range(int(joint.idx_v), int(joint.idx_v) + int(joint.nv)))
        return np.array(out, dtype=np.int_)

    def body_index(self, body: str) -> int:
        """Position (0-based) of ``body`` in :attr:`bodies`."""
        return self.bodies.index(body)

    def matrix(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """W (n, 4, p): Gamma = W theta along q (n, 4) rad, q_dot rad/s, q_ddot rad/s^2.

        Parameters
        ----------
        X : array_like or None, optional
            The poses (n, 4), m, matching q (default: forward kinematics of q).

        Raises
        ------
        ParameterError
            Bad shapes, non-finite values, or a pose at a singularity.
        ConvergenceError
            The forward kinematics failed (q outside the workspace).
        """
        return self.observation(q, q_dot, q_ddot, X)[0]

    def observation(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
        passive: bool = False,
    ) -> tuple[FloatArray, FloatArray | None]:
        """(W (n, 4, p), the passive-damping column (n, 4) if ``passive`` else None) in one
        pass (see :meth:`matrix` and :meth:`passive_damping`)."""
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        qdd, _ = as_batch(q_ddot, "q_ddot", len(qb))
        Xb = self.dynamics.poses(qb, X)
        W = np.empty((len(qb), 4, self.n_parameters))
        D = np.empty((len(qb), 4)) if passive else None
        dofs = self.passive_dofs()
        for sl in batch_slices(len(qb)):
            W[sl], Phi = self._chunk(Xb[sl], qd[sl], qdd[sl])
            if D is not None:
                D[sl] = _damping(Phi[:, dofs, :], qd[sl])
        return W, D

    def passive_damping(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """Actuated torque (n, 4), N m, per unit of passive damping (N m s/rad):
        Phi^T D_p Phi q_dot with D_p selecting :meth:`passive_dofs` (the damping torque of
        the passive hinges, mapped to the actuated joints like any tree force)."""
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        Xb = self.dynamics.poses(qb, X)
        dofs = self.passive_dofs()
        out = np.empty((len(qb), 4))
        for sl in batch_slices(len(qb)):
            Jc, _, _ = self.dynamics.constraint_jacobians(self.dynamics.configurations(Xb[sl]))
            Phi, _ = velocity_map(Jc, self.dynamics.layout)
            out[sl] = _damping(Phi[:, dofs, :], qd[sl])
        return out

    def _chunk(
        self, X: FloatArray, qd: FloatArray, qdd: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """(W, Phi) for one chunk of poses X (k, 4) m, rates (k, 4), accelerations (k, 4)."""
        pin, dyn = self._pin, self.dynamics
        m, d = dyn.pin_model, self._data
        Q = dyn.configurations(X)
        Jc, _, _ = dyn.constraint_jacobians(Q)
        Phi, P = velocity_map(Jc, dyn.layout)
        V = np.einsum("nvi,ni->nv", Phi, qd)
        A = np.einsum("nvi,ni->nv", Phi, qdd)
        Y = np.empty((len(Q), m.nv, self.n_parameters))
        for k in range(len(Q)):
            qk, vk = Q[k], V[k]
            a = dyn.with_drift(d, qk, vk, A[k], P[k])  # + Phi_dot q_dot = [0; -J_p^+ gamma]
            Y[k] = pin.computeJointTorqueRegressor(m, d, qk, vk, a)
        W: FloatArray = np.matmul(np.swapaxes(Phi, 1, 2), Y)
        return W, Phi


def _damping(Phi_p: FloatArray, qd: FloatArray) -> FloatArray:
    """Phi_p^T Phi_p q_dot (k, 4) for the passive rows Phi_p (k, n_p, 4) of Phi."""
    out: FloatArray = np.einsum("nvi,nvj,nj->ni", Phi_p, Phi_p, qd)
    return out
