r"""Sliding-mode control with a boundary layer, decentralized per joint, with feed-forward.

Not in the thesis: the robust baseline of the variable-structure literature
([SlotineLi1991]_ chapter 7, [Utkin1977]_; for manipulators [SlotineLi1991]_ section 9.2).
Per actuated joint i, with e = q - q_d (rad)::

    sliding variable   s_i = e_dot_i + lambda_i e_i                          (rad/s)
    control            Gamma_i = Gamma_FF,i - K_D,i s_i - k_i sat(s_i / phi_i)  (N m)
    sat(x) = x for |x| <= 1, sign(x) otherwise

Gamma_FF = M(q_d) q_ddot_d + C q_dot_d + G(q_d) from the nominal model (eq. 2.28). The
switching gain k (N m) dominates what the feed-forward misses (a payload, friction, the
coupling the joints see as a disturbance): outside the boundary layer (|s| > phi) it drives
s towards it at a rate set by k (the reaching condition s s_dot < 0 whenever the
disturbance stays below k); inside, the law is linear, so there is no chattering at the
price of a residual |s| <= phi (the error then decays as e_dot = -lambda e within phi /
lambda rad) [SlotineLi1991]_.

Limiting cases (tested): with k = 0 the law is the PD-FF of eq. 2.27 with K_p = K_D lambda,
K_d = K_D; inside the layer it is PD-FF with K_d = K_D + k / phi, K_p = lambda K_d; outside
it is PD-FF with K_p = K_D lambda, K_d = K_D plus the constant -k sign(s).

Units: lambda 1/s; K_D N m s/rad; k N m; phi rad/s.

Signals: ``s`` (rad/s), ``tau_pd`` (-K_D s), ``tau_switch`` (-k sat(s / phi)), ``tau_ff``.

References
----------
.. [SlotineLi1991] J.-J. E. Slotine and W. Li, *Applied Nonlinear Control*, Prentice Hall, 1991,
   chapters 7 and 9.
.. [Utkin1977] V. I. Utkin, "Variable structure systems with sliding modes", IEEE Transactions on
   Automatic Control 22(2), 212-222, 1977.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Layout, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj.jit import kernel
from veloce_mj_controllers.pd_ff import DESIRED_AND_FEEDFORWARD, desired_and_feedforward
from veloce_mj_controllers.validation import gain_vector, nonnegative_vector

#: The sliding surface every law here declares: its gains (params) and the sliding
#: variable, its linear term and the feed-forward (signals, first in the law's list).
SURFACE_PARAMS = (vector("lam", "1/s"), vector("kd", "N m s/rad"))
#: The surface's tunable gains (the league's search ranges, log scale).
SURFACE_TUNABLE = {"lam": Tunable(10.0, 1000.0, "log"), "kd": Tunable(0.5, 100.0, "log")}
SURFACE_SIGNALS = (
    vector("s", "rad/s"),
    vector("tau_pd", "N m", doc="-K_D s"),
    vector("tau_ff", "N m"),
)


def surface_values(
    lam: NDArray[np.float64], kd: NDArray[np.float64], context: ControlContext
) -> dict[str, npt.ArrayLike]:
    """``setup``'s values of the surface: lambda, K_D, the desired trajectory and Gamma_FF."""
    return {"lam": lam, "kd": kd, **desired_and_feedforward(context, True)}


@kernel
def surface(
    k: int,
    j: int,
    q: NDArray[np.float64],
    q_dot: NDArray[np.float64],
    p: Arrays,
    tab: Arrays,
    sig: Arrays,
) -> float:
    """s = e_dot + lambda e of joint j at tick k (e = q - q_d, rad/s), returned, with the
    signals ``s``, ``tau_pd`` = -K_D s and ``tau_ff`` written."""
    sv: float = (q_dot[j] - tab.q_dot_d[k, j]) + p.lam[j] * (q[j] - tab.q_d[k, j])
    sig.s[j] = sv
    sig.tau_pd[j] = -p.kd[j] * sv
    sig.tau_ff[j] = tab.ff[k, j]
    return sv


@register("sliding_mode")
class SlidingMode(Controller):
    """Sliding-mode controller with a boundary layer (module docstring).

    Parameters
    ----------
    lam : array_like, optional
        Lambda, scalar or (4,), 1/s.
    kd : array_like, optional
        K_D, scalar or (4,), N m s/rad (lam 150 and kd 4 match PD-FF's Kp = 600, Kd = 4:
        a larger K_D amplifies the hardware preset's velocity noise into chattering).
    k : array_like, optional
        Switching gain, scalar or (4,) >= 0, N m.
    phi : array_like, optional
        Boundary-layer width, scalar or (4,) > 0, rad/s.
    """

    TUNABLE = {
        **SURFACE_TUNABLE,
        "k": Tunable(0.01, 20.0, "log"),
        "phi": Tunable(0.01, 50.0, "log"),
    }
    needs_feedforward = True
    layout = Layout(
        params=(*SURFACE_PARAMS, vector("k", "N m"), vector("inv_phi", "s/rad", doc="1 / phi")),
        table=DESIRED_AND_FEEDFORWARD,
        signals=(*SURFACE_SIGNALS, vector("tau_switch", "N m", doc="-k sat(s / phi)")),
    )

    def __init__(
        self,
        lam: npt.ArrayLike = 150.0,
        kd: npt.ArrayLike = 4.0,
        k: npt.ArrayLike = 1.0,
        phi: npt.ArrayLike = 0.5,
    ) -> None:
        self.lam = gain_vector(lam, "lam")
        self.kd = gain_vector(kd, "kd")
        self.k = nonnegative_vector(k, "k")
        self.phi = gain_vector(phi, "phi")

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        return {
            **surface_values(self.lam, self.kd, context),
            "k": self.k,
            "inv_phi": 1.0 / self.phi,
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
        """Gamma = Gamma_FF - K_D s - k sat(s / phi) per joint."""
        for j in range(4):
            sv = surface(k, j, q, q_dot, p, tab, sig)
            sig.tau_switch[j] = -p.k[j] * min(1.0, max(-1.0, sv * p.inv_phi[j]))
            tau[j] = sig.tau_ff[j] + sig.tau_pd[j] + sig.tau_switch[j]
