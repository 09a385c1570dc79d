"""PD with model-based feed-forward (thesis section 2.10, eqs. 2.26-2.28, Table 2.2).

    Gamma    = Gamma_PD + Gamma_FF                                  (2.26)
    Gamma_PD = K_p e + K_d e_dot,   e = q_d - q                      (2.27)
    Gamma_FF = M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d + G(q_d)    (2.28)

K_p (N m/rad) and K_d (N m s/rad) are diagonal; the feed-forward comes precomputed along the
trajectory from the nominal dynamics model named in the scenario (Pinocchio by default), so
the per-step work is two multiply-adds per joint. The law is written once
(:meth:`PDFeedForward.law`): interpreted it is the reference, compiled it runs in the engine's
stepping loop.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Layout, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj.errors import ParameterError
from veloce_mj_controllers.validation import gain_vector


def desired_and_feedforward(
    context: ControlContext, use_ff: bool
) -> dict[str, NDArray[np.float64] | float]:
    """The table columns of the desired trajectory and the feed-forward.

    Parameters
    ----------
    context : ControlContext
        The run's context.
    use_ff : bool
        Include Gamma_FF.

    Returns
    -------
    dict
        ``q_d``, ``q_dot_d`` and ``ff`` (Gamma_FF) per control tick, (n, 4) each; 0 (zeros)
        for Gamma_FF when the feed-forward is off or absent.
    """
    traj = context.trajectory
    ff = context.feedforward if use_ff else None
    return {"q_d": traj.q, "q_dot_d": traj.q_dot, "ff": 0.0 if ff is None else ff}


#: Table fields of the desired trajectory and the feed-forward (PD-FF, L1-FF).
DESIRED_AND_FEEDFORWARD = (
    vector("q_d", "rad", doc="desired joint positions"),
    vector("q_dot_d", "rad/s", doc="desired joint velocities"),
    vector("ff", "N m", doc="feed-forward Gamma_FF (eq 2.28)"),
)


@register("pd_ff")
class PDFeedForward(Controller):
    """PD-FF controller.

    Parameters
    ----------
    kp : array_like, optional
        Proportional gain, scalar or (4,), N m/rad (Table 2.2: 600).
    kd : array_like, optional
        Derivative gain, scalar or (4,), N m s/rad (Table 2.2: 4).
    feedforward : bool, optional
        Include Gamma_FF (False gives a plain PD, for comparison).
    """

    TUNABLE = {"kp": Tunable(50.0, 1e4, "log"), "kd": Tunable(0.5, 100.0, "log")}
    needs_feedforward = True
    layout = Layout(
        params=(vector("kp", "N m/rad"), vector("kd", "N m s/rad")),
        table=DESIRED_AND_FEEDFORWARD,
        signals=(
            vector("tau_pd", "N m", doc="Gamma_PD (eq 2.27)"),
            vector("tau_ff", "N m", doc="Gamma_FF (eq 2.28)"),
        ),
    )

    def __init__(
        self, kp: npt.ArrayLike = 600.0, kd: npt.ArrayLike = 4.0, feedforward: bool = True
    ) -> None:
        self.kp = gain_vector(kp, "kp")
        self.kd = gain_vector(kd, "kd")
        if not isinstance(feedforward, bool):
            raise ParameterError(f"feedforward must be true or false, got {feedforward!r}")
        self.use_ff = feedforward

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        return {"kp": self.kp, "kd": self.kd, **desired_and_feedforward(context, self.use_ff)}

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
        """Eqs 2.26-2.28 per joint."""
        for j in range(4):
            pd = p.kp[j] * (tab.q_d[k, j] - q[j])
            pd += p.kd[j] * (tab.q_dot_d[k, j] - q_dot[j])
            sig.tau_pd[j] = pd
            sig.tau_ff[j] = tab.ff[k, j]
            tau[j] = pd + tab.ff[k, j]
