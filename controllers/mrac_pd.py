r"""MRAC with a PD component (thesis chapter 5, eqs 5.1-5.7; normalized MIT rule, eqs 3.20-3.23).

Per joint i (the four joints are treated as independent second-order systems, section 5.3):

    reference model (5.2)   q_m'' = -a1m q_m' - a2m q_m + b_m q_c,   q_c = q_d
                            a1m = 2 delta omega_0,  a2m = b_m = omega_0^2   (unit DC gain, G_m(s))
    control law (5.1, 5.5)  Gamma = Gamma_AD + Gamma_PD
                            Gamma_AD = k_c q_c - theta_1 q_dot - theta_2 q            (5.3)
                            Gamma_PD = -K_p e - K_d e_dot,   e = q - q_m               (5.4)
    sensitivities (3.22-23) phi_1 = G_s(s) q_dot,  phi_2 = G_s(s) q,  G_s = 1/(s^2 + a1m s + a2m)
    adaptation (3.20-21)    theta_j' = gamma_j phi_j e / (eps_j + phi_j^2)       (integer order)
    FO adaptation (5.6-7)   theta_j  = D^-beta ( gamma_j phi_j e / (eps_j + phi_j^2) )

Corrections and readings (thesis silent or inconsistent; ``shared/seed-errata.md``):

* **Units (eq 5.5 adds the position q_c to torques).** Read with an explicit command gain
  ``k_c`` in N m/rad: ``Gamma_AD = k_c q_c - theta_1 q_dot - theta_2 q``. The law as printed is
  ``k_c = 1 N m/rad`` (the default). theta_1 is in N m s/rad, theta_2 in N m/rad; with the
  sensitivity filter as printed (G_s in s^2, so phi_1 in rad s and phi_2 in rad s^2), the
  normalization constants are eps_1 in rad^2 s^2 and eps_2 in rad^2 s^4, and both
  adaptation gains gamma_1, gamma_2 come out in N m s/rad (FO: the fractional integrator has
  the 1/s^beta scaling in band, K_I = omega_c^-beta). The thesis' single epsilon is kept as one
  number used for both laws, each in its unit (``epsilon`` may also be a pair).
  The reference model gain is b_m = omega_0^2 so that q_m follows q_d with unit DC gain, as
  the printed G_m(s) states. A model-matching reading (k_c = J b_m with theta initialized at
  the matched values) turns Gamma_AD into a stiff PD of its own (Kp ~ 1600 N m/rad) and is not
  what Table 5.2's gains were tuned for; ``theta1_0``/``theta2_0``/``command_gain`` allow it.
* **epsilon** is not given by the thesis and decides stability: the sensitivity filter's DC
  gain is 1/a2m = 1.25e-5 s^2, so |phi| ~ 1e-5 and phi^2 ~ 1e-11 << eps for any eps of
  interest; the normalized law then acts as the plain MIT rule with gain gamma/eps, i.e.
  epsilon sets the adaptation speed, and a too small eps makes it too fast (divergence for
  eps <= 3e-6 with Table 5.2's gammas). The
  default was chosen with ``benchmarks/sweep_mrac_epsilon.py`` (stable window eps >= 3.2e-5 in
  every thesis case at 1 and 0.1 ms; 1e-4 is half a decade inside; notes/issue6.md).
* **delta**: Table 5.2 prints 0.70; the stated rise time 7.6 ms and overshoot 4.32 % hold for
  delta = 1/sqrt(2), the default here.
* **Fractional integrator**: Charef's approximation of 1/s^beta (``charef_integrator``) on
  [omega_min, omega_max]; omega_min = 1e-4 rad/s reaches far below 1/(run length) (errata: the
  approximation levels off for t >~ 1/omega_c), omega_max = 1e3 rad/s stays below the
  Nyquist frequency of every control period offered (pi/1e-3 s), so the same filter is used
  at every period.

Discretization (all exact, matrices precomputed in ``reset``): the reference model with a
first-order hold on q_c (q_d is known one sample ahead), the sensitivity filters with a
zero-order hold on the measured q, q_dot, the integer adaptation as the exact ZOH of 1/s
(theta[k+1] = theta[k] + h rate[k]) and the FO one as the exact ZOH of Charef's rational
approximation (:class:`veloce_mj.fractional.FractionalFilter`). At tick k the controller
uses q_m(t_k), phi(t_k), theta(t_k) (which depend on past inputs only) and then advances the
states to t_{k+1}.

Signals: ``tau_pd``, ``tau_adaptive`` (Gamma_AD), ``tau_ff`` (zero: no feed-forward),
``theta1``, ``theta2``, ``phi1``, ``phi2``, ``q_m``, ``q_m_dot`` (reference-model output, so
errors can be reported against q_m as well as q_d), ``e_m`` (q - q_m).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.discrete import zoh_foh
from controllers.validation import gain_vector, positive
from veloce_mj.controller import ControlContext, Controller, register
from veloce_mj.errors import FractionalError, ParameterError
from veloce_mj.fractional.kernels import step_kernel as fractional_step  # numba, or None

#: Chosen from the epsilon sweep (benchmarks/sweep_mrac_epsilon.py, notes/issue6.md).
DEFAULT_EPSILON = 1e-4
#: Reference-model damping (errata: 1/sqrt(2) gives the stated 7.6 ms rise, 4.32 % overshoot).
DEFAULT_DELTA = 1.0 / math.sqrt(2.0)


def fractional_integrator(beta: float, y_db: float, omega_min: float, omega_max: float):
    """Charef's 1/s^beta (or None for beta = 1), with errors turned into ParameterError."""
    from veloce_mj.fractional import charef_integrator

    if beta == 1.0:
        return None
    try:
        return charef_integrator(beta, y_db, omega_min, omega_max)
    except FractionalError as exc:
        raise ParameterError(f"fractional adaptation: {exc}") from None


