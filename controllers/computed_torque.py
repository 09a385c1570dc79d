r"""Computed torque (inverse-dynamics control) with the nominal model at the measured state.

Not in the thesis: the classic model-based baseline of robot control ([Spong2020]_
section 8.3, [Craig2018]_ section 10.3; for parallel robots [KhalilDombre2002]_). With
e = q_d - q (rad)::

    v     = q_ddot_d + K_d e_dot + K_p e                      (rad/s^2)
    Gamma = M_hat(q) v + C_hat(q, q_dot) q_dot + G_hat(q)     (N m)

M_hat, C_hat q_dot + G_hat: the thesis' joint-space model (eqs. 2.12-2.21, corrected form,
``docs/errata.md``) with the designer's nominal parameters, evaluated in the compiled law at
the measured (q, q_dot) by :mod:`veloce_mj.control.nominal_dynamics`. Where the model is
exact (M_hat = M, ...), the closed loop is M (e_ddot + K_d e_dot + K_p e) = 0: each joint's
error obeys e_ddot + K_d e_dot + K_p e = 0, decoupled, whatever the configuration. With
K_p = omega^2, K_d = 2 zeta omega the error decays as a second-order system of natural
frequency omega (rad/s) and damping zeta (tested against that closed form on the analytical
plant, whose model is this one). Unlike PD-FF (eq. 2.26), the feedback gains are scaled by
M(q), so the same K_p, K_d give the same error dynamics everywhere in the workspace.

Units: K_p 1/s^2 (rad/s^2 per rad), K_d 1/s. The defaults (omega = 60 rad/s, zeta = 1) sit
well below the control rate (1 kHz) so the sampled loop behaves as the continuous one.

Signals: ``v`` (the commanded acceleration), ``tau_bias`` (C_hat q_dot + G_hat), ``tau_inertial``
(M_hat v), ``model_ok`` (1 when the pose of the measured q was found this tick; 0: the last
tick's terms were used).

References
----------
.. [Spong2020] M. W. Spong, S. Hutchinson and M. Vidyasagar, *Robot Modeling and
   Control*, 2nd ed., Wiley, 2020, section 8.3 ("inverse dynamics").
.. [Craig2018] J. J. Craig, *Introduction to Robotics: Mechanics and Control*, 4th ed.,
   Pearson, 2018, section 10.3 ("computed torque").
.. [KhalilDombre2002] W. Khalil and E. Dombre, *Modeling, Identification and Control of
   Robots*, Hermes Penton, 2002, chapter 14.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control import nominal_dynamics as nd
from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Layout, scalar, vector
from veloce_mj.control.nominal_dynamics import nominal_terms
from veloce_mj.control.tunable import Tunable
from veloce_mj_controllers.validation import gain_vector


@register("computed_torque")
class ComputedTorque(Controller):
    """Computed-torque controller (module docstring).

    Parameters
    ----------
    kp : array_like, optional
        Position gain K_p, scalar or (4,), 1/s^2 (omega^2).
    kd : array_like, optional
        Velocity gain K_d, scalar or (4,), 1/s (2 zeta omega).
    """

    TUNABLE = {"kp": Tunable(100.0, 1e5, "log"), "kd": Tunable(5.0, 1000.0, "log")}
    layout = Layout(
        params=(vector("kp", "1/s^2"), vector("kd", "1/s"), *nd.PARAMS),
        state=nd.STATE,
        table=(
            vector("q_d", "rad", doc="desired joint positions"),
            vector("q_dot_d", "rad/s", doc="desired joint velocities"),
            vector("q_ddot_d", "rad/s^2", doc="desired joint accelerations"),
        ),
        signals=(
            vector("v", "rad/s^2", doc="commanded acceleration"),
            vector("tau_bias", "N m", doc="C q_dot + G of the nominal model"),
            vector("tau_inertial", "N m", doc="M v of the nominal model"),
            scalar("model_ok", "1", doc="1: the terms are this tick's"),
        ),
    )

    def __init__(self, kp: npt.ArrayLike = 3600.0, kd: npt.ArrayLike = 120.0) -> None:
        self.kp = gain_vector(kp, "kp")
        self.kd = gain_vector(kd, "kd")

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        traj = context.trajectory
        return {
            "kp": self.kp,
            "kd": self.kd,
            "q_d": traj.q,
            "q_dot_d": traj.q_dot,
            "q_ddot_d": traj.q_ddot,
            **nd.values(context),
        }

    @staticmethod
    def law(
        k: int,
        t: float,
        q: NDArray[np.float64],
        q_dot: NDArray[np.float64],
        tau: NDArray[np.float64],
        p: Arrays,
        s: Arrays,
        tab: Arrays,
        sig: Arrays,
    ) -> None:
        """Gamma = M_hat(q) v + C_hat q_dot + G_hat at the measured state."""
        sig.model_ok[0] = 1.0 if nominal_terms(q, q_dot, p, s) else 0.0
        for j in range(4):
            e = tab.q_d[k, j] - q[j]
            e_dot = tab.q_dot_d[k, j] - q_dot[j]
            sig.v[j] = tab.q_ddot_d[k, j] + p.kd[j] * e_dot + p.kp[j] * e
        for i in range(4):
            acc = 0.0
            for j in range(4):
                acc += s.dyn_M[i, j] * sig.v[j]
            sig.tau_inertial[i] = acc
            sig.tau_bias[i] = s.dyn_h[i]
            tau[i] = acc + s.dyn_h[i]
