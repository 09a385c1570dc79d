r"""Slotine-Li adaptive control, decentralized per joint, with model-based feed-forward.

Not in the thesis: a standard baseline of the adaptive-control literature for manipulators
(Slotine and Li 1987 [1]_, [2]_), written by following ``docs/controllers.md`` as its worked
example.

Per actuated joint i (e = q - q_d, the joints treated as decoupled, as the thesis' MRAC-PD and
L1-FF do; the coupling of the closed chain acts as a disturbance the adaptation absorbs)::

    sliding variable        s_i      = e_dot_i + lambda_i e_i                       (1/s: rad/s)
    reference velocity      qr_dot_i  = q_dot_d,i - lambda_i e_i
    reference acceleration  qr_ddot_i = q_ddot_d,i - lambda_i e_dot_i
    regressor               Y_i = [qr_ddot_i, qr_dot_i, 1]
    control law             Gamma_i = Gamma_FF,i + Y_i a_hat_i - K_D,i s_i
    adaptation              a_hat_i' = -diag(gamma) Y_i^T s_i

with a_hat_i = [J_i (kg m^2, effective inertia), b_i (N m s/rad, viscous), g_i (N m, constant
load)] the estimate of what the feed-forward Gamma_FF = M(q_d) q_ddot_d + C q_dot_d + G(q_d)
(the nominal model, eq 2.28) misses. For a single joint J q'' + b q' + g = Gamma the law is
Slotine and Li's: with a_tilde = a_hat - a, V = J s^2/2 + a_tilde^T diag(gamma)^-1 a_tilde/2
gives V' = -K_D s^2 <= 0 (Barbalat: s -> 0, hence e -> 0).

Limiting case (tested): with gamma = 0 and a_hat(0) = 0 the law is the PD-FF of eq 2.27 with
K_p = K_D Lambda, K_d = K_D.

Discretization: a_hat is advanced with the exact zero-order hold of the integrator, the rate
held over the sample (a_hat[k+1] = a_hat[k] - h gamma Y[k] s[k]), as the thesis' integer-order
adaptation laws here; Gamma at tick k uses a_hat[k].

Robustness (``scenarios/slotine_li.toml``, 2 kg toggled every 2 s): the adaptation lowers the
Cartesian error of the gamma = 0 limit (PD-FF), more so with larger gains on the ideal plant;
with sensor noise, an encoder, joint friction and a delay the gains are bounded. The
inertia channel's rate ``-gamma_J y0 s`` holds ``lambda e_dot^2`` (y0 = q_ddot_d - lambda
e_dot, s = e_dot + lambda e), a bias from the velocity estimate's noise: its estimate
drifts and raises the loop's damping until the delay makes it unstable. The load channel
is an integral action of gain ``gamma_g (1 + lambda / s)`` on s, bounded by the delay and
the velocity filter like any integral gain. The shipped scenario therefore adapts the
viscous and load terms at gains that the hardware preset keeps stable (docs/convergence.md
gives the limits measured). The law as published has no robustifying modification
(sigma- or e-modification, projection); none is added here, so that it stays the textbook
baseline.

Units: lambda 1/s; K_D N m s/rad; gamma (3,) for [J, b, g]: (kg m^2)/(rad/s^2 rad/s s),
(N m s/rad)/(rad/s rad/s s), (N m)/(rad/s s), i.e. SI consistent with the law above.

Signals: ``tau_pd`` (-K_D s), ``tau_ff``, ``tau_adaptive`` (Y a_hat), ``s``, ``a_inertia``,
``a_viscous``, ``a_load``.

References
----------
.. [1] J.-J. E. Slotine and W. Li, "On the adaptive control of robot manipulators", The
   International Journal of Robotics Research 6(3), 49-59, 1987.
.. [2] J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991, ch. 9.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Layout, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj.errors import ParameterError
from veloce_mj_controllers.pd_ff import DESIRED_AND_FEEDFORWARD, desired_and_feedforward
from veloce_mj_controllers.validation import gain_vector, nonnegative_vector, real_vector


@register("slotine_li")
class SlotineLi(Controller):
    """Slotine-Li adaptive controller (module docstring for the equations).

    Parameters
    ----------
    lam : array_like, optional
        Lambda, scalar or (4,), 1/s.
    kd : array_like, optional
        K_D, scalar or (4,), N m s/rad (lam 40 and kd 15 match PD-FF's Kp = 600).
    gamma : array_like, optional
        Adaptation gains [gamma_J, gamma_b, gamma_g] (3 numbers >= 0, SI); 0 freezes
        a parameter.
    a0 : array_like, optional
        Initial estimates [J, b, g] (3 numbers, kg m^2, N m s/rad, N m) for every joint.
    feedforward : bool, optional
        Include Gamma_FF from the nominal model.
    """

    TUNABLE = {"lam": Tunable(5.0, 300.0, "log"), "kd": Tunable(0.5, 100.0, "log")}
    needs_feedforward = True
    layout = Layout(
        params=(
            vector("lam", "1/s"),
            vector("kd", "N m s/rad"),
            vector("gamma_dt", "SI s", 3, "control period x adaptation gains of [J, b, g]"),
        ),
        state=(vector("a_hat", "kg m^2 | N m s/rad | N m", 12, "[J x4, b x4, g x4]"),),
        table=(*DESIRED_AND_FEEDFORWARD, vector("q_ddot_d", "rad/s^2")),
        signals=(
            vector("tau_pd", "N m", doc="-K_D s"),
            vector("tau_ff", "N m"),
            vector("tau_adaptive", "N m", doc="Y a_hat"),
            vector("s", "rad/s"),
            vector("a_inertia", "kg m^2"),
            vector("a_viscous", "N m s/rad"),
            vector("a_load", "N m"),
        ),
    )

    def __init__(
        self,
        lam: npt.ArrayLike = 40.0,
        kd: npt.ArrayLike = 15.0,
        gamma: npt.ArrayLike = (0.1, 10.0, 1000.0),
        a0: npt.ArrayLike = (0.0, 0.0, 0.0),
        feedforward: bool = True,
    ) -> None:
        self.lam = gain_vector(lam, "lam")
        self.kd = gain_vector(kd, "kd")
        self.gamma = nonnegative_vector(gamma, "gamma", 3)
        self.a0 = real_vector(a0, "a0 [J, b, g]", 3)
        if not isinstance(feedforward, bool):
            raise ParameterError(f"feedforward must be true or false, got {feedforward!r}")
        self.use_ff = feedforward

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        return {
            "lam": self.lam,
            "kd": self.kd,
            "gamma_dt": context.dt * self.gamma,
            "a_hat": np.repeat(self.a0, 4),
            "q_ddot_d": context.trajectory.q_ddot,
            **desired_and_feedforward(context, self.use_ff),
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
        """Sliding variable, regressor, control and adaptation per joint (module docstring)."""
        a = s.a_hat
        for j in range(4):
            e = q[j] - tab.q_d[k, j]
            e_dot = q_dot[j] - tab.q_dot_d[k, j]
            sv = e_dot + p.lam[j] * e
            y0 = tab.q_ddot_d[k, j] - p.lam[j] * e_dot  # regressor [qr_ddot, qr_dot, 1]
            y1 = tab.q_dot_d[k, j] - p.lam[j] * e
            tau_ad = y0 * a[j] + y1 * a[4 + j] + a[8 + j]
            tau_pd = -p.kd[j] * sv
            sig.s[j] = sv
            sig.tau_pd[j] = tau_pd
            sig.tau_ff[j] = tab.ff[k, j]
            sig.tau_adaptive[j] = tau_ad
            sig.a_inertia[j] = a[j]
            sig.a_viscous[j] = a[4 + j]
            sig.a_load[j] = a[8 + j]
            tau[j] = tab.ff[k, j] + tau_ad + tau_pd
            # a_hat[k+1] = a_hat[k] - h gamma Y^T s (exact ZOH of 1/s, h gamma from setup)
            a[j] -= p.gamma_dt[0] * y0 * sv
            a[4 + j] -= p.gamma_dt[1] * y1 * sv
            a[8 + j] -= p.gamma_dt[2] * sv
