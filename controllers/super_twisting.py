r"""Super-twisting sliding-mode control, decentralized per joint, with feed-forward.

Not in the thesis: the second-order sliding-mode algorithm of Levant [Levant1993]_, a
continuous control that drives the sliding variable and its derivative to zero in finite
time under a Lipschitz disturbance, without the boundary layer's residual
([MorenoOsorio2008]_ gives the Lyapunov proof and the gain conditions). Per actuated
joint i, with e = q - q_d (rad)::

    sliding variable   s_i = e_dot_i + lambda_i e_i                                 (rad/s)
    control            Gamma_i = Gamma_FF,i - K_D,i s_i - k1_i |s_i|^(1/2) sign(s_i) + v_i
    integral term      v_i' = -k2_i sign(s_i)                                        (N m/s)

Gamma_FF from the nominal model (eq. 2.28). v integrates the switching, so the control is
continuous and v converges to (minus) the disturbance; the linear term -K_D s is the usual
addition for a system whose disturbance grows with s [MorenoOsorio2008]_.

Discretization: v advanced by the exact zero-order hold of the integrator, the sign held over
the control period: v[k+1] = v[k] - h k2 sign(s[k]); Gamma at tick k uses v[k].

Limiting cases (tested): with k1 = k2 = 0 the law is PD-FF with K_p = K_D lambda, K_d = K_D;
v after n ticks of one sign of s is -n h k2 sign(s) (closed form).

Units: lambda 1/s; K_D N m s/rad; k1 N m (rad/s)^(-1/2); k2 N m/s.

Signals: ``s`` (rad/s), ``tau_pd`` (-K_D s), ``tau_twist`` (-k1 |s|^(1/2) sign(s)),
``tau_integral`` (v, N m), ``tau_ff``.

References
----------
.. [Levant1993] A. Levant, "Sliding order and sliding accuracy in sliding mode control",
   International Journal of Control 58(6), 1247-1263, 1993.
.. [MorenoOsorio2008] J. A. Moreno and M. Osorio, "A Lyapunov approach to second-order sliding mode
   controllers and observers", 47th IEEE Conference on Decision and Control, 2856-2861, 2008.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Layout, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj_controllers.pd_ff import DESIRED_AND_FEEDFORWARD
from veloce_mj_controllers.sliding_mode import (
    SURFACE_PARAMS,
    SURFACE_SIGNALS,
    SURFACE_TUNABLE,
    surface,
    surface_values,
)
from veloce_mj_controllers.validation import gain_vector, nonnegative_vector


@register("super_twisting")
class SuperTwisting(Controller):
    """Super-twisting controller (module docstring).

    Parameters
    ----------
    lam : array_like, optional
        Lambda, scalar or (4,), 1/s.
    kd : array_like, optional
        K_D, scalar or (4,), N m s/rad (lam 150 and kd 4 match PD-FF's gains).
    k1 : array_like, optional
        Square-root gain, scalar or (4,) >= 0, N m (rad/s)^(-1/2).
    k2 : array_like, optional
        Integral gain, scalar or (4,) >= 0, N m/s.
    """

    TUNABLE = {
        **SURFACE_TUNABLE,
        "k1": Tunable(0.01, 20.0, "log"),
        "k2": Tunable(0.1, 1000.0, "log"),
    }
    needs_feedforward = True
    layout = Layout(
        params=(
            *SURFACE_PARAMS,
            vector("k1", "N m (rad/s)^-1/2"),
            vector("k2_dt", "N m", doc="control period x k2"),
        ),
        state=(vector("v", "N m", doc="integral of -k2 sign(s)"),),
        table=DESIRED_AND_FEEDFORWARD,
        signals=(
            *SURFACE_SIGNALS,
            vector("tau_twist", "N m", doc="-k1 |s|^(1/2) sign(s)"),
            vector("tau_integral", "N m", doc="v"),
        ),
    )

    def __init__(
        self,
        lam: npt.ArrayLike = 150.0,
        kd: npt.ArrayLike = 4.0,
        k1: npt.ArrayLike = 0.5,
        k2: npt.ArrayLike = 10.0,
    ) -> None:
        self.lam = gain_vector(lam, "lam")
        self.kd = gain_vector(kd, "kd")
        self.k1 = nonnegative_vector(k1, "k1")
        self.k2 = nonnegative_vector(k2, "k2")

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        return {
            **surface_values(self.lam, self.kd, context),
            "k1": self.k1,
            "k2_dt": context.dt * self.k2,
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
        """Gamma = Gamma_FF - K_D s - k1 |s|^(1/2) sign(s) + v; v -= h k2 sign(s)."""
        for j in range(4):
            sv = surface(k, j, q, q_dot, p, tab, sig)
            sign = 1.0 if sv > 0.0 else (-1.0 if sv < 0.0 else 0.0)
            sig.tau_twist[j] = -p.k1[j] * math.sqrt(abs(sv)) * sign
            sig.tau_integral[j] = s.v[j]
            tau[j] = sig.tau_ff[j] + sig.tau_pd[j] + sig.tau_twist[j] + s.v[j]
            s.v[j] -= p.k2_dt[j] * sign
