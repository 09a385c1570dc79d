"""The thesis' simplified dynamic model of VELOCE (chapter 2, section 6, eqs. 2.12-2.21).

Assumption 2: each forearm's mass m_fa is split in two halves, one at the elbow (rides with
the rear arm), one at the plate. The thesis calls the forearms' rotational inertia ignored;
the split does not ignore it but overstates it (two halves at the ends have m l^2/4 about the
rod's centre, a uniform rod m l^2/12), so this model's mass matrix is larger than the
multibody model's (``docs/errata.md``). The plate
dynamics are written in the Cartesian coordinates X = [x, y, z, s] (m; s = (p/pi) alpha,
eq. 2.1) and mapped to the joints with the Jacobian J = J_x^-1 J_q (eq. 2.8, from
:mod:`veloce_mj.robot.kinematics`, X_dot = J q_dot, units m/rad):

    G_p = -M_p [0, 0, g, 0]^T                                 (2.12)  N
    Gamma_p = J^T M_p X_ddot,  X_ddot = J q_ddot + J_dot q_dot  (2.15, 2.11)
    Gamma_Ga = -Ml_Ga g [cos q_1 .. cos q_4]^T                 (2.16)  N m
    Gamma_arm = I_a q_ddot                                     (2.17)
    M = I_a + J^T M_p J,  C = J^T M_p J_dot,  G = -(J^T G_p + Gamma_Ga)   (2.19, 2.20)

so G = g J^T M_p e_z + Ml_Ga g cos q. M_p (4, 4) is in kg for the x, y, z, s entries.

Two variants (``variant=``):

``"thesis"`` (as printed, for comparison)::

    M_p = diag(M_tot, M_tot, M_tot, I_tot / p)                  (2.21)
    M_tot = m_tp + m_s + 4 m_fa / 2,  I_tot = I_s
    Ml_Ga = m_ra r_g + m_fa l                                  (2.16)
    I_a = diag(I_a) with I_a from Table 2.1 (5.27e-3 kg m^2)

``"corrected"`` (default; each correction is in ``docs/errata.md`` and marked in the code)::

    M_p = [[M_tot, 0, 0, 0],
           [0, M_tot, 0, 0],
           [0, 0, M_tot, M_up],
           [0, 0, M_up, M_up + I_s (pi/p)^2]]
    M_up = m_upper + 2 m_fa / 2  (upper plate and the plate halves of forearms 2, 4)
    Ml_Ga = m_ra r_g + (m_fa / 2) L
    I_a = diag(I_a + (m_fa / 2) L^2)

With the corrected M_p, eq. 2.12 G_p = -M_p [0, 0, g, 0] automatically puts the weight
M_up g of the parts riding on s on the s coordinate. It is the exact dynamics of a multibody
model whose rods are dumbbells (half the mass at each end; ``model_builder`` with
``lumped_rods=True``), tested to < 1e-5 relative.

C = J^T M_p J_dot: with M_p constant and symmetric, M_dot - 2C = J_dot^T M_p J - J^T M_p J_dot
is skew-symmetric.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import Dynamics, FloatArray, as_batch
from veloce_mj.errors import ParameterError
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS, VeloceParams

VARIANTS = ("corrected", "thesis")


class AnalyticalDynamics(Dynamics):
    """The thesis model (eqs. 2.12-2.21), as printed or corrected.

    Parameters
    ----------
    variant : str, optional
        ``"corrected"`` (default) or ``"thesis"``.
    params : VeloceParams, optional
        Table 2.1 parameters and the assumptions (r_g, m_lower_frac).

    Attributes
    ----------
    M_p : FloatArray
        (4, 4) platform mass matrix, kg (eq. 2.21 or its correction).
    I_a : float
        Rear-arm inertia about the actuated axis (diagonal entry), kg m^2.
    Ml_Ga : float
        Rear-arm gravity moment coefficient of eq. 2.16, kg m.
    """

    def __init__(self, variant: str = "corrected", params: VeloceParams = DEFAULT_PARAMS) -> None:
        super().__init__(params)
        if variant not in VARIANTS:
            raise ParameterError(
                f"unknown analytical variant '{variant}' (known: {', '.join(VARIANTS)})"
            )
        self.variant = variant
        self.name = variant
        p = params
        M_tot = p.m_tp + p.m_s + 4 * p.m_fa / 2  # eq. 2.21 (both variants)
        if variant == "thesis":
            # As printed: eq. 2.21 M_p = diag(M_tot, M_tot, M_tot, I_tot / p), I_tot = I_s
            # (dimensionally inconsistent: kg m, not kg, in the s entry).
            self.M_p: FloatArray = np.diag([M_tot, M_tot, M_tot, p.I_s / p.p])
            # Eq. 2.16 as printed: the whole forearm at distance l (forearm length).
            self.Ml_Ga = p.m_ra * p.r_g + p.m_fa * p.l
            # Table 2.1 rear-arm inertia, no half-forearm term.
            self.I_a = p.I_a
        else:
            # Correction 1 (errata): the screw rotates by alpha = (pi/p) s, kinetic energy
            # 1/2 I_s alpha_dot^2 = 1/2 I_s (pi/p)^2 s_dot^2, so the s entry is I_s (pi/p)^2.
            # Correction 2 (errata): the upper plate and the plate halves of forearms 2 and 4
            # move with (x, y, z + s) (C_i z = z + h + s, kinematics), so they add
            # M_up (z_dot + s_dot)^2 / 2 to the kinetic energy: M_p couples z and s, and
            # G_p = -M_p [0, 0, g, 0] makes their weight act on s too.
            M_up = p.m_upper + 2 * p.m_fa / 2
            self.M_p = np.diag([M_tot, M_tot, M_tot, M_up + p.I_s * p.screw_ratio**2])
            self.M_p[2, 3] = self.M_p[3, 2] = M_up
            # Correction 3 (errata): half of each forearm sits at the elbow, at distance L
            # from the axis (not l, and not the whole forearm).
            self.Ml_Ga = p.m_ra * p.r_g + (p.m_fa / 2) * p.L
            # Correction 4 (errata): I_a "includes the half forearm masses" (section 2.6):
            # add (m_fa / 2) L^2 to the Table 2.1 rear-arm inertia.
            self.I_a = p.I_a + (p.m_fa / 2) * p.L**2
        self._gz: FloatArray = p.g * self.M_p[:, 2]  # M_p [0, 0, g, 0], N

    # -- kinematic pieces ---------------------------------------------------------------
    def jacobian_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        """J (n, 4, 4), X_dot = J q_dot (eq. 2.8), m/rad."""
        qb, _ = as_batch(q, "q")
        return kinematics.jacobian(self.poses(qb, X), qb, self.params)

    # -- Dynamics interface -------------------------------------------------------------
    def mass_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        """M = I_a + J^T M_p J (eq. 2.20), (n, 4, 4), kg m^2."""
        J = self.jacobian_batch(q, X)
        M: FloatArray = self.I_a * np.eye(4) + np.swapaxes(J, 1, 2) @ self.M_p @ J
        return M

    def gravity_batch(self, q: npt.ArrayLike, X: npt.ArrayLike | None = None) -> FloatArray:
        """G = J^T M_p [0, 0, g, 0] + Ml_Ga g cos q (eqs. 2.14, 2.16, 2.20), (n, 4), N m."""
        qb, _ = as_batch(q, "q")
        J = self.jacobian_batch(qb, X)
        arms = self.Ml_Ga * self.params.g * np.cos(qb)  # eq. 2.16
        G: FloatArray = np.einsum("nji,j->ni", J, self._gz) + arms
        return G

    def coriolis_matrix_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """C = J^T M_p J_dot (eq. 2.20), (n, 4, 4), kg m^2/s."""
        qb, qd, Xb = self.states(q, q_dot, X=X)
        J = kinematics.jacobian(Xb, qb, self.params)
        X_dot = np.einsum("nij,nj->ni", J, qd)
        J_dot = kinematics.jacobian_dot(Xb, qb, X_dot, self.params)
        C: FloatArray = np.swapaxes(J, 1, 2) @ self.M_p @ J_dot
        return C

    def coriolis_batch(
        self, q: npt.ArrayLike, q_dot: npt.ArrayLike, X: npt.ArrayLike | None = None
    ) -> FloatArray:
        """C q_dot (n, 4), N m."""
        qb, _ = as_batch(q, "q")
        qd, _ = as_batch(q_dot, "q_dot", len(qb))
        c: FloatArray = np.einsum("nij,nj->ni", self.coriolis_matrix_batch(qb, qd, X), qd)
        return c

    def inverse_batch(
        self,
        q: npt.ArrayLike,
        q_dot: npt.ArrayLike,
        q_ddot: npt.ArrayLike,
        X: npt.ArrayLike | None = None,
    ) -> FloatArray:
        """Gamma by the virtual-work sum of eq. 2.18 (n, 4), N m.

        Gamma = J^T M_p X_ddot + I_a q_ddot + G with X_ddot = J q_ddot + J_dot q_dot
        (eq. 2.11): an evaluation path separate from M, C, G (checked by the tests).
        """
        qb, qd, qdd, Xb = self.states(q, q_dot, q_ddot, X=X)
        J = kinematics.jacobian(Xb, qb, self.params)
        X_dot = np.einsum("nij,nj->ni", J, qd)
        J_dot = kinematics.jacobian_dot(Xb, qb, X_dot, self.params)
        X_ddot = np.einsum("nij,nj->ni", J, qdd) + np.einsum("nij,nj->ni", J_dot, qd)
        Gamma_p = np.einsum("nji,nj->ni", J, np.einsum("ij,nj->ni", self.M_p, X_ddot))
        G = np.einsum("nji,j->ni", J, self._gz) + self.Ml_Ga * self.params.g * np.cos(qb)
        tau: FloatArray = Gamma_p + self.I_a * qdd + G
        return tau

    def __repr__(self) -> str:
        return f"AnalyticalDynamics(variant={self.variant!r})"