def check_order(beta, name: str = "order") -> float:
    b = positive(beta, name)
    if b > 1.0:
        raise ParameterError(f"{name} must be in (0, 1] (1 = integer order), got {beta!r}")
    return b


@register("mrac_pd")
class MracPD(Controller):
    """MRAC-PD controller (thesis chapter 5, Table 5.2; module docstring for the equations).

    Args:
        kp: PD proportional gain on e = q - q_m, N m/rad (Table 5.2: 490).
        kd: PD derivative gain, N m s/rad (Table 5.2: 16).
        gamma1: adaptation gain of theta_1 (velocity), N m s/rad (Table 5.2: 12e3).
        gamma2: adaptation gain of theta_2 (position), N m s/rad (Table 5.2: 8e3).
        omega0: reference-model natural frequency, rad/s (Table 5.2: 282.84).
        delta: reference-model damping (errata: 1/sqrt(2); Table 5.2 prints 0.70).
        epsilon: normalization constant of eqs 3.20-3.21 (scalar for both laws, or a pair
            [eps_1 rad^2 s^2, eps_2 rad^2 s^4]); not given by the thesis.
        command_gain: k_c, gain of q_c in Gamma_AD, N m/rad (1 = the law as printed).
        order: order beta of the adaptation law's integrator, 0 < beta <= 1 (1: integer
            order, eqs 3.20-3.21; thesis FO case: 0.8, eqs 5.6-5.7).
        y_db, omega_min, omega_max: Charef approximation of 1/s^beta (dB, rad/s, rad/s).
        theta1_0, theta2_0: initial estimates, N m s/rad and N m/rad.
    """

    PARAMETERS = {
        "kp": 490.0, "kd": 16.0, "gamma1": 12e3, "gamma2": 8e3, "omega0": 282.84,
        "delta": DEFAULT_DELTA, "epsilon": DEFAULT_EPSILON, "command_gain": 1.0,
        "order": 1.0, "y_db": 1.0, "omega_min": 1e-4, "omega_max": 1e3,
        "theta1_0": 0.0, "theta2_0": 0.0,
    }
    needs_feedforward = False

    def __init__(self, kp=490.0, kd=16.0, gamma1=12e3, gamma2=8e3, omega0=282.84,
                 delta=DEFAULT_DELTA, epsilon=DEFAULT_EPSILON, command_gain=1.0,
                 order=1.0, y_db=1.0, omega_min=1e-4, omega_max=1e3, theta1_0=0.0,
                 theta2_0=0.0):
        self.kp = gain_vector(kp, "kp")
        self.kd = gain_vector(kd, "kd")
        self.gamma1 = gain_vector(gamma1, "gamma1")
        self.gamma2 = gain_vector(gamma2, "gamma2")
        self.omega0 = positive(omega0, "omega0 (reference model natural frequency)")
        try:
            self.delta = float(delta)
        except (TypeError, ValueError):
            raise ParameterError(f"delta must be a number, got {delta!r}") from None
        if not (math.isfinite(self.delta) and self.delta > 0):
            raise ParameterError(f"delta must be > 0 for a Hurwitz reference model "
                                 f"s^2 + 2 delta omega0 s + omega0^2, got {delta!r}")
        eps = np.broadcast_to(np.asarray(epsilon, dtype=float), (2,)) if np.ndim(epsilon) \
            else np.full(2, float(epsilon))
        if eps.shape != (2,) or not np.all(np.isfinite(eps)) or np.any(eps <= 0):
            raise ParameterError(f"epsilon must be > 0 (a number or a pair), got {epsilon!r}")
        self.epsilon = eps.copy()
        self.command_gain = gain_vector(command_gain, "command_gain")
        self.order = check_order(order)
        self.y_db = positive(y_db, "y_db")
        self.omega_min = positive(omega_min, "omega_min")
        self.omega_max = positive(omega_max, "omega_max")
        self._approx = fractional_integrator(self.order, self.y_db, self.omega_min,
                                             self.omega_max)
        self.theta0 = np.concatenate([np.broadcast_to(np.asarray(theta1_0, float), (4,)),
                                      np.broadcast_to(np.asarray(theta2_0, float), (4,))])
        if not np.all(np.isfinite(self.theta0)):
            raise ParameterError("theta1_0/theta2_0 must be finite")
        # stacked per-channel constants: channels 0-3 theta_1, 4-7 theta_2
        self._gam = np.concatenate([self.gamma1, self.gamma2])
        self._eps = np.repeat(self.epsilon, 4)
        z4 = np.zeros(4)
        self._tau = z4.copy()
        self._tau_pd, self._tau_ad, self._tau_ff = z4.copy(), z4.copy(), z4.copy()
        self._theta = self.theta0.copy()
        self._phi = np.zeros(8)
        self._qm, self._vm, self._e = z4.copy(), z4.copy(), z4.copy()
        self._rate = np.zeros(8)
        self._tmp8 = np.zeros(8)
        self._tmp4 = np.zeros(4)
        self._qm_k, self._vm_k, self._theta_k = z4.copy(), z4.copy(), np.zeros(8)
        self._fo = None

    # ------------------------------------------------------------------ setup
    def reset(self, context: ControlContext) -> None:
        self.ctx = context
        h = context.dt
        traj = context.trajectory
        self._q_c = traj.q
        self._n = len(traj.t)
        w0, d = self.omega0, self.delta
        self.a1m, self.a2m = 2.0 * d * w0, w0 * w0
        self.b_m = self.a2m
        A = np.array([[0.0, 1.0], [-self.a2m, -self.a1m]])
        Phi, G0, G1 = zoh_foh(A, np.array([0.0, 1.0]), h)
        # reference model (input b_m q_c, first-order hold on q_c)
        self._P = Phi
        self._g0 = G0[:, 0] * self.b_m
        self._g1 = G1[:, 0] * self.b_m / h
        # sensitivity filters G_s = 1/(s^2 + a1m s + a2m), ZOH input
        self._s0 = G0[:, 0].copy()
        # states: reference model (q_m, q_m_dot) per joint; filters (phi, phi_dot) x 8
        self._qm[:] = traj.q[0]
        self._vm[:] = traj.q_dot[0]
        q0 = traj.q[0]
        # filters start at their steady state for the initial (resting) measurement
        self._zf = np.zeros((8, 2))
        self._zf[4:, 0] = q0 / self.a2m
        self._zin = np.zeros(8)
        self._ztmp = np.zeros((8, 2))
        self._ztmp2 = np.zeros((8, 2))
        self._theta[:] = self.theta0
        if self._approx is not None:
            from veloce_mj.fractional import FractionalFilter

            try:
                self._fo = FractionalFilter(self._approx, h, channels=8)
            except FractionalError as exc:
                raise ParameterError(f"fractional adaptation at control period {h:g} s: "
                                     f"{exc}") from None
            self._fo_out = np.zeros(8)
        else:
            self._fo = None
        self._PT = np.ascontiguousarray(Phi.T)
        self._xm = np.zeros((2, 4))
        self._xm_new = np.zeros((2, 4))
        self._outer = np.zeros((2, 4))
        self._phi[:] = self._zf[:, 0]
        self._qm_k[:] = self._qm
        self._vm_k[:] = self._vm
        self._theta_k[:] = self._theta

    # ------------------------------------------------------------------ step
    def __call__(self, t, q, q_dot):
        k = self.ctx.tick(t)
        qm, vm, e = self._qm, self._vm, self._e
        # outputs at t_k (they depend on past inputs only)
        self._qm_k[:] = qm
        self._vm_k[:] = vm
        self._phi[:] = self._zf[:, 0]
        np.subtract(q, qm, out=e)
        # normalized MIT rates (eqs 3.20-3.21), channels [theta_1 x4, theta_2 x4]
        phi, rate, tmp = self._phi, self._rate, self._tmp8
        np.multiply(phi, phi, out=tmp)
        tmp += self._eps
        np.divide(phi, tmp, out=rate)
        rate[:4] *= e
        rate[4:] *= e
        rate *= self._gam
        theta = self._theta
        if self._fo is not None:  # theta(t_k) = D^-beta(rate) from past rates, + theta_0
            self._fo.step(rate, out=self._fo_out)
            np.add(self._fo_out, self.theta0, out=theta)
        self._theta_k[:] = theta
        # control law (5.5)
        qc = self._q_c[k]
        np.multiply(self.command_gain, qc, out=self._tau_ad)
        np.multiply(theta[:4], q_dot, out=self._tmp4)
        self._tau_ad -= self._tmp4
        np.multiply(theta[4:], q, out=self._tmp4)
        self._tau_ad -= self._tmp4
        np.subtract(q_dot, vm, out=self._tmp4)
        self._tmp4 *= self.kd
        np.multiply(self.kp, e, out=self._tau_pd)
        self._tau_pd += self._tmp4
        np.negative(self._tau_pd, out=self._tau_pd)
        np.add(self._tau_ad, self._tau_pd, out=self._tau)
        # advance the states to t_{k+1}
        if self._fo is None:  # exact ZOH of 1/s
            rate *= self.ctx.dt
            theta += rate
        P, g0, g1 = self._P, self._g0, self._g1
        qc_next = self._q_c[k + 1] if k + 1 < self._n else qc
        dq = self._tmp4
        np.subtract(qc_next, qc, out=dq)
        xm = self._xm
        xm[0] = qm
        xm[1] = vm
        # P @ x_m written out (two products and a sum per element, no BLAS, whose fused
        # multiply-adds the compiled kernel could not reproduce portably)
        np.multiply(P[:, :1], xm[0], out=self._xm_new)
        self._xm_new += np.multiply(P[:, 1:], xm[1], out=self._outer)
        self._xm_new += np.multiply.outer(g0, qc, out=self._outer)
        self._xm_new += np.multiply.outer(g1, dq, out=self._outer)
        qm[:] = self._xm_new[0]
        vm[:] = self._xm_new[1]
        zin = self._zin
        zin[:4] = q_dot
        zin[4:] = q
        zf = self._zf
        np.multiply(zf[:, :1], self._PT[0], out=self._ztmp)  # z_f @ P^T written out, as above
        self._ztmp += np.multiply(zf[:, 1:], self._PT[1], out=self._ztmp2)
        np.multiply(zin[:, None], self._s0, out=zf)
        zf += self._ztmp
        return self._tau

    def signals(self):
        return {"tau_pd": self._tau_pd, "tau_ff": self._tau_ff, "tau_adaptive": self._tau_ad,
                "theta1": self._theta_k[:4], "theta2": self._theta_k[4:],
                "phi1": self._phi[:4], "phi2": self._phi[4:], "q_m": self._qm_k,
                "q_m_dot": self._vm_k, "e_m": self._e}

    # ------------------------------------------------------------------ compiled path
    def kernel(self):
        """Compiled fast path (:mod:`veloce_mj.fastpath`): :func:`mrac_pd_step` on a copy of
        the state set by :meth:`reset` (a compiled run does not update the attributes)."""
        from veloce_mj.fastpath import HAVE_NUMBA, Kernel, njit_cached

        if not HAVE_NUMBA:
            return None
        fo = self._fo
        m = 0 if fo is None else fo.n_modes
        params = [self.kp, self.kd, self.command_gain, self._gam, self._eps, self.theta0,
                  self._PT.reshape(-1), self._g0, self._g1, self._s0,
                  [self.ctx.dt, float(fo is not None), m, 0.0 if fo is None else fo.discrete.d]]
        z = np.vstack([np.column_stack([self._qm, self._vm]), self._zf])
        state = np.zeros(_MS_X + 16 * m)
        state[_MS_Z:_MS_Z + 24] = z.reshape(-1)
        state[_MS_THETA:_MS_THETA + 8] = self._theta
        if fo is not None:
            x, ad, bd, c, _ = fo.kernel_args()
            state[_MS_X:] = x.reshape(-1).view(np.float64)
            params += [np.ascontiguousarray(a).view(np.float64) for a in (ad, bd, c)]
        params = np.concatenate(params)
        assert len(params) == _MP_FO + 6 * m
        table = np.ascontiguousarray(self._q_c, dtype=np.float64)
        return Kernel(njit_cached(mrac_pd_step), state, params, table, n_signals=40)


