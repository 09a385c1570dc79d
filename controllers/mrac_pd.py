r"""MRAC with a PD component (thesis chapter 5, eqs 5.1-5.7; normalized MIT rule, eqs 3.20-3.23).

Per joint i (the four joints are treated as independent second-order systems, section 5.3)::

    reference model (5.2)   q_m'' = -a1m q_m' - a2m q_m + b_m q_c,   q_c = q_d
                            a1m = 2 delta omega_0,  a2m = b_m = omega_0^2   (unit DC gain, G_m(s))
    control law (5.1, 5.5)  Gamma = Gamma_AD + Gamma_PD
                            Gamma_AD = k_c q_c - theta_1 q_dot - theta_2 q            (5.3)
                            Gamma_PD = -K_p e - K_d e_dot,   e = q - q_m               (5.4)
    sensitivities (3.22-23) phi_1 = G_s(s) q_dot,  phi_2 = G_s(s) q,  G_s = 1/(s^2 + a1m s + a2m)
    adaptation (3.20-21)    theta_j' = gamma_j phi_j e / (eps_j + phi_j^2)       (integer order)
    FO adaptation (5.6-7)   theta_j  = D^-beta ( gamma_j phi_j e / (eps_j + phi_j^2) )

Corrections and readings (thesis silent or inconsistent; ``docs/errata.md``):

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
  epsilon sets the adaptation speed, and a too small eps makes it too fast (the run
  diverges). The default was chosen with ``benchmarks/sweep_mrac_epsilon.py``, which finds
  the window of stable eps in every thesis case at 1 and 0.1 ms: 1e-4 is half a decade
  inside it.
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
from veloce_mj.jit import kernel
from veloce_mj_controllers.discrete import zoh_foh
from veloce_mj_controllers.validation import gain_vector, numbers_only, positive, real_vector

if TYPE_CHECKING:  # imported on use: the fractional package loads only when a law needs it
    from veloce_mj.fractional.approximation import ZPKApproximation
    from veloce_mj.fractional.charef import CharefIntegrator

#: Whether the law may take its fractional-order adaptation branch: bound per instance by
#: :meth:`MracPD.law_constants` (False for an integer-order law: numba then compiles no
#: fractional branch); True here, the branch then decided by the arrays at run time.
MRAC_FRACTIONAL_ADAPTATION = True

#: Chosen from the epsilon sweep (benchmarks/sweep_mrac_epsilon.py).
DEFAULT_EPSILON = 1e-4
#: Reference-model damping (errata: 1/sqrt(2) gives the stated 7.6 ms rise, 4.32 % overshoot).
DEFAULT_DELTA = 1.0 / math.sqrt(2.0)


def fractional_integrator(
    beta: float, y_db: float, omega_min: float, omega_max: float
) -> CharefIntegrator | None:
    """Charef's 1/s^beta for a fractional adaptation law.

    Parameters
    ----------
    beta : float
        The order; 1 is integer order.
    y_db, omega_min, omega_max : float
        The approximation (:func:`~veloce_mj.fractional.charef_integrator`).

    Returns
    -------
    CharefIntegrator or None
        The approximation, or None for beta = 1.

    Raises
    ------
    ParameterError
        A design the approximation refuses.
    """
    from veloce_mj.fractional import charef_integrator

    if beta == 1.0:
        return None
    try:
        return charef_integrator(beta, y_db, omega_min, omega_max)
    except FractionalError as exc:
        raise ParameterError(f"fractional adaptation: {exc}") from None


def fractional_mode_values(
    approximation: ZPKApproximation, h: float, prefix: str, channels: int
) -> dict[str, NDArray[Any] | float | int]:
    """Layout values of an approximation's exact modal ZOH at one control period.

    Parameters
    ----------
    approximation : ZPKApproximation
        E.g. a Charef approximation.
    h : float
        Control period, s.
    prefix : str
        Prefix of the layout's field names.
    channels : int
        Signals filtered in parallel.

    Returns
    -------
    dict
        The fields ``{prefix}_ad``, ``_bd``, ``_c`` (modes,), ``_d``, ``_x`` (channels, modes)
        and the size ``modes``.

    Raises
    ------
    ParameterError
        The band does not fit the period.
    """
    from veloce_mj.fractional.discretize import zoh_modal

    try:
        dz = zoh_modal(approximation, h)
    except FractionalError as exc:
        raise ParameterError(f"fractional element at control period {h:g} s: {exc}") from None
    return {
        f"{prefix}_ad": dz.ad,
        f"{prefix}_bd": dz.bd,
        f"{prefix}_c": dz.c,
        f"{prefix}_d": dz.d,
        f"{prefix}_x": np.zeros((channels, dz.n_modes), complex),
        "modes": dz.n_modes,
    }


def check_order(beta: object, name: str = "order") -> float:
    """An order of a fractional element.

    Parameters
    ----------
    beta : object
        The value given.
    name : str, optional
        The parameter's name, for the message.

    Returns
    -------
    float
        ``beta`` in (0, 1] (1: integer order).

    Raises
    ------
    ParameterError
        Not a number in (0, 1].
    """
    b: float = positive(beta, name)
    if b > 1.0:
        raise ParameterError(f"{name} must be in (0, 1] (1 = integer order), got {beta!r}")
    return b


@register("mrac_pd")
class MracPD(Controller):
    """MRAC-PD controller (thesis chapter 5, Table 5.2; module docstring for the equations).

    Parameters
    ----------
    kp : array_like, optional
        PD proportional gain on e = q - q_m, N m/rad (Table 5.2: 490).
    kd : array_like, optional
        PD derivative gain, N m s/rad (Table 5.2: 16).
    gamma1 : array_like, optional
        Adaptation gain of theta_1 (velocity), N m s/rad (Table 5.2: 12e3).
    gamma2 : array_like, optional
        Adaptation gain of theta_2 (position), N m s/rad (Table 5.2: 8e3).
    omega0 : float, optional
        reference-model natural frequency, rad/s (Table 5.2: 282.84).
    delta : float, optional
        reference-model damping (errata: 1/sqrt(2); Table 5.2 prints 0.70).
    epsilon : array_like, optional
        Normalization constant of eqs 3.20-3.21 (scalar for both laws, or a pair
        [eps_1 rad^2 s^2, eps_2 rad^2 s^4]); not given by the thesis.
    command_gain : array_like, optional
        k_c, gain of q_c in Gamma_AD, N m/rad (1 = the law as printed).
    order : float, optional
        Order beta of the adaptation law's integrator, 0 < beta <= 1 (1: integer
        order, eqs 3.20-3.21; thesis FO case: 0.8, eqs 5.6-5.7).
    y_db, omega_min, omega_max : float, optional
        Charef approximation of 1/s^beta (dB, rad/s, rad/s).
    theta1_0, theta2_0 : array_like, optional
        Initial estimates, N m s/rad and N m/rad.
    """

    TUNABLE = {
        "kp": Tunable(50.0, 5000.0, "log"),
        "kd": Tunable(1.0, 100.0, "log"),
        "gamma1": Tunable(1e2, 1e7, "log"),
        "gamma2": Tunable(1e2, 1e7, "log"),
        # the reference model sets how closely q_d is tracked at all: a design choice, kept
        # below pi / T = 3142 rad/s of a 1 ms control period
        "omega0": Tunable(50.0, 3000.0, "log"),
    }
    #: The thesis' two variants (chapter 5): IO and FO adaptation (beta = 0.8).
    VARIANTS = {"mrac_pd_io": {"order": 1.0}, "mrac_pd_fo": {"order": 0.8}}
    needs_feedforward = False

    def __init__(
        self,
        kp: npt.ArrayLike = 490.0,
        kd: npt.ArrayLike = 16.0,
        gamma1: npt.ArrayLike = 12e3,
        gamma2: npt.ArrayLike = 8e3,
        omega0: float = 282.84,
        delta: float = DEFAULT_DELTA,
        epsilon: npt.ArrayLike = DEFAULT_EPSILON,
        command_gain: npt.ArrayLike = 1.0,
        order: float = 1.0,
        y_db: float = 1.0,
        omega_min: float = 1e-4,
        omega_max: float = 1e3,
        theta1_0: npt.ArrayLike = 0.0,
        theta2_0: npt.ArrayLike = 0.0,
    ) -> None:
        self.kp = gain_vector(kp, "kp")
        self.kd = gain_vector(kd, "kd")
        self.gamma1 = gain_vector(gamma1, "gamma1")
        self.gamma2 = gain_vector(gamma2, "gamma2")
        self.omega0 = positive(omega0, "omega0 (reference model natural frequency)")
        if not numbers_only(delta) or isinstance(delta, list | tuple):
            raise ParameterError(f"delta must be a number, got {delta!r}")
        self.delta = float(delta)
        if not (math.isfinite(self.delta) and self.delta > 0):
            raise ParameterError(
                f"delta must be > 0 for a Hurwitz reference model "
                f"s^2 + 2 delta omega0 s + omega0^2, got {delta!r}"
            )
        eps = real_vector(epsilon, "epsilon (a number or a pair)", 2)
        if np.any(eps <= 0):
            raise ParameterError(f"epsilon must be > 0 (a number or a pair), got {epsilon!r}")
        self.epsilon = eps.copy()
        self.command_gain = gain_vector(command_gain, "command_gain")
        self.order = check_order(order)
        self.y_db = positive(y_db, "y_db")
        self.omega_min = positive(omega_min, "omega_min")
        self.omega_max = positive(omega_max, "omega_max")
        self._approx = fractional_integrator(self.order, self.y_db, self.omega_min, self.omega_max)
        self.theta0 = np.concatenate(
            [real_vector(theta1_0, "theta1_0"), real_vector(theta2_0, "theta2_0")]
        )

    # ------------------------------------------------------------------ layout
    layout = Layout(
        params=(
            vector("kp", "N m/rad"),
            vector("kd", "N m s/rad"),
            vector("command_gain", "N m/rad", doc="k_c of Gamma_AD (eq 5.5 reading)"),
            vector("gamma", "N m s/rad", 8, "adaptation gains [gamma_1 x4, gamma_2 x4]"),
            vector("epsilon", "rad^2 s^2 | rad^2 s^4", 8, "normalization [eps_1 x4, eps_2 x4]"),
            vector("theta0", "N m s/rad | N m/rad", 8, "initial [theta_1 x4, theta_2 x4]"),
            Field("transition_t", (2, 2), "1, s, 1/s", doc="P^T, P = exp(A h) of G_m and G_s"),
            vector("g0", "s^2 | s", 2, "reference model ZOH input column x b_m"),
            vector("g1", "s^2 | s", 2, "reference model FOH input column x b_m / h"),
            vector("s0", "s^2 | s", 2, "sensitivity filter ZOH input column"),
            scalar("dt", "s", "control period"),
            vector("fo_ad", "1", "modes", "FO integrator modal ZOH: exp(p_i h)", "complex"),
            vector(
                "fo_bd", "s", "modes", "FO integrator modal ZOH: (exp(p_i h) - 1)/p_i", "complex"
            ),
            vector("fo_c", "1/s^(beta-1)", "modes", "FO integrator output weights", "complex"),
            scalar("fo_d", "", "FO integrator feed-through"),
        ),
        state=(
            Field(
                "z",
                (12, 2),
                "rad, rad/s | rad s^2, rad s",
                doc="rows 0-3 (q_m, q_m_dot); "
                "rows 4-11 (phi, phi_dot) of the sensitivity filters on [q_dot x4, q x4]",
            ),
            vector("theta", "N m s/rad | N m/rad", 8, "[theta_1 x4, theta_2 x4]"),
            vector("rate", "N m s/rad / s", 8, "normalized MIT rates (eqs 3.20-3.21)"),
            vector("fo_y", "N m s/rad | N m/rad", 8, "FO integrator output"),
            Field("z_next", (12, 2), doc="scratch: z P^T"),
            Field("fo_x", (8, "modes"), dtype="complex", doc="FO integrator modal state"),
        ),
        table=(vector("q_c", "rad", doc="command q_c = q_d"),),
        signals=(
            vector("tau_pd", "N m", doc="Gamma_PD (eq 5.4)"),
            vector("tau_ff", "N m", doc="zero (no feed-forward)"),
            vector("tau_adaptive", "N m", doc="Gamma_AD (eq 5.5)"),
            vector("theta1", "N m s/rad"),
            vector("theta2", "N m/rad"),
            vector("phi1", "rad s"),
            vector("phi2", "rad s^2"),
            vector("q_m", "rad", doc="reference-model output"),
            vector("q_m_dot", "rad/s"),
            vector("e_m", "rad", doc="e = q - q_m"),
        ),
    )

    def setup(self, context: ControlContext) -> dict[str, npt.ArrayLike]:
        """Exact discretizations at the control period and the initial states."""
        h = context.dt
        traj = context.trajectory
        w0, d = self.omega0, self.delta
        a1m, a2m = 2.0 * d * w0, w0 * w0
        b_m = a2m
        A = np.array([[0.0, 1.0], [-a2m, -a1m]])
        Phi, G0, G1 = zoh_foh(A, np.array([0.0, 1.0]), h)
        z = np.zeros((12, 2))
        z[:4, 0], z[:4, 1] = traj.q[0], traj.q_dot[0]
        # the filters start at their steady state for the initial (resting) measurement
        z[8:, 0] = traj.q[0] / a2m
        values: dict[str, npt.ArrayLike] = {
            "kp": self.kp,
            "kd": self.kd,
            "command_gain": self.command_gain,
            "gamma": np.concatenate([self.gamma1, self.gamma2]),
            "epsilon": np.repeat(self.epsilon, 4),
            "theta0": self.theta0,
            "transition_t": Phi.T,
            "g0": G0[:, 0] * b_m,
            "g1": G1[:, 0] * b_m / h,
            "s0": G0[:, 0],
            "dt": h,
            "z": z,
            "theta": self.theta0,
            "q_c": traj.q,
            "modes": 0,
        }
        if self._approx is not None:
            values.update(fractional_mode_values(self._approx, h, "fo", 8))
        return values

    def law_constants(self) -> dict[str, bool | int | float]:
        """Whether this instance's arrays hold a fractional-order adaptation
        (:meth:`veloce_mj.control.controller.Controller.law_constants`)."""
        return {"MRAC_FRACTIONAL_ADAPTATION": bool(self.p.fo_ad.shape[0] > 0)}

    def law_kernels(self) -> list[tuple[Callable[..., Any], tuple[Any, ...]]]:
        """The law's step, with the argument types the law calls it with
        (:meth:`veloce_mj.control.controller.Controller.law_kernels`)."""
        q, q_dot, tau = np.zeros(4), np.zeros(4), np.zeros(4)
        return [(mrac_pd_step, (0, q, q_dot, tau, self.p, self.s, self.tab, self.sig))]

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
        """Eqs 5.1-5.7 for tick k (module docstring); states advanced to t_{k+1}."""
        mrac_pd_step(k, q, q_dot, tau, p, s, tab, sig)


@kernel(inline=False)  # compiled on its own (in a forked copy at a cold start: law_kernels)
def mrac_pd_step(
    k: int,
    q: NDArray[np.float64],
    q_dot: NDArray[np.float64],
    tau: NDArray[np.float64],
    p: Arrays,
    s: Arrays,
    tab: Arrays,
    sig: Arrays,
) -> None:
    """Eqs 5.1-5.7 for tick k (module docstring): Gamma(t_k) in ``tau`` (4,) N m from the
    measured q (4,) rad and q_dot (4,) rad/s, the signals written, the states advanced to
    t_{k+1}. ``p``, ``s``, ``tab``, ``sig``: the law's arrays (the layout of :class:`MracPD`).
    """
    z, theta, rate, e = s.z, s.theta, s.rate, sig.e_m
    # outputs at t_k (they depend on past inputs only)
    for j in range(4):
        sig.q_m[j] = z[j, 0]
        sig.q_m_dot[j] = z[j, 1]
        e[j] = q[j] - z[j, 0]
        sig.phi1[j] = z[4 + j, 0]
        sig.phi2[j] = z[8 + j, 0]
    # normalized MIT rates (eqs 3.20-3.21), channels [theta_1 x4, theta_2 x4]
    for c in range(8):
        phi = z[4 + c, 0]
        rate[c] = phi / (phi * phi + p.epsilon[c]) * e[c % 4] * p.gamma[c]
    fractional = MRAC_FRACTIONAL_ADAPTATION and p.fo_ad.shape[0] > 0
    if fractional:  # theta(t_k) = D^-beta(rate) from past rates, + theta_0
        step_loops(s.fo_x, p.fo_ad, p.fo_bd, p.fo_c, p.fo_d[0], rate, s.fo_y)
        for c in range(8):
            theta[c] = s.fo_y[c] + p.theta0[c]
    # control law (5.1, 5.3-5.5)
    for j in range(4):
        sig.theta1[j] = theta[j]
        sig.theta2[j] = theta[4 + j]
        tau_ad = p.command_gain[j] * tab.q_c[k, j]
        tau_ad -= theta[j] * q_dot[j]
        tau_ad -= theta[4 + j] * q[j]
        tau_pd = -(p.kp[j] * e[j] + (q_dot[j] - z[j, 1]) * p.kd[j])
        sig.tau_pd[j] = tau_pd
        sig.tau_ff[j] = 0.0
        sig.tau_adaptive[j] = tau_ad
        tau[j] = tau_ad + tau_pd
    # advance the states to t_{k+1}
    if not fractional:  # exact ZOH of 1/s
        for c in range(8):
            theta[c] += rate[c] * p.dt[0]
    pt, zn = p.transition_t, s.z_next
    for i in range(12):  # z P^T, two products and a sum per element (no BLAS, no FMA)
        for r in range(2):
            zn[i, r] = z[i, 0] * pt[0, r] + z[i, 1] * pt[1, r]
    kn = k + 1 if k + 1 < tab.q_c.shape[0] else k
    for j in range(4):  # reference model, first-order hold on q_c
        qc = tab.q_c[k, j]
        dq = tab.q_c[kn, j] - qc
        for r in range(2):
            z[j, r] = zn[j, r] + p.g0[r] * qc + p.g1[r] * dq
    for c in range(8):  # sensitivity filters, zero-order hold on [q_dot, q]
        zin = q_dot[c] if c < 4 else q[c - 4]
        for r in range(2):
            z[4 + c, r] = zin * p.s0[r] + zn[4 + c, r]
