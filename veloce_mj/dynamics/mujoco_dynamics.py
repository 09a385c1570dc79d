"""Closed-loop multibody dynamics of VELOCE from MuJoCo: the independent multibody reference.

Same projection as :mod:`veloce_mj.dynamics.pinocchio_dynamics` (derivation in
:mod:`veloce_mj.dynamics.base`), every ingredient computed by MuJoCo on the same file:

* configuration: :meth:`veloce_mj.robot.model.VeloceModel.configuration` (batched equivalent), loops
  closed exactly; ``mj_fwdPosition`` computes kinematics, the composite inertia and the
  constraint rows;
* M_f = ``mj_fullM(m, d, dst)`` (MuJoCo 4: ``d.M``, no ``d.qM``), kg m^2;
* J_c = ``d.efc_J`` (25, 28): the 8 site ``connect`` rows (world frame, site1 - site2) and the
  helical joint-equality row e_alpha - (pi/p) e_s (MuJoCo builds it from ``polycoef``);
  a private copy of the model is set to the dense Jacobian so ``efc_J`` is a dense matrix;
* gravity g_f = ``qfrc_bias`` at v = 0 (``mj_fwdVelocity``), N m;
* bias at v = Phi q_dot: ``qfrc_bias`` (= C_f v + g_f);
* drift gamma = J_c_dot v: ``mj_jacDot`` of the two sites of each connect (analytic, needs the
  ``cvel``/``cdof_dot`` that ``mj_fwdVelocity`` computes; no finite differences); the helical
  row is linear with constant coefficients, its drift is zero.

Then M = Phi^T M_f Phi, G = Phi^T g_f, C q_dot = Phi^T (qfrc_bias(v) - g_f + M_f Phi_dot q_dot)
with Phi_dot q_dot = [0; -J_p^+ gamma], and the inverse dynamics
Gamma = Phi^T (M_f (Phi q_ddot + Phi_dot q_dot) + qfrc_bias(v)).

C matrix. MuJoCo gives the Coriolis vector c(q_dot) = C q_dot, not a matrix. At fixed q,
c is exactly quadratic in q_dot (qfrc_bias - g_f and gamma are), c(u) = B(u, u) with B the
symmetric bilinear form of the Christoffel symbols of the first kind of M; the polarization
identity B(u, w) = (c(u + w) - c(u - w)) / 4 is exact (not a finite difference), so

    C[:, j] = (c(q_dot + e_j) - c(q_dot - e_j)) / 4          (e_j: 1 rad/s on joint j)

is the Christoffel matrix C_ij = sum_k Gamma_ijk q_dot_k of the reduced M, for which
M_dot - 2C is skew-symmetric. It costs 8 Coriolis evaluations.

Per sample this costs about ten MuJoCo calls: fine for comparisons and the tests; the
feed-forward of the engine comes from Pinocchio.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import overload

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import (
    Dynamics,
    FloatArray,
    JointLayout,
    as_batch,
    batch_slices,
    project,
    project_force,
    velocity_map,
)
from veloce_mj.errors import ModelError
from veloce_mj.robot import names
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams


class MujocoDynamics(Dynamics):
    """Reduced (actuated-joint) dynamics of the MuJoCo model.

    Parameters
    ----------
    model_path : str or Path or None, optional
        MJCF file (default: the shipped ``models/veloce.xml``).
    params : VeloceParams, optional
        Parameters the file was generated from.

    Raises
    ------
    ModelError
        The file is missing or its constraints are not the 8 connects + helical.
    """

    name = "mujoco"

    def __init__(
        self, model_path: str | Path | None = None, params: VeloceParams = DEFAULT_PARAMS
    ) -> None:
        import mujoco

        from veloce_mj.robot.model import VeloceModel

        super().__init__(params)
        self._mj = mujoco
        self.vm = VeloceModel(model_path, params)  # private copy: settings changed below
        m = self.vm.mj
        m.opt.jacobian = mujoco.mjtJacobian.mjJAC_DENSE
        self.layout = JointLayout(m)
        self.data = mujoco.MjData(m)
        ids = self.vm.ids
        self._sites = ids.loop_site_pairs  # (8, 2) (rod end, plate) site ids
        self._site_body: npt.NDArray[np.int_] = np.asarray(m.site_bodyid)
        for k, eq in enumerate(ids.loop_eqs):
            if (int(m.eq_obj1id[eq]), int(m.eq_obj2id[eq])) != tuple(self._sites[k].tolist()):
                raise ModelError(
                    f"connect {names.LOOP_EQUALITIES[k]} does not join the sites "
                    f"{names.rod_end_site(k // 2 + 1, names.RODS[k % 2])} and "
                    f"{names.plate_site(k // 2 + 1, names.RODS[k % 2])}"
                )
        # Rows of efc_J: 3 per connect in loop_eqs order, then the helical row (the drift
        # below is assembled in that order).
        d = self.data
        d.qpos[:] = self.vm.configuration(np.array([0.0, 0.0, -0.65, 0.0]))
        mujoco.mj_fwdPosition(m, d)
        expected = np.r_[np.repeat(ids.loop_eqs, 3), ids.helical_eq]
        if d.nefc != 25 or not np.array_equal(d.efc_id[: d.nefc], expected):
            raise ModelError(
                "MuJoCo constraint rows are not 8 connects (3 rows each) followed "
                "by the helical joint equality"
            )
        self._jacp = np.zeros((3, m.nv))
        self._jacp2 = np.zeros((3, m.nv))
        self._Mf = np.zeros((m.nv, m.nv))

    # -- per-sample MuJoCo evaluation ---------------------------------------------------
    def _position(self, qpos: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Set qpos (nq,) and return (J_c (25, nv), M_f (nv, nv), g_f (nv,)), fresh copies."""
        mj, m, d = self._mj, self.vm.mj, self.data
        d.qpos[:] = qpos
        d.qvel[:] = 0.0
        mj.mj_fwdPosition(m, d)
        nefc = d.nefc
        if nefc != 25 or np.any(d.efc_type[:nefc] != mj.mjtConstraint.mjCNSTR_EQUALITY):
            raise ModelError(f"expected 25 equality constraint rows, MuJoCo made {nefc}")
        Jc = np.array(d.efc_J[: nefc * m.nv]).reshape(nefc, m.nv)
        mj.mj_fullM(m, d, self._Mf)
        mj.mj_fwdVelocity(m, d)
        return Jc, self._Mf.copy(), np.array(d.qfrc_bias)

    def _velocity(self, v: FloatArray) -> tuple[FloatArray, FloatArray]:
        """At the current qpos, set qvel = v (nv,); return (qfrc_bias (nv,), gamma (25,))."""
        mj, m, d = self._mj, self.vm.mj, self.data
        d.qvel[:] = v
        mj.mj_fwdVelocity(m, d)
        gamma = np.zeros(25)
        for k, (s1, s2) in enumerate(self._sites):
            mj.mj_jacDot(m, d, self._jacp, None, d.site_xpos[s1], self._site_body[s1])
            mj.mj_jacDot(m, d, self._jacp2, None, d.site_xpos[s2], self._site_body[s2])
            gamma[3 * k : 3 * k + 3] = (self._jacp - self._jacp2) @ v
        return np.array(d.qfrc_bias), gamma

    @overload
    def _evaluate(
        self,
        q: npt.ArrayLike,
        X: npt.ArrayLike | None,
        q_dots: Sequence[FloatArray] = (),
        q_ddot: None = None,
    ) -> tuple[FloatArray, FloatArray, list[FloatArray], None]: ...

    @overload
    def _evaluate(
        self,
        q: npt.ArrayLike,
        X: npt.ArrayLike | None,
        q_dots: Sequence[FloatArray],
        q_ddot: FloatArray,
    ) -> tuple[FloatArray, FloatArray, list[FloatArray], FloatArray]: ...

    def _evaluate(
        self,
        q: npt.ArrayLike,
        X: npt.ArrayLike | None,
        q_dots: Sequence[FloatArray] = (),
        q_ddot: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray, list[FloatArray], FloatArray | None]:
        """M, G, Coriolis vectors for each q_dot in ``q_dots``, and the inverse dynamics.

        Pass 1 per sample (positions: J_c, M_f, g_f), batched QR solve for Phi, then pass 2
        per sample (velocities: bias and drift for each q_dot). The inverse dynamics uses the
        first q_dot entry.

        Returns (M (n,4,4), G (n,4), list of c (n,4) per q_dots entry, tau (n,4) or None).
        """
        qb, Xb = self.states(q, X=X)
        n = len(qb)
        M = np.empty((n, 4, 4))
        G = np.empty((n, 4))
        cs = [np.empty((n, 4)) for _ in q_dots]
        tau = np.empty((n, 4)) if q_ddot is not None else None
        dof_p = self.layout.dof_p
        for sl in batch_slices(n):
            Q = self.layout.configurations(Xb[sl], self.params, quaternion="wxyz")
            m_ = len(Q)
            Jc = np.empty((m_, 25, self.layout.nv))
            Mf = np.empty((m_, self.layout.nv, self.layout.nv))
            gf = np.empty((m_, self.layout.nv))
            for k in range(m_):
                Jc[k], Mf[k], gf[k] = self._position(Q[k])
            Phi, P = velocity_map(Jc, self.layout)
            M[sl] = project(Phi, Mf)
            G[sl] = project_force(Phi, gf)
            if not q_dots:
                continue
            for k in range(m_):
                self._position(Q[k])
                i = sl.start + k
                for j, (c, qd) in enumerate(zip(cs, q_dots, strict=True)):
                    v = Phi[k] @ qd[i]
                    bias, gamma = self._velocity(v)
                    a0 = np.zeros(self.layout.nv)
                    a0[dof_p] = -P[k] @ gamma
                    c[i] = Phi[k].T @ (bias - gf[k] + Mf[k] @ a0)
                    if tau is not None and q_ddot is not None and j == 0:
                        tau[i] = Phi[k].T @ (Mf[k] @ (Phi[k] @ q_ddot[i] + a0) + bias)
        return M, G, cs, tau

    # -- Dynamics interface -------------------------------------------------------------
    def mass_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        return self._evaluate(q, X)[0]

    def gravity_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        return self._evaluate(q, X)[1]

    def coriolis_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        qd, _ = as_batch(q_dot, "q_dot")
        return self._evaluate(q, X, (qd,))[2][0]

    def coriolis_matrix_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        shifted = [qd + s * e for e in np.eye(4) for s in (1.0, -1.0)]
        cs = self._evaluate(qb, X, tuple(shifted))[2]
        return np.stack([(cs[2 * j] - cs[2 * j + 1]) / 4.0 for j in range(4)], axis=-1)

    def inverse_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        qdd, _ = as_batch(q_ddot, "q_ddot", len(qb))
        return self._evaluate(qb, X, (qd,), qdd)[3]

    def terms_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(M, G, Gamma) in one pass; see :meth:`Dynamics.terms_batch`."""
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        qdd, _ = as_batch(q_ddot, "q_ddot", len(qb))
        M, G, _, tau = self._evaluate(qb, X, (qd,), qdd)
        return M, G, tau
