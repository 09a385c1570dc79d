r"""L1 adaptive controller with model-based feed-forward (thesis chapter 6, eqs 6.2-6.14).

Per joint (all matrices of Table 6.1 are diagonal, so the joints decouple except through the
norm ``||r_t||``)::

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
projection operator of appendix 4 (:mod:`veloce_mj_controllers.projection`) with bounds
theta_max and sigma_max on the Euclidean norms of the 4-vectors theta_hat and sigma_hat.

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
  1/K = 0.33 ms that lag is 3 times the predictor's time constant at h = 1 ms, which makes
  the sampled adaptation faster than the continuous law (and the FO variants limit-cycle at
  1 ms); with the first-order hold the sampled loop follows the continuous one already at
  1 ms on a linear plant (``tests/test_controllers.py`` holds the predictor error to its
  continuous-time bound);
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
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from veloce_mj.control.controller import ControlContext, Controller, register
from veloce_mj.control.layout import Arrays, Field, Layout, scalar, vector
from veloce_mj.control.tunable import Tunable
from veloce_mj.errors import FractionalError, ParameterError
from veloce_mj.fractional.modal import step_loops
from veloce_mj.jit import blas_dot, kernel
from veloce_mj_controllers.discrete import check_rational, first_order_zoh, rational_zoh, zoh_foh
from veloce_mj_controllers.mrac_pd import check_order, fractional_integrator, fractional_mode_values
from veloce_mj_controllers.pd_ff import DESIRED_AND_FEEDFORWARD, desired_and_feedforward
from veloce_mj_controllers.projection import ProjectionSet, clip_to_set, project_rate
from veloce_mj_controllers.validation import numbers_only, positive

if TYPE_CHECKING:  # imported on use: the fractional package loads only when a law needs it
    from veloce_mj.fractional.charef import CharefFirstOrder

_NORMS = ("truncated", "instantaneous")

#: Whether the law may take its fractional-order adaptation, rational C(s) and
#: fractional-order C(s) branches: bound per instance by :meth:`L1FeedForward.law_constants`
#: (numba then compiles only the branches the instance's arrays take); True here, the
#: branches then decided by the arrays at run time.
L1_FRACTIONAL_ADAPTATION = True
L1_RATIONAL_FILTER = True
L1_FRACTIONAL_FILTER = True


def _diag(value: object, name: str) -> NDArray[np.float64]:
    """A diagonal matrix parameter as its (4,) diagonal (scalar, 4 values or 4x4 diagonal)."""
    if not numbers_only(value):
        raise ParameterError(
            f"{name} must be a number, 4 numbers or a 4x4 diagonal matrix, got {value!r}"
        )
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a number, 4 numbers or a 4x4 diagonal matrix, got {value!r}"
        ) from None
    if a.shape == (4, 4):
        if np.any(a - np.diag(np.diag(a))):
            raise ParameterError(
                f"{name} must be diagonal (the controller treats the joints "
                f"separately), got {value!r}"
            )
        a = np.diag(a)
    try:
        d = np.broadcast_to(a, (4,)).astype(float)
    except ValueError:
        raise ParameterError(
            f"{name} must be a number, 4 numbers or a 4x4 diagonal matrix, got {value!r}"
        ) from None
    if not np.all(np.isfinite(d)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    return d


@register("l1_ff")
class L1FeedForward(Controller):
    """L1-FF controller (thesis chapter 6, Table 6.1; module docstring for the equations).

    Parameters
    ----------
    lam : array_like, optional
        Lambda, position weight of r, 1/s (Table 6.1: 40).
    a_m : array_like, optional
        A_m, Hurwitz diagonal (Table 6.1: -8).
    gamma : float, optional
        Adaptation gain (Table 6.1: 1e6).
    q : array_like, optional
        Q of the Lyapunov equation, positive diagonal (Table 6.1: 1).
    k : array_like, optional
        K, loop-shaping gain of the predictor, >= 0 (Table 6.1: 3000).
    theta_max, sigma_max : float, optional
        Projection bounds on |theta_hat|, |sigma_hat| (Table 6.1: 30).
    eps_theta : float, optional
        Projection tolerance of appendix 4, in (0, 1) (thesis silent: 0.1).
    adaptation_order : float, optional
        Order alpha of the adaptation integrator, (0, 1] (1: integer; thesis
        FO case: 0.75).
    filter_cutoff : float, optional
        omega_c of C(s), rad/s (Table 6.1: 50; FO filter case: 37).
    filter_order : float, optional
        Beta of C(s) = 1/(1 + s/omega_c)^beta, (0, 1] (1: 50/(s + 50); FO: 0.55).
    filter_num, filter_den : array_like or None, optional
        A general strictly proper C(s) (coefficients, highest power
        first) instead of cutoff/order; must have C(0) = 1.
    y_db, omega_min, omega_max : float, optional
        Charef approximations (dB, rad/s, rad/s).
    norm : str, optional
        "truncated" (||r_t||_L_inf of eq 6.7, default) or "instantaneous".
    feedforward : bool, optional
        Include Gamma_FF.
    """

    TUNABLE = {
        "lam": Tunable(5.0, 200.0, "log"),
        "gamma": Tunable(1e3, 1e8, "log"),
        "k": Tunable(100.0, 1e5, "log"),
    }
    #: The thesis' three variants (chapter 6): IO, FO adaptation (eqs 6.12-6.13), FO
    #: filter (eq 6.14), as its scenarios set them.
    VARIANTS = {
        "l1_ff_io": {"adaptation_order": 1.0, "filter_order": 1.0, "filter_cutoff": 50.0},
        "l1_ff_fo_adaptation": {
            "adaptation_order": 0.75,
            "filter_order": 1.0,
            "filter_cutoff": 50.0,
        },
        "l1_ff_fo_filter": {"adaptation_order": 1.0, "filter_order": 0.55, "filter_cutoff": 37.0},
    }
    needs_feedforward = True

    def __init__(
        self,
        lam: npt.ArrayLike = 40.0,
        a_m: npt.ArrayLike = -8.0,
        gamma: float = 1e6,
        q: npt.ArrayLike = 1.0,
        k: npt.ArrayLike = 3000.0,
        theta_max: float = 30.0,
        sigma_max: float = 30.0,
        eps_theta: float = 0.1,
        adaptation_order: float = 1.0,
        filter_cutoff: float = 50.0,
        filter_order: float = 1.0,
        filter_num: npt.ArrayLike | None = None,
        filter_den: npt.ArrayLike | None = None,
        y_db: float = 1.0,
        omega_min: float = 1e-4,
        omega_max: float = 1e3,
        norm: str = "truncated",
        feedforward: bool = True,
    ) -> None:
        self.lam = _diag(lam, "lam (Lambda)")
        if np.any(self.lam <= 0):
            raise ParameterError(f"lam (Lambda) must be positive definite (all > 0), got {lam!r}")
        self.a_m = _diag(a_m, "a_m (A_m)")
        if np.any(self.a_m >= 0):
            raise ParameterError(
                f"a_m (A_m) must be Hurwitz (every diagonal entry < 0), got {a_m!r}"
            )
        self.q = _diag(q, "q (Q)")
        if np.any(self.q <= 0):
            raise ParameterError(f"q (Q) must be positive definite (all > 0), got {q!r}")
        self.k = _diag(k, "k (K)")
        if np.any(self.k < 0):
            raise ParameterError(f"k (K) must be >= 0, got {k!r}")
        self.gamma = positive(gamma, "gamma")
        # A_m^T P + P A_m = -Q, diagonal (not ``self.p``: reset() puts the params there)
        self.p_diag = self.q / (-2.0 * self.a_m)
        self.theta_set = ProjectionSet(positive(theta_max, "theta_max"), eps_theta)
        self.sigma_set = ProjectionSet(positive(sigma_max, "sigma_max"), eps_theta)
        self.adaptation_order = check_order(adaptation_order, "adaptation_order")
        self.y_db = positive(y_db, "y_db")
        self.omega_min = positive(omega_min, "omega_min")
        self.omega_max = positive(omega_max, "omega_max")
        self._adapt_approx = fractional_integrator(
            self.adaptation_order, self.y_db, self.omega_min, self.omega_max
        )
        self.filter_cutoff = positive(filter_cutoff, "filter_cutoff")
        self.filter_order = check_order(filter_order, "filter_order")
        self._filter_approx: CharefFirstOrder | None = None
        self.filter_num: NDArray[np.float64] | None = None
        self.filter_den: NDArray[np.float64] | None = None
        if (filter_num is None) != (filter_den is None):
            raise ParameterError("give both filter_num and filter_den, or neither")
        if filter_num is not None and filter_den is not None:  # both or neither (above)
            num, den = check_rational(filter_num, filter_den, "filter C(s)")
            c0 = num[-1] / den[-1]
            if not math.isclose(c0, 1.0, rel_tol=1e-9):
                raise ParameterError(
                    f"filter C(s) must have unit DC gain C(0) = 1 (L1 "
                    f"condition, eq 3.29), got C(0) = {c0:g}"
                )
            self.filter_num, self.filter_den = num, den
            self.filter_kind = "rational"
        elif self.filter_order < 1.0:
            from veloce_mj.fractional import charef_first_order

            try:
                self._filter_approx = charef_first_order(
                    self.filter_order, self.filter_cutoff, self.y_db, self.omega_max
                )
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

    # ------------------------------------------------------------------ layout
    layout = Layout(
        params=(
            vector("lam", "1/s", doc="Lambda (eq 6.2)"),
            vector("a_m", "N m s/rad", doc="A_m"),
            vector("k_gain", "1/s", doc="K, predictor loop-shaping gain"),
            vector("pred_a", "1", doc="predictor: exp((A_m - K) h)"),
            vector("pred_b", "s", doc="predictor: ZOH input column of the held inputs"),
            vector("pred_g", "1", doc="predictor: FOH column of the measured r, times K"),
            vector("p_diag", "s", doc="P of A_m^T P + P A_m = -Q (diagonal)"),
            scalar("gamma", "1", "adaptation gain"),
            scalar("gamma_dt", "s", "gamma x control period (integer-order step)"),
            scalar("truncated", "1", "1: ||r_t|| is the running maximum (eq 6.7)"),
            vector("theta_set", "", 4, "Omega_1 of theta_hat (ProjectionSet.constants)"),
            vector("sigma_set", "", 4, "Omega_1 of sigma_hat (ProjectionSet.constants)"),
            scalar("lp_a", "1", "first-order C(s): exp(-omega_c h)"),
            scalar("lp_b", "1", "first-order C(s): ZOH input gain"),
            Field("rf_phi_t", ("rf_order", "rf_order"), doc="rational C(s): Phi^T"),
            vector("rf_g0", "s", "rf_order", "rational C(s): ZOH input column"),
            vector("rf_c", "", "rf_order", "rational C(s): output row"),
            vector("ff_ad", "1", "ff_modes", "FO C(s) modal ZOH: exp(p_i h)", "complex"),
            vector("ff_bd", "s", "ff_modes", "FO C(s) modal ZOH input", "complex"),
            vector("ff_c", "", "ff_modes", "FO C(s) output weights", "complex"),
            scalar("ff_d", "1", "FO C(s) feed-through"),
            vector("fa_ad", "1", "fa_modes", "FO adaptation modal ZOH: exp(p_i h)", "complex"),
            vector("fa_bd", "s", "fa_modes", "FO adaptation modal ZOH input", "complex"),
            vector("fa_c", "", "fa_modes", "FO adaptation output weights", "complex"),
        ),
        state=(
            vector("predictor", "rad/s", doc="predictor state r_hat"),
            vector("r_prev", "rad/s", doc="r at the previous tick"),
            Field("estimates", (2, 4), doc="[theta_hat; sigma_hat]"),
            vector("fa_out", "", 8, "scratch: FO adaptation output", "complex"),
            vector("eta", "N m", doc="eta_hat = theta_hat ||r_t|| + sigma_hat"),
            vector("tau_ad", "N m", doc="Gamma_ad held over the sample"),
            scalar("started", "1", "0 before the first tick"),
            scalar("norm", "rad/s", "||r_t||"),
            vector("y", "", doc="scratch: P r_tilde"),
            vector("rates", "", 8, "scratch: projected adaptation rates [theta x4, sigma x4]"),
            vector("fa_y", "", 8, "scratch: FO adaptation output after the rates"),
            vector("lp_x", "N m", doc="first-order C(s) state"),
            Field("rf_x", (4, "rf_order"), doc="rational C(s) state"),
            Field("rf_tmp", (4, "rf_order"), doc="scratch: rf_x Phi^T"),
            Field("ff_x", (4, "ff_modes"), dtype="complex", doc="FO C(s) modal state"),
            Field("fa_x", (8, "fa_modes"), dtype="complex", doc="FO adaptation modal state"),
        ),
        table=DESIRED_AND_FEEDFORWARD,
        signals=(
            vector("tau_pd", "N m", doc="Gamma_m = A_m r"),
            vector("tau_ff", "N m"),
            vector("tau_adaptive", "N m", doc="Gamma_ad"),
            vector("theta_hat", ""),
            vector("sigma_hat", ""),
            vector("eta_hat", "N m"),
            vector("r", "rad/s"),
            vector("r_hat", "rad/s"),
            vector("r_tilde", "rad/s"),
            vector("r_norm", "rad/s", 1),
        ),
    )

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        """Exact discretizations at the control period (module docstring)."""
        return {**self.core_values(context.dt), **desired_and_feedforward(context, self.use_ff)}

    def core_values(self, dt: float) -> dict[str, npt.ArrayLike]:
        """Layout values of the predictor, adaptation and filter at one control period.

        Parameters
        ----------
        dt : float
            Control period, s.

        Returns
        -------
        dict
            Field name -> value and size name -> int (:meth:`setup` adds the table).

        Raises
        ------
        ParameterError
            A fractional element whose band does not fit the period, or a fractional adaptation
            integrator that is not strictly proper.
        """
        ao = self.a_m - self.k
        pred = [zoh_foh(np.array([[a]]), np.array([1.0]), dt) for a in ao]
        v: dict[str, npt.ArrayLike] = {
            "lam": self.lam,
            "a_m": self.a_m,
            "k_gain": self.k,
            "p_diag": self.p_diag,
            "pred_a": [phi[0, 0] for phi, _, _ in pred],
            "pred_b": [g0[0, 0] for _, g0, _ in pred],
            "pred_g": np.array([g1[0, 0] / dt for _, _, g1 in pred]) * self.k,
            "gamma": self.gamma,
            "gamma_dt": self.gamma * dt,
            "truncated": float(self.norm == "truncated"),
            "theta_set": self.theta_set.constants(),
            "sigma_set": self.sigma_set.constants(),
            "rf_order": 0,
            "ff_modes": 0,
            "fa_modes": 0,
        }
        if self._adapt_approx is not None:
            fo = fractional_mode_values(self._adapt_approx, dt, "fa", 8)
            if fo["fa_d"] != 0.0:
                raise ParameterError("fractional adaptation integrator must be strictly proper")
            v.update({k: fo[k] for k in ("fa_ad", "fa_bd", "fa_c", "fa_x")}, fa_modes=fo["modes"])
        if self.filter_kind == "first_order":
            v["lp_a"], lp_b = first_order_zoh(-self.filter_cutoff, dt)
            v["lp_b"] = lp_b * self.filter_cutoff
        elif self.filter_kind == "rational":
            assert self.filter_num is not None and self.filter_den is not None  # set with the kind
            phi_t, g0, c = rational_zoh(self.filter_num, self.filter_den, dt)
            v.update(rf_phi_t=phi_t, rf_g0=g0, rf_c=c, rf_order=g0.shape[0])
        else:
            assert self._filter_approx is not None  # set with filter_kind "fractional"
            fo = fractional_mode_values(self._filter_approx, dt, "ff", 4)
            v.update(
                {k: fo[k] for k in ("ff_ad", "ff_bd", "ff_c", "ff_d", "ff_x")}, ff_modes=fo["modes"]
            )
        return v

    def law_constants(self) -> dict[str, bool | int | float]:
        """Which of the optional branches this instance's arrays take
        (:meth:`veloce_mj.control.controller.Controller.law_constants`)."""
        p = self.p
        return {
            "L1_FRACTIONAL_ADAPTATION": bool(p.fa_ad.shape[0] > 0),
            "L1_RATIONAL_FILTER": bool(p.rf_g0.shape[0] > 0),
            "L1_FRACTIONAL_FILTER": bool(p.ff_ad.shape[0] > 0),
        }

    def law_kernels(self) -> list[tuple[Callable[..., Any], tuple[Any, ...]]]:
        """The core step, with the arguments the law calls it with
        (:meth:`veloce_mj.control.controller.Controller.law_kernels`)."""
        return [(l1_core_step, (self.sig.r, self.p, self.s, self.sig))]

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
        """Eqs 6.2-6.14 for tick k (module docstring)."""
        r = sig.r
        for j in range(4):
            r[j] = (q_dot[j] - tab.q_dot_d[k, j]) + (q[j] - tab.q_d[k, j]) * p.lam[j]
        l1_core_step(r, p, s, sig)
        for j in range(4):  # control law (6.3)
            tau_m = p.a_m[j] * r[j]
            sig.tau_pd[j] = tau_m
            sig.tau_ff[j] = tab.ff[k, j]
            tau[j] = tau_m + sig.tau_adaptive[j] + tab.ff[k, j]

    def core_step(self, r: npt.ArrayLike) -> NDArray[np.float64]:
        """One tick of :func:`l1_core_step`, interpreted (tests: the core on a linear plant).

        Parameters
        ----------
        r : array_like
            The measured filtered error (4,), rad/s.

        Returns
        -------
        ndarray
            Gamma_ad(t_k) (4,), N m, a live view.
        """
        self.sig.r[:] = r
        l1_core_step(self.sig.r, self.p, self.s, self.sig)
        return self.sig.tau_adaptive


@kernel(inline=False)  # compiled on its own: merged into the loop, it cost more to compile
def l1_core_step(r: NDArray[np.float64], p: Arrays, s: Arrays, sig: Arrays) -> None:
    """Predictor (6.8), adaptation with projection (6.11-6.13) and C(s) (6.10, 6.14) for one tick.

    Writes Gamma_ad(t_k) to ``sig.tau_adaptive`` and the core's signals, and advances the
    states to t_{k+1}.

    Parameters
    ----------
    r : ndarray
        The measured filtered error (4,), rad/s.
    p, s, sig : Arrays
        The law's params, state and signals (the layout of :class:`L1FeedForward`).
    """
    r_hat, eta, tau_ad = s.predictor, s.eta, s.tau_ad
    if s.started[0] != 0.0:  # predictor from t_{k-1} to t_k, exact (FOH on r, ZOH inputs)
        for j in range(4):
            rh = r_hat[j] * p.pred_a[j]
            rh += (r[j] - s.r_prev[j]) * p.pred_g[j]
            rh += ((p.k_gain[j] * s.r_prev[j] + tau_ad[j]) - eta[j]) * p.pred_b[j]
            r_hat[j] = rh
    else:
        for j in range(4):
            r_hat[j] = r[j]  # r_hat(0) = r(0)
        s.started[0] = 1.0
    n_inst = 0.0  # max_i |r_i|, NaN propagating (as np.max)
    for j in range(4):
        s.r_prev[j] = r[j]
        a = abs(r[j])
        if a > n_inst or a != a:
            n_inst = a
    if p.truncated[0] == 0.0 or n_inst > s.norm[0]:
        s.norm[0] = n_inst
    n = s.norm[0]
    sig.r_norm[0] = n
    est = s.estimates
    adapt_modes = p.fa_ad.shape[0] if L1_FRACTIONAL_ADAPTATION else 0
    if adapt_modes:  # estimates at t_k = FO-integrator output from past inputs, in Omega_1
        blas_dot(s.fa_x, p.fa_c, s.fa_out)  # BLAS, as the landed reference (bit for bit)
        for c in range(8):
            est[c // 4, c % 4] = s.fa_out[c].real
        clip_to_set(est[0], p.theta_set)
        clip_to_set(est[1], p.sigma_set)
    for j in range(4):
        sig.r_tilde[j] = r_hat[j] - r[j]
        sig.theta_hat[j] = est[0, j]
        sig.sigma_hat[j] = est[1, j]
        sig.r_hat[j] = r_hat[j]
        eta[j] = est[0, j] * n + est[1, j]
        sig.eta_hat[j] = eta[j]
    low_pass_step(eta, tau_ad, p, s)
    for j in range(4):
        sig.tau_adaptive[j] = tau_ad[j]
    # adaptation rates: P r_tilde ||r_t|| (theta_hat), P r_tilde (sigma_hat), projected
    for j in range(4):
        s.y[j] = p.p_diag[j] * sig.r_tilde[j]
    gain = p.gamma_dt[0] if adapt_modes == 0 else p.gamma[0]
    for e in range(2):
        u = s.rates[4 * e : 4 * e + 4]
        g = gain * n if e == 0 else gain
        for j in range(4):
            u[j] = s.y[j] * g
        constants = p.theta_set if e == 0 else p.sigma_set
        project_rate(est[e], u, constants)
        if adapt_modes == 0:  # exact ZOH of 1/s, then back onto Omega_1 (a sampled step)
            for j in range(4):
                est[e, j] += u[j]
            clip_to_set(est[e], constants)
    if adapt_modes:  # advance the FO integrator with the projected rates (strictly proper)
        step_loops(s.fa_x, p.fa_ad, p.fa_bd, p.fa_c, 0.0, s.rates, s.fa_y)


@kernel
def low_pass_step(eta: NDArray[np.float64], out: NDArray[np.float64], p: Arrays, s: Arrays) -> None:
    """Gamma_ad(t_k) = C(s) eta_hat, then the filter's state advanced with eta_hat held.

    First-order, rational or fractional-order C(s), whichever the params hold.

    Parameters
    ----------
    eta : ndarray
        eta_hat (4,), N m.
    out : ndarray
        Gamma_ad (4,), N m, written from the state.
    p, s : Arrays
        The law's params and state.
    """
    n = p.rf_g0.shape[0]
    # rational, controllable canonical form: y = x c, x <- x Phi^T + eta g0
    if L1_RATIONAL_FILTER and n > 0:
        blas_dot(s.rf_x, p.rf_c, out)  # BLAS (the landed reference, bit for bit)
        blas_dot(s.rf_x, p.rf_phi_t, s.rf_tmp)
        for ch in range(4):
            for i in range(n):
                s.rf_x[ch, i] = eta[ch] * p.rf_g0[i] + s.rf_tmp[ch, i]
    elif L1_FRACTIONAL_FILTER and p.ff_ad.shape[0] > 0:  # fractional (Charef), modal ZOH
        step_loops(s.ff_x, p.ff_ad, p.ff_bd, p.ff_c, p.ff_d[0], eta, out)
    else:  # first order omega_c/(s + omega_c), exact ZOH
        for j in range(4):
            out[j] = s.lp_x[j]
            s.lp_x[j] = s.lp_x[j] * p.lp_a[0] + p.lp_b[0] * eta[j]
