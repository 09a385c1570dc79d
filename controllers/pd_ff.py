"""PD with model-based feed-forward (thesis section 2.10, eqs. 2.26-2.28, Table 2.2).

    Gamma    = Gamma_PD + Gamma_FF                                  (2.26)
    Gamma_PD = K_p e + K_d e_dot,   e = q_d - q                      (2.27)
    Gamma_FF = M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d + G(q_d)    (2.28)

K_p (N m/rad) and K_d (N m s/rad) are diagonal; the feed-forward comes precomputed along the
trajectory from the nominal dynamics model named in the scenario (Pinocchio by default), so
the per-step work is two multiply-adds.
"""

from __future__ import annotations

import numpy as np

from controllers.validation import gain_vector
from veloce_mj.controller import ControlContext, Controller, register
from veloce_mj.errors import ParameterError


def desired_and_feedforward(context: ControlContext, use_ff: bool):
    """(q_d, q_dot_d, Gamma_FF) per control tick, each (n, 4); zeros for Gamma_FF when the
    feed-forward is off or absent."""
    traj = context.trajectory
    ff = context.feedforward if use_ff else None
    return traj.q, traj.q_dot, (np.zeros_like(traj.q) if ff is None else ff)


@register("pd_ff")
class PDFeedForward(Controller):
    """PD-FF controller.

    Args:
        kp: proportional gain, scalar or (4,), N m/rad (Table 2.2: 600).
        kd: derivative gain, scalar or (4,), N m s/rad (Table 2.2: 4).
        feedforward: include Gamma_FF (False gives a plain PD, for comparison).
    """

    PARAMETERS = {"kp": 600.0, "kd": 4.0, "feedforward": True}
    needs_feedforward = True

    def __init__(self, kp=600.0, kd=4.0, feedforward: bool = True):
        self.kp = gain_vector(kp, "kp")
        self.kd = gain_vector(kd, "kd")
        if not isinstance(feedforward, bool):
            raise ParameterError(f"feedforward must be true or false, got {feedforward!r}")
        self.use_ff = feedforward
        self._tau_pd = np.zeros(4)
        self._tau_ff = np.zeros(4)
        self._tau = np.zeros(4)

    def reset(self, context: ControlContext) -> None:
        self.ctx = context
        self._q_d, self._qd_d, self._ff = desired_and_feedforward(context, self.use_ff)

    def __call__(self, t, q, q_dot):
        k = self.ctx.tick(t)
        np.multiply(self.kp, self._q_d[k] - q, out=self._tau_pd)
        self._tau_pd += self.kd * (self._qd_d[k] - q_dot)
        self._tau_ff[:] = self._ff[k]
        np.add(self._tau_pd, self._tau_ff, out=self._tau)
        return self._tau

    def signals(self):
        return {"tau_pd": self._tau_pd, "tau_ff": self._tau_ff}

    def kernel(self):
        """Compiled fast path (:mod:`veloce_mj.fastpath`): same arithmetic as ``__call__``."""
        from veloce_mj.fastpath import HAVE_NUMBA, Kernel, njit_cached

        if not HAVE_NUMBA:
            return None
        table = np.ascontiguousarray(np.hstack([self._q_d, self._qd_d, self._ff]))
        return Kernel(njit_cached(pd_ff_step), np.zeros(1), np.concatenate([self.kp, self.kd]),
                      table, n_signals=8)


def pd_ff_step(k, t, q, q_dot, tau, state, params, table, sig):
    """Kernel form of :meth:`PDFeedForward.__call__` (params = [kp, kd], table = [q_d,
    q_dot_d, ff] per tick, sig = [tau_pd, tau_ff])."""
    for j in range(4):
        pd = params[j] * (table[k, j] - q[j])
        pd += params[4 + j] * (table[k, 4 + j] - q_dot[j])
        ff = table[k, 8 + j]
        sig[j] = pd
        sig[4 + j] = ff
        tau[j] = pd + ff