# Layout of the compiled path (mrac_pd_step), offsets into the float64 arrays.
# params: kp, kd, command_gain (4,) each; gamma, epsilon, theta_0 (8,) each, stacked
# [theta_1 x4, theta_2 x4]; P^T (2x2 row-major, P the exact transition matrix shared by the
# reference model and the sensitivity filters); g0, g1 (reference model, FOH input) and s0
# (sensitivity filters, ZOH input), (2,) each; the scalars dt, fo (1.0: fractional
# adaptation), m (modes of the FO integrator), d (its feed-through); then, FO only, the modal
# coefficients ad, bd, c, (m,) complex each as (re, im) pairs (float64 views of complex128).
_MP_KP, _MP_KD, _MP_KC, _MP_GAM, _MP_EPS, _MP_TH0 = 0, 4, 8, 12, 20, 28
_MP_PT, _MP_G0, _MP_G1, _MP_S0 = 36, 40, 42, 44
_MP_DT, _MP_ISFO, _MP_M, _MP_D, _MP_FO = 46, 47, 48, 49, 50
# state: z (12, 2) row-major, the second-order states that P advances: rows 0-3 (q_m, q_m_dot)
# per joint (reference model), rows 4-11 (phi, phi_dot) per sensitivity filter, channels
# [q_dot x4, q x4]; theta (8,); scratch: rates (8,), FO output (8,), z P^T (12, 2); then, FO
# only, the modal state (8, m) complex as (re, im) pairs.
_MS_Z, _MS_THETA, _MS_RATE, _MS_FOY, _MS_ZP, _MS_X = 0, 24, 32, 40, 48, 72


