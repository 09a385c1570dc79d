r"""L1 adaptive controller with model-based feed-forward (thesis chapter 6, eqs 6.2-6.14).

Per joint (all matrices of Table 6.1 are diagonal, so the joints decouple except through the
norm ``||r_t||``):

    filtered error (6.2)   r = (q_dot - q_dot_d) + Lambda (q - q_d)
    control law (6.3)      Gamma = Gamma_m + Gamma_ad + Gamma_FF,   Gamma_m = A_m r
                           Gamma_FF = M(q_d) q_ddot_d + C(q_d, q_dot_d) q_dot_d + G(q_d)
    predictor (6.8)        r_hat' = A_m r_hat + Gamma_ad - (theta_hat ||r_t|| + sigma_hat)
                                    - K r_tilde,            r_tilde = r_hat - r,  r_hat(0) = r(0)
    adaptation (6.11)      theta_hat' = gamma Proj(theta_hat, P r_tilde ||r_t||)
                           sigma_hat' = gamma Proj(sigma_hat, P r_tilde)
    FO adaptation (6.12-13) theta_hat = D^-alpha(gamma Proj(...)), sigma_hat likewise
    filter (6.10, 6.14)    Gamma_ad = C(s) eta_hat,  eta_hat = theta_hat ||r_t|| + sigma_hat
                           C(s) = omega_c/(s + omega_c)   or   1/(1 + s/omega_c)^beta (FO)

with ``A_m^T P + P A_m = -Q`` (diagonal: P = Q / (-2 A_m); Table 6.1: P = 1/16) and the
projection operator of appendix 4 (:mod:`controllers.projection`) with bounds theta_max and
sigma_max on the Euclidean norms of the 4-vectors theta_hat and sigma_hat.

Signs: with (6.4) ``r' = A_m r + Gamma_ad - eta``, the error dynamics (6.9) are
``r_tilde' = (A_m - K) r_tilde - (theta_tilde ||r_t|| + sigma_tilde)`` and the Lyapunov
function ``r_tilde^T P r_tilde + (theta_tilde^2 + sigma_tilde^2)/gamma`` decreases with the
``+gamma P r_tilde`` laws above (one consistent convention, errata: appendix 3 uses the other).

Readings (the thesis is silent):

* ``||r_t||_{L_inf}`` is the truncated L-infinity norm of eq 6.7, i.e. the running maximum over
  [0, t] of ``max_i |r_i|`` (``norm = "truncated"``, default); ``norm = "instantaneous"`` uses
  ``max_i |r_i(t)|`` instead.
* Units are as printed: the torque enters the r-dynamics with an implicit unit input gain
  (A_m in N m s/rad as a torque gain, 1/s in the predictor); eta absorbs the true M^-1.
* The projection tolerance eps_theta (appendix 4) is not given: 0.1 (estimates stay within
  theta_max sqrt(1.1)).
* FO integrator: Charef 1/s^alpha on [1e-4, 1e3] rad/s (band far below 1/(run length), top
  below the Nyquist frequency of a 1 ms control period). FO filter: Charef
  1/(1 + s/omega_c)^beta up to 1e3 rad/s (unit DC gain by construction).

Discretization (stable at every control period; K = 3000 and gamma = 1e6 make the predictor
stiff: (K - A_m) h = 3 at h = 1 ms, beyond explicit Euler's limit of 2):

* the predictor is advanced over each sample with the exact solution of its linear ODE, the
  held inputs (Gamma_ad, eta_hat: zero-order hold, as applied) and the measured r
  interpolated linearly between the two ticks (first-order hold, both ends are known when
  the step is taken at the next tick)::

      r_hat[k] = a r_hat[k-1] + b (Gamma_ad[k-1] - eta_hat[k-1] + K r[k-1])
                 + g K (r[k] - r[k-1]),      a = exp((A_m - K) h),  b = (1 - a)/(K - A_m)

  A zero-order hold on r would make the predictor lag the measurement by one sample; with
  1/K = 0.33 ms that lag is 3x the predictor's time constant at h = 1 ms and made the
  adaptation ~3x faster than the continuous law (and the FO variants limit-cycle at 1 ms);
  with the first-order hold the sampled loop matches the continuous one within 1 % already
  at 1 ms on a linear plant (notes/issue6.md);
* the integer adaptation is the exact ZOH of 1/s with the projected rate held over the sample
  (``theta[k+1] = theta[k] + h gamma Proj(theta[k], y[k])``), then clipped back onto
  ``Omega_1`` if the sample stepped over the boundary (:meth:`ProjectionSet.project_step`);
  the FO adaptation is the exact ZOH of Charef's rational approximation
  (:class:`veloce_mj.fractional.FractionalFilter`) with the same projected input, its output
  clipped to ``Omega_1``;
* C(s) is the exact ZOH of the first-order filter, of a general rational ``filter_num /
  filter_den``, or of Charef's FO filter.

With the stiff pole treated exactly, the sampled predictor/adaptation loop
``(z - a)(z - 1) + h gamma P b = 0`` is stable for ``h < (K - A_m)/(gamma P)`` (48 ms with
Table 6.1), far beyond the 1 ms period offered.

Signals: ``tau_pd`` (Gamma_m = A_m r, the linear feedback), ``tau_ff``, ``tau_adaptive``
(Gamma_ad), ``theta_hat``, ``sigma_hat``, ``eta_hat`` (filter input), ``r``, ``r_hat``,
``r_tilde`` (predictor error), ``r_norm``.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.discrete import RationalFilter, check_rational, first_order_zoh, zoh_foh
from controllers.mrac_pd import check_order, fractional_integrator
from controllers.pd_ff import desired_and_feedforward
from controllers.projection import ProjectionSet
from controllers.validation import positive
from veloce_mj.controller import ControlContext, Controller, register
from veloce_mj.errors import FractionalError, ParameterError
from veloce_mj.fractional.kernels import step_kernel as fractional_step  # numba, or None

_NORMS = ("truncated", "instantaneous")


def _diag(value, name: str) -> np.ndarray:
    """A diagonal matrix parameter as its (4,) diagonal (scalar, 4 values or 4x4 diagonal)."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a number, 4 numbers or a 4x4 diagonal matrix, "
                             f"got {value!r}") from None
    if a.shape == (4, 4):
        if np.any(a - np.diag(np.diag(a))):
            raise ParameterError(f"{name} must be diagonal (the controller treats the joints "
                                 f"separately), got {value!r}")
        a = np.diag(a)
    try:
        d = np.broadcast_to(a, (4,)).astype(float)
    except ValueError:
        raise ParameterError(f"{name} must be a number, 4 numbers or a 4x4 diagonal matrix, "
                             f"got {value!r}") from None
    if not np.all(np.isfinite(d)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return d


class L1Core:
    """Predictor, projection-based adaptation and low-pass filter of L1-FF (eqs 6.8-6.14).

    Works on the filtered error r (4,) only, so that it can be tested on a linear plant
    ``r' = A_m r + Gamma_ad - eta`` (tests). All arguments are (4,) diagonals or scalars as
    validated by :class:`L1FeedForward`.
    """

    def __init__(self, a_m, k_gain, gamma, p_diag, theta_set: ProjectionSet,
                 sigma_set: ProjectionSet, dt: float, adaptation_approx=None,
                 filter_kind: str = "first_order", filter_cutoff: float = 50.0,
                 filter_approx=None, filter_num=None, filter_den=None, norm: str = "truncated"):
        self.a_m, self.K, self.gamma, self.P = a_m, k_gain, gamma, p_diag
        self.theta_set, self.sigma_set = theta_set, sigma_set
        self.dt = dt
        self.norm_kind = norm
        ao = a_m - k_gain
        # exact sampled predictor: ZOH on the held inputs, FOH on the measured r (K r term)
        self._a = np.empty(4)
        self._b = np.empty(4)
        self._g = np.empty(4)
        for i in range(4):
            phi, g0, g1 = zoh_foh(np.array([[ao[i]]]), np.array([1.0]), dt)
            self._a[i], self._b[i], self._g[i] = phi[0, 0], g0[0, 0], g1[0, 0] / dt
        self._g *= k_gain
        self._r_prev = np.zeros(4)
        self._started = False
        z4 = np.zeros(4)
        self.r_hat, self.r_tilde = z4.copy(), z4.copy()
        self.theta, self.sigma, self.eta = z4.copy(), z4.copy(), z4.copy()
        self.tau_ad = z4.copy()
        self.theta_k, self.sigma_k, self.r_hat_k = z4.copy(), z4.copy(), z4.copy()
        self.norm = 0.0
        self._y, self._u, self._tmp = z4.copy(), z4.copy(), z4.copy()
        self._u8 = np.zeros(8)
        # adaptation integrator
        self._fo = None
        if adaptation_approx is not None:
            from veloce_mj.fractional import FractionalFilter

            self._fo = FractionalFilter(adaptation_approx, dt, channels=8)
            if self._fo.discrete.d != 0.0:
                raise ParameterError("fractional adaptation integrator must be strictly proper")
            self._fo_c = np.asarray(self._fo.discrete.c)
            self._fo_acc = np.zeros(8, dtype=complex)
            self._fo_y = np.zeros(8)
        # low-pass filter C(s)
        self.filter_kind = filter_kind
        if filter_kind == "first_order":
            self._fa, fb = first_order_zoh(-filter_cutoff, dt)
            self._fb = fb * filter_cutoff
            self._fx = z4.copy()
        elif filter_kind == "rational":
            self._rf = RationalFilter(filter_num, filter_den, dt, channels=4)
        elif filter_kind == "fractional":
            from veloce_mj.fractional import FractionalFilter

            self._ff = FractionalFilter(filter_approx, dt, channels=4)
            self._ff_out = z4.copy()
        else:
            raise ParameterError(f"unknown filter kind {filter_kind!r}")

    def reset(self, r0: np.ndarray) -> None:
        """Zero estimates and filters; predictor at r(0) = r0."""
        self.r_hat[:] = r0
        self.r_tilde[:] = 0.0
        for a in (self.theta, self.sigma, self.eta, self.theta_k, self.sigma_k):
            a[:] = 0.0
        self.r_hat_k[:] = r0
        self._r_prev[:] = r0
        self._started = False
        self.tau_ad[:] = 0.0
        self.norm = 0.0
        if self._fo is not None:
            self._fo.reset()
        if self.filter_kind == "first_order":
            self._fx[:] = 0.0
        elif self.filter_kind == "rational":
            self._rf.reset()
        else:
            self._ff.reset()

    def step(self, r: np.ndarray) -> np.ndarray:
        """One control tick with the measured filtered error r(t_k); returns Gamma_ad(t_k)."""
        tmp = self._tmp
        if self._started:
            # predictor (eq 6.8) from t_{k-1} to t_k: Gamma_ad and eta_hat were held, r is
            # known at both ends (first-order hold), exact solution of the linear ODE
            np.subtract(r, self._r_prev, out=tmp)
            tmp *= self._g
            self.r_hat *= self._a
            self.r_hat += tmp
            np.multiply(self.K, self._r_prev, out=tmp)
            tmp += self.tau_ad
            tmp -= self.eta
            tmp *= self._b
            self.r_hat += tmp
        else:
            self.r_hat[:] = r  # r_hat(0) = r(0)
            self._started = True
        self._r_prev[:] = r
        n_inst = float(np.max(np.abs(r)))
        if self.norm_kind == "truncated":
            if n_inst > self.norm:
                self.norm = n_inst
        else:
            self.norm = n_inst
        n = self.norm
        theta, sigma = self.theta, self.sigma
        if self._fo is not None:  # estimates at t_k = FO-filter output from past inputs
            np.dot(self._fo.state, self._fo_c, out=self._fo_acc)
            self._fo_y[:] = self._fo_acc.real
            theta[:] = self._fo_y[:4]
            sigma[:] = self._fo_y[4:]
            self.theta_set.clip(theta)
            self.sigma_set.clip(sigma)
        np.subtract(self.r_hat, r, out=self.r_tilde)
        self.theta_k[:] = theta
        self.sigma_k[:] = sigma
        self.r_hat_k[:] = self.r_hat
        eta = self.eta
        np.multiply(theta, n, out=eta)
        eta += sigma
        # Gamma_ad(t_k) = C(s) eta_hat: output from the filter state, then advance
        tau = self.tau_ad
        if self.filter_kind == "first_order":
            tau[:] = self._fx
            self._fx *= self._fa
            self._fx += self._fb * eta
        elif self.filter_kind == "rational":
            tau[:] = self._rf.step(eta)
        else:
            self._ff.step(eta, out=self._ff_out)
            tau[:] = self._ff_out
        # adaptation rates y = P r_tilde (sigma), P r_tilde ||r_t|| (theta)
        y = self._y
        np.multiply(self.P, self.r_tilde, out=y)
        u = self._u
        if self._fo is None:
            np.multiply(y, self.gamma * self.dt * n, out=u)
            self.theta_set.project_step(theta, u)
            np.multiply(y, self.gamma * self.dt, out=u)
            self.sigma_set.project_step(sigma, u)
        else:
            u8 = self._u8
            np.multiply(y, self.gamma * n, out=u)
            self.theta_set.proj(theta, u, out=u)
            u8[:4] = u
            np.multiply(y, self.gamma, out=u)
            self.sigma_set.proj(sigma, u, out=u)
            u8[4:] = u
            self._fo.step(u8)
        return tau


@register("l1_ff")
class L1FeedForward(Controller):
    """L1-FF controller (thesis chapter 6, Table 6.1; module docstring for the equations).

    Args:
        lam: Lambda, position weight of r, 1/s (Table 6.1: 40).
        a_m: A_m, Hurwitz diagonal (Table 6.1: -8).
        gamma: adaptation gain (Table 6.1: 1e6).
        q: Q of the Lyapunov equation, positive diagonal (Table 6.1: 1).
        k: K, loop-shaping gain of the predictor, >= 0 (Table 6.1: 3000).
        theta_max, sigma_max: projection bounds on |theta_hat|, |sigma_hat| (Table 6.1: 30).
        eps_theta: projection tolerance of appendix 4, in (0, 1) (thesis silent: 0.1).
        adaptation_order: order alpha of the adaptation integrator, (0, 1] (1: integer; thesis
            FO case: 0.75).
        filter_cutoff: omega_c of C(s), rad/s (Table 6.1: 50; FO filter case: 37).
        filter_order: beta of C(s) = 1/(1 + s/omega_c)^beta, (0, 1] (1: 50/(s + 50); FO: 0.55).
        filter_num, filter_den: a general strictly proper C(s) (coefficients, highest power
            first) instead of cutoff/order; must have C(0) = 1.
        y_db, omega_min, omega_max: Charef approximations (dB, rad/s, rad/s).
        norm: "truncated" (||r_t||_L_inf of eq 6.7, default) or "instantaneous".
        feedforward: include Gamma_FF.
    """

    PARAMETERS = {
        "lam": 40.0, "a_m": -8.0, "gamma": 1e6, "q": 1.0, "k": 3000.0, "theta_max": 30.0,
        "sigma_max": 30.0, "eps_theta": 0.1, "adaptation_order": 1.0, "filter_cutoff": 50.0,
        "filter_order": 1.0, "filter_num": None, "filter_den": None, "y_db": 1.0,
        "omega_min": 1e-4, "omega_max": 1e3, "norm": "truncated", "feedforward": True,
    }
    needs_feedforward = True

    def __init__(self, lam=40.0, a_m=-8.0, gamma=1e6, q=1.0, k=3000.0, theta_max=30.0,
                 sigma_max=30.0, eps_theta=0.1, adaptation_order=1.0, filter_cutoff=50.0,
                 filter_order=1.0, filter_num=None, filter_den=None, y_db=1.0,
                 omega_min=1e-4, omega_max=1e3, norm="truncated", feedforward=True):
        self.lam = _diag(lam, "lam (Lambda)")
        if np.any(self.lam <= 0):
            raise ParameterError(f"lam (Lambda) must be positive definite (all > 0), got {lam!r}")
        self.a_m = _diag(a_m, "a_m (A_m)")
        if np.any(self.a_m >= 0):
            raise ParameterError(f"a_m (A_m) must be Hurwitz (every diagonal entry < 0), got "
                                 f"{a_m!r}")
        self.q = _diag(q, "q (Q)")
        if np.any(self.q <= 0):
            raise ParameterError(f"q (Q) must be positive definite (all > 0), got {q!r}")
        self.k = _diag(k, "k (K)")
        if np.any(self.k < 0):
            raise ParameterError(f"k (K) must be >= 0, got {k!r}")
        self.gamma = positive(gamma, "gamma")
        self.p = self.q / (-2.0 * self.a_m)  # A_m^T P + P A_m = -Q, diagonal
        self.theta_set = ProjectionSet(positive(theta_max, "theta_max"), eps_theta)
        self.sigma_set = ProjectionSet(positive(sigma_max, "sigma_max"), eps_theta)
        self.adaptation_order = check_order(adaptation_order, "adaptation_order")
        self.y_db = positive(y_db, "y_db")
        self.omega_min = positive(omega_min, "omega_min")
        self.omega_max = positive(omega_max, "omega_max")
        self._adapt_approx = fractional_integrator(self.adaptation_order, self.y_db,
                                                   self.omega_min, self.omega_max)
        self.filter_cutoff = positive(filter_cutoff, "filter_cutoff")
        self.filter_order = check_order(filter_order, "filter_order")
        self._filter_approx = None
        self.filter_num = self.filter_den = None
        if (filter_num is None) != (filter_den is None):
            raise ParameterError("give both filter_num and filter_den, or neither")
        if filter_num is not None:
            num, den = check_rational(filter_num, filter_den, "filter C(s)")
            c0 = num[-1] / den[-1]
            if not math.isclose(c0, 1.0, rel_tol=1e-9):
                raise ParameterError(f"filter C(s) must have unit DC gain C(0) = 1 (L1 "
                                     f"condition, eq 3.29), got C(0) = {c0:g}")
            self.filter_num, self.filter_den = num, den
            self.filter_kind = "rational"
        elif self.filter_order < 1.0:
            from veloce_mj.fractional import charef_first_order

            try:
                self._filter_approx = charef_first_order(self.filter_order, self.filter_cutoff,
                                                         self.y_db, self.omega_max)
            except FractionalError as exc:
                raise ParameterError(f"fractional filter: {exc}") from None
            self.filter_kind = "fractional"
        else:
            self.filter_kind = "first_order"
        if norm not in _NORMS:
            raise ParameterError(f"norm must be one of {', '.join(_NORMS)}, got {norm!r}")
        self.norm = norm
        if not isinstance(feedforward, bool):
            raise ParameterError(f"feedforward must be true or false, got {feedforward!r}")
        self.use_ff = feedforward
        z4 = np.zeros(4)
        self._r, self._tau, self._tau_m, self._tau_ff = z4.copy(), z4.copy(), z4.copy(), z4.copy()
        self._tmp = z4.copy()
        self._norm_out = np.zeros(1)
        self.core = None

    def make_core(self, dt: float) -> L1Core:
        """The predictor/adaptation/filter core at control period dt (s)."""
        try:
            return L1Core(self.a_m, self.k, self.gamma, self.p, self.theta_set, self.sigma_set,
                          dt, adaptation_approx=self._adapt_approx, filter_kind=self.filter_kind,
                          filter_cutoff=self.filter_cutoff, filter_approx=self._filter_approx,
                          filter_num=self.filter_num, filter_den=self.filter_den,
                          norm=self.norm)
        except FractionalError as exc:
            raise ParameterError(f"l1_ff at control period {dt:g} s: {exc}") from None

    def reset(self, context: ControlContext) -> None:
        self.ctx = context
        self._q_d, self._qd_d, self._ff = desired_and_feedforward(context, self.use_ff)
        self.core = self.make_core(context.dt)
        self.core.reset(np.zeros(4))  # r_hat(0) = r(0) is set at the first tick

    def __call__(self, t, q, q_dot):
        k = self.ctx.tick(t)
        r, tmp = self._r, self._tmp
        np.subtract(q, self._q_d[k], out=tmp)
        tmp *= self.lam
        np.subtract(q_dot, self._qd_d[k], out=r)
        r += tmp
        tau_ad = self.core.step(r)
        np.multiply(self.a_m, r, out=self._tau_m)
        self._tau_ff[:] = self._ff[k]
        np.add(self._tau_m, tau_ad, out=self._tau)
        self._tau += self._tau_ff
        self._norm_out[0] = self.core.norm
        return self._tau

    def signals(self):
        c = self.core
        return {"tau_pd": self._tau_m, "tau_ff": self._tau_ff, "tau_adaptive": c.tau_ad,
                "theta_hat": c.theta_k, "sigma_hat": c.sigma_k, "eta_hat": c.eta,
                "r": self._r, "r_hat": c.r_hat_k, "r_tilde": c.r_tilde, "r_norm": self._norm_out}

    def kernel(self):
        """Compiled fast path (:mod:`veloce_mj.fastpath`): :func:`l1_ff_step` on a copy of
        the state set by :meth:`reset` (a compiled run does not update the attributes)."""
        from veloce_mj.fastpath import HAVE_NUMBA, Kernel, njit_cached

        if not HAVE_NUMBA:
            return None
        c = self.core

        def c64(z):  # complex array as (re, im) float pairs
            return np.ascontiguousarray(z, dtype=np.complex128).view(np.float64)

        sets = [[st.theta_max ** 2, st._scale, st._r2, st.radius]
                for st in (c.theta_set, c.sigma_set)]
        kind = _FILTER_KINDS.index(c.filter_kind)
        m_a = 0 if c._fo is None else c._fo.n_modes
        n_f, d_f, fa, fb = 0, 0.0, 0.0, 0.0
        state_f, params_f = [], []
        if c.filter_kind == "first_order":
            fa, fb = c._fa, c._fb
            state_f = [c._fx]
        elif c.filter_kind == "rational":
            rf = c._rf
            n_f = rf.x.shape[1]
            state_f = [rf.x.reshape(-1), np.zeros(4 * n_f)]
            params_f = [rf.phi_t.reshape(-1), rf.g0, rf.c]
        else:
            x, ad, bd, cf, d_f = c._ff.kernel_args()
            n_f = c._ff.n_modes
            state_f = [c64(x).reshape(-1)]
            params_f = [c64(ad), c64(bd), c64(cf)]
        params = [self.lam, self.a_m, c.K, c._a, c._b, c._g, c.P,
                  [c.gamma * c.dt, c.gamma, float(c.norm_kind == "truncated"), *sets[0],
                   *sets[1], kind, fa, fb, m_a, n_f, d_f, 0.0]]
        state = [c.r_hat, c._r_prev, c.theta, c.sigma, c.eta, c.tau_ad,
                 [float(c._started), c.norm], np.zeros(4 + 8 + 16)]
        assert sum(np.size(a) for a in params) == _LP_VAR
        assert sum(np.size(a) for a in state) == _LS_VAR
        if m_a:
            x, ad, bd, _, _ = c._fo.kernel_args()
            params += [c64(ad), c64(bd), c64(c._fo_c)]
            state += [c64(x).reshape(-1)]
        params = np.concatenate(params + params_f)
        state = np.concatenate(state + state_f)
        table = np.ascontiguousarray(np.hstack([self._q_d, self._qd_d, self._ff]))
        return Kernel(njit_cached(l1_ff_step), state, params, table, n_signals=37)


_FILTER_KINDS = ("first_order", "rational", "fractional")
# Layout of the compiled path (l1_ff_step), offsets into the float64 arrays.
# params: Lambda, A_m, K, the predictor's a, b, g (g includes K) and P, (4,) each; the scalars
# gamma dt, gamma, truncated (1.0: ||r_t|| is the running maximum), the two projection sets
# (theta, sigma) as (theta_max^2, 1/(eps theta_max^2), radius^2, radius) each, the filter kind
# (index in _FILTER_KINDS), the first-order filter's a and b, m_a (modes of the FO
# adaptation integrator, 0: integer order), n_f (order of the rational filter or modes of the
# FO filter), d_f (the FO filter's feed-through), padding; then (variable part) the FO
# adaptation coefficients ad, bd, c (m_a,) complex each, then the filter's: rational phi^T
# (n_f, n_f) row-major, g0 (n_f,), c (n_f,); FO ad, bd, c (n_f,) complex each. Complex arrays
# are (re, im) pairs (float64 views of complex128).
_LP_LAM, _LP_AM, _LP_K, _LP_A, _LP_B, _LP_G, _LP_P = 0, 4, 8, 12, 16, 20, 24
_LP_GDT, _LP_GAMMA, _LP_TRUNC, _LP_SETS = 28, 29, 30, 31  # sets: 31-34 theta, 35-38 sigma
_LP_KIND, _LP_FA, _LP_FB, _LP_MA, _LP_NF, _LP_DF, _LP_VAR = 39, 40, 41, 42, 43, 44, 46
# state: r_hat, r_prev, (theta_hat, sigma_hat) (2, 4), eta_hat, Gamma_ad, (4,) each; started,
# ||r_t||; scratch: y (4,), projected rates (2, 4), FO-adaptation output (8,) complex; then
# (variable part) the FO adaptation's modal state (8, m_a) complex; then the filter's: first
# order x (4,); rational x (4, n_f) and a product (4, n_f); FO modal state (4, n_f) complex.
_LS_RHAT, _LS_RPREV, _LS_EST, _LS_ETA, _LS_TAU, _LS_STARTED, _LS_NORM = 0, 4, 8, 16, 20, 24, 25
_LS_Y, _LS_U, _LS_ACC, _LS_VAR = 26, 30, 38, 54


def l1_ff_step(k, t, q, q_dot, tau, state, params, table, sig):
    """Kernel form of :meth:`L1FeedForward.__call__` and :meth:`L1Core.step`, operation for
    operation (layouts above).

    table: q_d, q_dot_d, Gamma_FF per tick (n_ticks, 12). sig (37,): tau_pd, tau_ff,
    tau_adaptive, theta_hat, sigma_hat, eta_hat, r, r_hat, r_tilde, r_norm (the order of
    :meth:`L1FeedForward.signals`). Where the numpy code calls ``np.dot`` (the projection's
    inner products, the FO adaptation's output, the rational filter) so does this one (numba
    calls BLAS through scipy), so that the same BLAS kernel rounds the same way; the FO
    filter step calls the compiled :func:`veloce_mj.fractional.kernels.step_loops`.
    """
    r = sig[24:28]
    for j in range(4):
        r[j] = (q_dot[j] - table[k, 4 + j]) + (q[j] - table[k, j]) * params[_LP_LAM + j]
    # ---- L1Core.step
    r_hat = state[_LS_RHAT:_LS_RHAT + 4]
    r_prev = state[_LS_RPREV:_LS_RPREV + 4]
    eta = state[_LS_ETA:_LS_ETA + 4]
    tau_ad = state[_LS_TAU:_LS_TAU + 4]
    if state[_LS_STARTED] != 0.0:  # predictor (6.8) from t_{k-1} to t_k, exact (FOH on r)
        for j in range(4):
            rh = r_hat[j] * params[_LP_A + j]
            rh += (r[j] - r_prev[j]) * params[_LP_G + j]
            rh += ((params[_LP_K + j] * r_prev[j] + tau_ad[j]) - eta[j]) * params[_LP_B + j]
            r_hat[j] = rh
    else:
        r_hat[:] = r  # r_hat(0) = r(0)
        state[_LS_STARTED] = 1.0
    r_prev[:] = r
    n_inst = abs(r[0])  # max |r_i| (NaN propagates, as np.max)
    for j in range(1, 4):
        a = abs(r[j])
        if a > n_inst or a != a:
            n_inst = a
    n = state[_LS_NORM]
    if params[_LP_TRUNC] == 0.0 or n_inst > n:
        n = n_inst
    state[_LS_NORM] = n
    sig[36] = n
    m_a = int(params[_LP_MA])
    if m_a:  # estimates at t_k = FO-integrator output from past inputs, clipped to Omega_1
        x_a = state[_LS_VAR:_LS_VAR + 16 * m_a].view(np.complex128).reshape((8, m_a))
        c_a = params[_LP_VAR + 4 * m_a:_LP_VAR + 6 * m_a].view(np.complex128)
        acc = state[_LS_ACC:_LS_ACC + 16].view(np.complex128)
        np.dot(x_a, c_a, acc)
        for c in range(8):
            state[_LS_EST + c] = acc[c].real
        for s in range(2):
            est = state[_LS_EST + 4 * s:_LS_EST + 4 * s + 4]
            tt = np.dot(est, est)
            if tt > params[_LP_SETS + 4 * s + 2]:
                f = params[_LP_SETS + 4 * s + 3] / math.sqrt(tt)
                for j in range(4):
                    est[j] *= f
    for j in range(4):
        theta, sigma = state[_LS_EST + j], state[_LS_EST + 4 + j]
        sig[32 + j] = r_hat[j] - r[j]  # r_tilde
        sig[12 + j] = theta
        sig[16 + j] = sigma
        sig[28 + j] = r_hat[j]
        eta[j] = theta * n + sigma
        sig[20 + j] = eta[j]
    # Gamma_ad(t_k) = C(s) eta_hat: output from the filter state, then advance
    kind = int(params[_LP_KIND])
    n_f = int(params[_LP_NF])
    pf = _LP_VAR + 6 * m_a
    sf = _LS_VAR + 16 * m_a
    if kind == 0:  # first order
        fa, fb = params[_LP_FA], params[_LP_FB]
        for j in range(4):
            fx = state[sf + j]
            tau_ad[j] = fx
            state[sf + j] = fx * fa + fb * eta[j]
    elif kind == 1:  # rational, controllable canonical form (RationalFilter.step)
        x_f = state[sf:sf + 4 * n_f].reshape((4, n_f))
        tmp = state[sf + 4 * n_f:sf + 8 * n_f].reshape((4, n_f))
        phi_t = params[pf:pf + n_f * n_f].reshape((n_f, n_f))
        g0 = params[pf + n_f * n_f:pf + n_f * n_f + n_f]
        np.dot(x_f, params[pf + n_f * n_f + n_f:pf + n_f * n_f + 2 * n_f], tau_ad)
        np.dot(x_f, phi_t, tmp)
        for ch in range(4):
            for i in range(n_f):
                x_f[ch, i] = eta[ch] * g0[i] + tmp[ch, i]
    else:  # fractional (FractionalFilter.step)
        x_f = state[sf:sf + 8 * n_f].view(np.complex128).reshape((4, n_f))
        ad = params[pf:pf + 2 * n_f].view(np.complex128)
        bd = params[pf + 2 * n_f:pf + 4 * n_f].view(np.complex128)
        cf = params[pf + 4 * n_f:pf + 6 * n_f].view(np.complex128)
        fractional_step(x_f, ad, bd, cf, params[_LP_DF], eta, tau_ad)
    # adaptation rates y = P r_tilde (sigma), P r_tilde ||r_t|| (theta), projected
    y = state[_LS_Y:_LS_Y + 4]
    for j in range(4):
        y[j] = params[_LP_P + j] * sig[32 + j]
    gain = params[_LP_GDT] if m_a == 0 else params[_LP_GAMMA]
    for s in range(2):  # s = 0: theta_hat, 1: sigma_hat
        est = state[_LS_EST + 4 * s:_LS_EST + 4 * s + 4]
        u = state[_LS_U + 4 * s:_LS_U + 4 * s + 4]
        g = gain * n if s == 0 else gain
        for j in range(4):
            u[j] = y[j] * g
        # Proj(est, u) (ProjectionSet.proj), in place
        tt = np.dot(est, est)
        ff = (tt - params[_LP_SETS + 4 * s]) * params[_LP_SETS + 4 * s + 1]
        if not ff < 0.0 and tt != 0.0:
            ty = np.dot(est, u)
            if not ty <= 0.0:
                f = ff * ty / tt
                for j in range(4):
                    u[j] -= f * est[j]
        if m_a == 0:  # exact ZOH of 1/s, then clip onto Omega_1 (ProjectionSet.project_step)
            for j in range(4):
                est[j] += u[j]
            tt = np.dot(est, est)
            if tt > params[_LP_SETS + 4 * s + 2]:
                f = params[_LP_SETS + 4 * s + 3] / math.sqrt(tt)
                for j in range(4):
                    est[j] *= f
    if m_a:  # advance the FO integrator with the projected rates (its output is read above)
        x_a = state[_LS_VAR:_LS_VAR + 16 * m_a].view(np.complex128).reshape((8, m_a))
        ad = params[_LP_VAR:_LP_VAR + 2 * m_a].view(np.complex128)
        bd = params[_LP_VAR + 2 * m_a:_LP_VAR + 4 * m_a].view(np.complex128)
        for ch in range(8):
            uc = state[_LS_U + ch]
            for i in range(m_a):
                x_a[ch, i] = ad[i] * x_a[ch, i] + bd[i] * uc
    # ---- control law (6.3)
    for j in range(4):
        tau_m = params[_LP_AM + j] * r[j]
        tau_ff = table[k, 8 + j]
        sig[j] = tau_m
        sig[4 + j] = tau_ff
        sig[8 + j] = tau_ad[j]
        tau[j] = tau_m + tau_ad[j] + tau_ff