def mrac_pd_step(k, t, q, q_dot, tau, state, params, table, sig):
    """Kernel form of :meth:`MracPD.__call__`, operation for operation (layouts above).

    table: q_c = q_d per tick (n_ticks, 4). sig (40,): tau_pd, tau_ff, tau_adaptive, theta1,
    theta2, phi1, phi2, q_m, q_m_dot, e_m (the order of :meth:`MracPD.signals`).

    Rounding: the 2x2 products ``P @ x_m`` and ``z_f @ P^T`` are written out as two products
    and a sum per element in both paths (no BLAS: its fused multiply-adds are not
    reproducible by plain code and cost ~1.5 us per call right after ``mj_step``), so the
    two paths agree bit for bit.
    The FO modal step calls the compiled :func:`veloce_mj.fractional.kernels.step_loops`,
    the numpy path's own numba backend.
    """
    z = state[_MS_Z:_MS_Z + 24].reshape((12, 2))
    theta = state[_MS_THETA:_MS_THETA + 8]
    rate = state[_MS_RATE:_MS_RATE + 8]
    e = sig[36:40]
    # outputs at t_k (they depend on past inputs only)
    for j in range(4):
        sig[28 + j] = z[j, 0]
        sig[32 + j] = z[j, 1]
        e[j] = q[j] - z[j, 0]
    # normalized MIT rates (eqs 3.20-3.21), channels [theta_1 x4, theta_2 x4]
    for c in range(8):
        phi = z[4 + c, 0]
        sig[20 + c] = phi
        rate[c] = phi / (phi * phi + params[_MP_EPS + c]) * e[c % 4] * params[_MP_GAM + c]
    fo = params[_MP_ISFO] != 0.0
    if fo:  # theta(t_k) = D^-beta(rate) from past rates, + theta_0
        m = int(params[_MP_M])
        d = params[_MP_D]
        x = state[_MS_X:_MS_X + 16 * m].view(np.complex128).reshape((8, m))
        ad = params[_MP_FO:_MP_FO + 2 * m].view(np.complex128)
        bd = params[_MP_FO + 2 * m:_MP_FO + 4 * m].view(np.complex128)
        cc = params[_MP_FO + 4 * m:_MP_FO + 6 * m].view(np.complex128)
        fractional_step(x, ad, bd, cc, d, rate, state[_MS_FOY:_MS_FOY + 8])
        for c in range(8):
            theta[c] = state[_MS_FOY + c] + params[_MP_TH0 + c]
    for c in range(8):
        sig[12 + c] = theta[c]
    # control law (5.5)
    for j in range(4):
        tau_ad = params[_MP_KC + j] * table[k, j]
        tau_ad -= theta[j] * q_dot[j]
        tau_ad -= theta[4 + j] * q[j]
        tau_pd = -(params[_MP_KP + j] * e[j] + (q_dot[j] - z[j, 1]) * params[_MP_KD + j])
        sig[j] = tau_pd
        sig[4 + j] = 0.0
        sig[8 + j] = tau_ad
        tau[j] = tau_ad + tau_pd
    # advance the states to t_{k+1}
    if not fo:  # exact ZOH of 1/s
        dt = params[_MP_DT]
        for c in range(8):
            theta[c] += rate[c] * dt
    zp = state[_MS_ZP:_MS_ZP + 24].reshape((12, 2))
    pt = params[_MP_PT:_MP_PT + 4].reshape((2, 2))
    for i in range(12):
        for r in range(2):
            a = z[i, 0] * pt[0, r]
            zp[i, r] = a + z[i, 1] * pt[1, r]
    kn = k + 1 if k + 1 < table.shape[0] else k
    for j in range(4):  # reference model, FOH on q_c
        qc = table[k, j]
        dq = table[kn, j] - qc
        for r in range(2):
            z[j, r] = zp[j, r] + params[_MP_G0 + r] * qc + params[_MP_G1 + r] * dq
    for c in range(8):  # sensitivity filters, ZOH on [q_dot, q]
        zin = q_dot[c] if c < 4 else q[c - 4]
        for r in range(2):
            z[4 + c, r] = zin * params[_MP_S0 + r] + zp[4 + c, r]
