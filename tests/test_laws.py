"""Each shipped control law against an independent reference, tick by tick (interpreted).

The laws are driven directly (``controller(t, q, q_dot)``) with synthetic desired trajectories
and measurements, and every element of the law is checked against a reference computed here
from its equation, not from the law's code: closed forms (PD, control laws, sampled
adaptation increments, the first-order filter), scipy's ``lsim`` (reference model with a
linear input, sensitivity filters with a held input), an ODE solver (the L1 predictor), the
exact fractional integral of a held input (fractional adaptation) and the exact step response
of 1/(1 + s/omega_c)^beta (the regularized incomplete gamma function, fractional filter).
These are the tests the mutation study (``benchmarks/mutate_laws.py``) runs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal, special
from scipy.integrate import solve_ivp

import veloce_mj_controllers  # noqa: F401  (registration)
from veloce_mj.control.controller import ControlContext
from veloce_mj.trajectory import Trajectory
from veloce_mj_controllers.fopid import FractionalPID
from veloce_mj_controllers.l1_ff import L1FeedForward
from veloce_mj_controllers.mrac_pd import MracPD
from veloce_mj_controllers.pd_ff import PDFeedForward
from veloce_mj_controllers.sliding_mode import SlidingMode
from veloce_mj_controllers.slotine_li import SlotineLi
from veloce_mj_controllers.super_twisting import SuperTwisting


def context(n: int, dt: float, seed: int = 0, amplitude: float = 0.1) -> ControlContext:
    """Smooth desired joint trajectory (sines, rad) of n ticks and a random feed-forward."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    w, ph = rng.uniform(2.0, 8.0, 4), rng.uniform(0, 2 * np.pi, 4)
    q = amplitude * np.sin(np.outer(t, w) + ph)
    q_dot = amplitude * w * np.cos(np.outer(t, w) + ph)
    q_ddot = -amplitude * w**2 * np.sin(np.outer(t, w) + ph)
    z = np.zeros((n, 4))
    traj = Trajectory(t, z, z, z, q, q_dot, q_ddot, z, 1.0)
    return ControlContext(trajectory=traj, dt=dt, feedforward=rng.normal(0, 2.0, (n, 4)))


def drive(c, ctx, noise: float = 1e-3, seed: int = 1, smooth: bool = False):
    """Run every tick with q = q_d + noise (rad), q_dot = q_dot_d + 10 noise (white, or a
    slow sine of that amplitude when ``smooth``: band-limited inputs for the fractional
    references); returns the inputs, the torques and every signal per tick, (n, width)."""
    c.reset(ctx)
    rng = np.random.default_rng(seed)
    tr = ctx.trajectory
    n = len(tr.t)
    if smooth:
        w = np.array([5.0, 7.0, 9.0, 11.0])
        q = tr.q + noise * np.sin(np.outer(tr.t, w) + 1.0)
        qd = tr.q_dot + noise * w * np.cos(np.outer(tr.t, w) + 1.0)
    else:
        q = tr.q + rng.normal(0, noise, (n, 4))
        qd = tr.q_dot + rng.normal(0, 10 * noise, (n, 4))
    taus, sigs = [], {k: [] for k in c.signals()}
    for k in range(n):
        taus.append(c(k * ctx.dt, q[k], qd[k]).copy())
        for name, v in c.signals().items():
            sigs[name].append(v.copy())
    return q, qd, np.array(taus), {k: np.array(v) for k, v in sigs.items()}


def fractional_integral_of_held(u: np.ndarray, h: float, order: float) -> np.ndarray:
    """Exact I^order of a zero-order-held sequence u (n, ch) at the sample times t_k, using
    only u[:k]: sum_i u_i ((t_k - t_i)^a - (t_k - t_i - h)^a) / Gamma(1 + a)."""
    n = u.shape[0]
    y = np.zeros_like(u)
    for k in range(1, n):
        lag = (k - np.arange(k)) * h
        w = (lag**order - (lag - h) ** order) / math.gamma(1 + order)
        y[k] = w @ u[:k]
    return y


# --------------------------------------------------------------------------- PD-FF
def test_pd_ff_is_eq_2_26_to_2_28():
    ctx = context(200, 1e-3)
    kp, kd = np.array([600.0, 500.0, 400.0, 300.0]), np.array([4.0, 3.0, 2.0, 1.0])
    q, qd, tau, sig = drive(PDFeedForward(kp=kp, kd=kd), ctx)
    tr = ctx.trajectory
    pd = kp * (tr.q - q) + kd * (tr.q_dot - qd)
    np.testing.assert_allclose(sig["tau_pd"], pd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sig["tau_ff"], ctx.feedforward, rtol=0, atol=0)
    np.testing.assert_allclose(tau, pd + ctx.feedforward, rtol=1e-12, atol=1e-12)
    _, _, tau0, _ = drive(PDFeedForward(kp=kp, kd=kd, feedforward=False), ctx)
    np.testing.assert_allclose(tau0, pd, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- Slotine-Li
def test_slotine_li_law_and_adaptation_closed_form():
    dt = 1e-3
    ctx = context(150, dt, seed=2)
    lam, kd = np.array([40.0, 30.0, 20.0, 10.0]), np.array([15.0, 12.0, 9.0, 6.0])
    gamma, a0 = np.array([0.3, 7.0, 900.0]), np.array([0.02, 0.5, 1.5])
    q, qd, tau, sig = drive(SlotineLi(lam=lam, kd=kd, gamma=gamma, a0=a0), ctx, noise=3e-3)
    tr = ctx.trajectory
    e, e_dot = q - tr.q, qd - tr.q_dot
    s = e_dot + lam * e
    Y = np.stack([tr.q_ddot - lam * e_dot, tr.q_dot - lam * e, np.ones_like(e)], axis=-1)
    a = np.stack([sig["a_inertia"], sig["a_viscous"], sig["a_load"]], axis=-1)  # (n, 4, 3)
    np.testing.assert_allclose(a[0], np.broadcast_to(a0, (4, 3)), rtol=0, atol=0)
    np.testing.assert_allclose(sig["s"], s, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sig["tau_pd"], -kd * s, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sig["tau_adaptive"], np.sum(Y * a, axis=-1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        tau, ctx.feedforward + np.sum(Y * a, axis=-1) - kd * s, rtol=1e-12, atol=1e-12
    )
    # a_hat[k+1] = a_hat[k] - h gamma Y s
    np.testing.assert_allclose(
        a[1:] - a[:-1], -dt * gamma * Y[:-1] * s[:-1, :, None], rtol=1e-9, atol=1e-15
    )


def test_slotine_li_without_adaptation_is_pd_ff():
    ctx = context(100, 1e-3, seed=3)
    _, _, tau_sl, _ = drive(SlotineLi(lam=40.0, kd=15.0, gamma=0.0), ctx)
    _, _, tau_pd, _ = drive(PDFeedForward(kp=600.0, kd=15.0), ctx)
    np.testing.assert_allclose(tau_sl, tau_pd, rtol=1e-12, atol=1e-11)


# --------------------------------------------------------------------------- sliding modes
def _s(q, qd, ctx, lam):
    """The sliding variable s = e_dot + lambda e, e = q - q_d, per tick (n, 4) rad/s."""
    tr = ctx.trajectory
    return (qd - tr.q_dot) + lam * (q - tr.q)


def test_sliding_mode_is_pd_ff_without_switching_and_saturates_outside_its_layer():
    """k = 0: PD-FF with K_p = K_D lambda, K_d = K_D. Otherwise, per tick, Gamma_FF - K_D s -
    k s / phi inside the layer and Gamma_FF - K_D s - k sign(s) outside, computed here from
    the inputs: 1e-12 relative. The noise (1 mrad, 10 mrad/s) puts ticks on both sides of
    phi = 0.05 rad/s."""
    ctx = context(200, 1e-3, seed=5)
    _, _, tau_sm, _ = drive(SlidingMode(lam=150.0, kd=4.0, k=0.0), ctx)
    _, _, tau_pd, _ = drive(PDFeedForward(kp=600.0, kd=4.0), ctx)
    np.testing.assert_allclose(tau_sm, tau_pd, rtol=1e-12, atol=1e-11)
    q, qd, tau, sig = drive(SlidingMode(lam=150.0, kd=4.0, k=2.0, phi=0.05), ctx)
    sv = _s(q, qd, ctx, 150.0)
    inside = np.abs(sv) <= 0.05
    assert 0.1 < inside.mean() < 0.9
    switch = np.where(inside, -2.0 * sv / 0.05, -2.0 * np.sign(sv))
    expected = ctx.feedforward - 4.0 * sv + switch
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sig["tau_switch"], switch, rtol=1e-12, atol=1e-15)


def test_super_twisting_is_pd_ff_without_its_terms_and_integrates_the_sign():
    """k1 = k2 = 0: PD-FF with K_p = K_D lambda, K_d = K_D. Otherwise Gamma = Gamma_FF - K_D s
    - k1 |s|^(1/2) sign(s) + v, with v[k] = -h k2 sum_{i<k} sign(s[i]) (the exact ZOH
    integral), computed here from the inputs: 1e-12 relative."""
    ctx = context(200, 1e-3, seed=6)
    _, _, tau_st, _ = drive(SuperTwisting(lam=150.0, kd=4.0, k1=0.0, k2=0.0), ctx)
    _, _, tau_pd, _ = drive(PDFeedForward(kp=600.0, kd=4.0), ctx)
    np.testing.assert_allclose(tau_st, tau_pd, rtol=1e-12, atol=1e-11)
    q, qd, tau, sig = drive(SuperTwisting(lam=150.0, kd=4.0, k1=0.5, k2=10.0), ctx)
    sv = _s(q, qd, ctx, 150.0)
    v = -1e-3 * 10.0 * np.vstack([np.zeros((1, 4)), np.cumsum(np.sign(sv), axis=0)[:-1]])
    expected = ctx.feedforward - 4.0 * sv - 0.5 * np.sqrt(np.abs(sv)) * np.sign(sv) + v
    np.testing.assert_allclose(sig["tau_integral"], v, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- FO-PID
def _fopid_term(c, ctx, q, q_dot, signal):
    """One FO-PID signal per tick for given measured (n, 4) q, q_dot."""
    c.reset(ctx)
    out = []
    for k, t in enumerate(ctx.trajectory.t):
        c(t, q[k], q_dot[k])
        out.append(c.signals()[signal].copy())
    return np.array(out)


@pytest.mark.parametrize("lam, tol", [(0.5, 1e-2), (0.8, 1e-2), (1.0, 1e-12)])
def test_fopid_integral_of_a_constant_error_is_t_to_the_lambda(lam, tol):
    """A constant error e0: K_i I^lambda e0 = K_i e0 t^lambda / Gamma(1 + lambda) (exact);
    Charef's approximation (y = 1 dB) with its modal ZOH stays within 1 % of it from 10 ms
    on (gives 0.51 % at lambda 0.5, 0.14 % at 0.8); lambda = 1 is the exact ZOH integral
    (1e-12)."""
    ctx = context(500, 1e-3, seed=7)
    tr = ctx.trajectory
    e0 = np.array([1e-3, -2e-3, 3e-3, 0.5e-3])
    c = FractionalPID(kp=0.0, ki=2.0, kd=0.0, lam=lam)
    got = _fopid_term(c, ctx, tr.q - e0, tr.q_dot, "tau_i")
    exact = 2.0 * np.outer(tr.t**lam / math.gamma(1 + lam), e0)
    sel = tr.t >= 0.01
    assert np.max(np.abs(got[sel] - exact[sel]) / np.abs(exact[sel])) < tol


@pytest.mark.parametrize("mu", [0.0, 0.5, 1.0])
def test_fopid_derivative_is_the_fractional_integral_of_the_velocity_error(mu):
    """A constant velocity error c: K_d D^mu e = K_d I^(1-mu) c = K_d c t^(1-mu) / Gamma(2-mu)
    (Caputo); within 1 % for mu = 0.5 (Charef), exact for mu = 1 (K_d c) and mu = 0
    (K_d c t, the ZOH integral)."""
    ctx = context(500, 1e-3, seed=8)
    tr = ctx.trajectory
    cv = np.array([0.01, -0.02, 0.03, 0.005])
    c = FractionalPID(kp=0.0, ki=0.0, kd=3.0, mu=mu)
    got = _fopid_term(c, ctx, tr.q, tr.q_dot - cv, "tau_d")
    exact = 3.0 * np.outer(tr.t ** (1 - mu) / math.gamma(2 - mu), cv)
    sel = tr.t >= 0.01
    tol = 1e-2 if mu == 0.5 else 1e-12
    assert np.max(np.abs(got[sel] - exact[sel]) / np.abs(exact[sel])) < tol


def test_fopid_without_integral_and_with_mu_1_is_pd_ff():
    ctx = context(100, 1e-3, seed=9)
    _, _, tau_fo, _ = drive(FractionalPID(kp=600.0, ki=0.0, kd=4.0, lam=0.7, mu=1.0), ctx)
    _, _, tau_pd, _ = drive(PDFeedForward(kp=600.0, kd=4.0), ctx)
    np.testing.assert_allclose(tau_fo, tau_pd, rtol=1e-12, atol=1e-11)


# --------------------------------------------------------------------------- MRAC-PD
MRAC = {
    "kp": [490.0, 400.0, 300.0, 200.0],
    "kd": [16.0, 12.0, 8.0, 4.0],
    "gamma1": [12e3, 10e3, 8e3, 6e3],
    "gamma2": [8e3, 7e3, 6e3, 5e3],
    "omega0": 150.0,
    "delta": 0.6,
    "epsilon": [2e-4, 5e-5],
    "command_gain": [1.0, 2.0, 3.0, 4.0],
}


def test_mrac_reference_model_is_g_m_with_a_linear_input():
    """q_m(t_k) = G_m q_c, q_c linear between samples (scipy lsim's interpolation)."""
    dt = 1e-3
    ctx = context(300, dt, seed=4)
    _, _, _, sig = drive(MracPD(**MRAC), ctx)
    tr = ctx.trajectory
    w0, d = MRAC["omega0"], MRAC["delta"]
    sys_m = signal.StateSpace(
        [[0, 1], [-(w0**2), -2 * d * w0]], [[0], [w0**2]], [[1, 0], [0, 1]], [[0], [0]]
    )
    for j in range(4):
        _, y, _ = signal.lsim(sys_m, tr.q[:, j], tr.t, X0=[tr.q[0, j], tr.q_dot[0, j]])
        np.testing.assert_allclose(sig["q_m"][:, j], y[:, 0], rtol=0, atol=1e-9)
        np.testing.assert_allclose(sig["q_m_dot"][:, j], y[:, 1], rtol=0, atol=1e-7)


def test_mrac_sensitivity_filters_are_g_s_with_a_held_input():
    dt = 1e-3
    ctx = context(300, dt, seed=5)
    q, qd, _, sig = drive(MracPD(**MRAC), ctx)
    w0, d = MRAC["omega0"], MRAC["delta"]
    a1, a2 = 2 * d * w0, w0**2
    g_s = signal.StateSpace([[0, 1], [-a2, -a1]], [[0], [1]], [[1, 0]], [[0]])
    t = ctx.trajectory.t
    for j in range(4):  # phi_1 = G_s q_dot (from rest), phi_2 = G_s q (from q(0)/a2m)
        _, y1, _ = signal.lsim(g_s, qd[:, j], t, X0=[0.0, 0.0], interp=False)
        x0 = ctx.trajectory.q[0, j] / a2
        _, y2, _ = signal.lsim(g_s, q[:, j], t, X0=[x0, 0.0], interp=False)
        np.testing.assert_allclose(sig["phi1"][:, j], y1, rtol=1e-7, atol=1e-13)
        np.testing.assert_allclose(sig["phi2"][:, j], y2, rtol=1e-7, atol=1e-13)


def _mrac_rates(sig):
    g1, g2 = np.array(MRAC["gamma1"]), np.array(MRAC["gamma2"])
    e1, e2 = MRAC["epsilon"]
    e = sig["e_m"]
    r1 = g1 * sig["phi1"] * e / (e1 + sig["phi1"] ** 2)
    r2 = g2 * sig["phi2"] * e / (e2 + sig["phi2"] ** 2)
    return r1, r2


def test_mrac_control_law_and_integer_adaptation_eqs_3_20_to_5_5():
    dt = 1e-3
    ctx = context(200, dt, seed=6)
    params = {**MRAC, "theta1_0": [0.1, 0.2, 0.3, 0.4], "theta2_0": [1.0, 2.0, 3.0, 4.0]}
    q, qd, tau, sig = drive(MracPD(**params), ctx, noise=5e-3)
    th1, th2 = sig["theta1"], sig["theta2"]
    np.testing.assert_array_equal(th1[0], params["theta1_0"])
    np.testing.assert_array_equal(th2[0], params["theta2_0"])
    np.testing.assert_allclose(sig["e_m"], q - sig["q_m"], rtol=0, atol=1e-15)
    kc = np.array(MRAC["command_gain"])
    ad = kc * ctx.trajectory.q - th1 * qd - th2 * q
    pd = -(np.array(MRAC["kp"]) * sig["e_m"] + np.array(MRAC["kd"]) * (qd - sig["q_m_dot"]))
    np.testing.assert_allclose(sig["tau_adaptive"], ad, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(sig["tau_pd"], pd, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tau, ad + pd, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(sig["tau_ff"], 0.0)  # MRAC-PD has no feed-forward
    r1, r2 = _mrac_rates(sig)
    assert np.abs(r1).max() > 0 and np.abs(r2).max() > 0
    np.testing.assert_allclose(th1[1:] - th1[:-1], dt * r1[:-1], rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(th2[1:] - th2[:-1], dt * r2[:-1], rtol=1e-9, atol=1e-18)


def test_mrac_fractional_adaptation_is_the_fractional_integral_eqs_5_6_5_7():
    """theta(t_k) - theta_0 = I^beta of the held rates, within Charef's ripple (y = 0.1 dB)."""
    dt, beta = 1e-3, 0.7
    ctx = context(400, dt, seed=7)
    params = {**MRAC, "order": beta, "y_db": 0.1, "theta1_0": 0.5, "theta2_0": 2.0}
    _, _, _, sig = drive(MracPD(**params), ctx, noise=5e-3, smooth=True)
    r1, r2 = _mrac_rates(sig)
    for th, rate, th0 in ((sig["theta1"], r1, 0.5), (sig["theta2"], r2, 2.0)):
        ref = fractional_integral_of_held(rate, dt, beta)
        late = slice(100, None)  # t >= 0.1 s: well inside the approximation's band
        scale = np.abs(ref[late]).max(axis=0)
        assert np.all(scale > 0)
        np.testing.assert_allclose((th - th0)[late] / scale, ref[late] / scale, rtol=0, atol=0.03)


# --------------------------------------------------------------------------- FO kernel
def test_modal_step_kernel_with_complex_modes_and_feed_through():
    """step_loops (the one FO kernel of every law) against the modal equations written with
    numpy complex arithmetic (tests/modal_oracle.py): complex-pair modes and a non-zero
    feed-through."""
    from modal_oracle import step_numpy

    from veloce_mj.fractional.modal import step_loops

    rng = np.random.default_rng(13)
    m, n_ch = 5, 3
    ad = rng.uniform(0.2, 0.9, m) * np.exp(1j * rng.uniform(-1, 1, m))
    bd = rng.normal(size=m) + 1j * rng.normal(size=m)
    c = rng.normal(size=m) + 1j * rng.normal(size=m)
    d = 0.7
    x = rng.normal(size=(n_ch, m)) + 1j * rng.normal(size=(n_ch, m))
    x_ref = x.copy()
    y = np.zeros(n_ch)
    y_ref = np.zeros(n_ch)
    for _ in range(5):
        u = rng.normal(size=n_ch)
        step_numpy(x_ref, ad, bd, c, d, u, y_ref)
        step_loops(x, ad, bd, c, d, u, y)
        np.testing.assert_allclose(y, y_ref, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(x, x_ref, rtol=1e-12, atol=1e-14)


# --------------------------------------------------------------------------- L1-FF
L1 = {
    "lam": [40.0, 30.0, 20.0, 10.0],
    "a_m": [-8.0, -6.0, -4.0, -2.0],
    "gamma": 5e4,
    "q": [1.0, 2.0, 0.5, 1.5],
    "k": [3000.0, 2000.0, 1000.0, 500.0],
    "theta_max": 30.0,
    "sigma_max": 30.0,
}


def _l1_p(params):
    return np.asarray(params["q"]) / (-2.0 * np.asarray(params["a_m"]))


def test_l1_filtered_error_control_law_and_norm_eqs_6_2_6_3_6_7():
    ctx = context(200, 1e-3, seed=8)
    q, qd, tau, sig = drive(L1FeedForward(**L1), ctx, noise=2e-3)
    tr = ctx.trajectory
    r = (qd - tr.q_dot) + np.asarray(L1["lam"]) * (q - tr.q)
    np.testing.assert_allclose(sig["r"], r, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sig["tau_pd"], np.asarray(L1["a_m"]) * r, rtol=1e-12)
    np.testing.assert_allclose(
        tau, sig["tau_pd"] + sig["tau_adaptive"] + ctx.feedforward, rtol=1e-12, atol=1e-12
    )
    running = np.maximum.accumulate(np.abs(r).max(axis=1))
    np.testing.assert_allclose(sig["r_norm"][:, 0], running, rtol=0, atol=0)
    _, _, _, inst = drive(L1FeedForward(**L1, norm="instantaneous"), ctx, noise=2e-3)
    np.testing.assert_allclose(inst["r_norm"][:, 0], np.abs(r).max(axis=1), rtol=0, atol=0)
    np.testing.assert_allclose(sig["r_tilde"], sig["r_hat"] - r, rtol=0, atol=1e-15)


def test_l1_predictor_is_the_exact_solution_of_eq_6_8():
    """r_hat' = A_m r_hat + Gamma_ad - eta_hat - K (r_hat - r(t)), Gamma_ad and eta_hat held,
    r linear between the ticks; integrated here by an ODE solver, tick by tick."""
    dt = 1e-3
    ctx = context(60, dt, seed=9)
    _, _, _, sig = drive(L1FeedForward(**L1), ctx, noise=2e-3)
    a_m, K = np.asarray(L1["a_m"]), np.asarray(L1["k"])
    r, r_hat = sig["r"], sig["r_hat"]
    np.testing.assert_array_equal(r_hat[0], r[0])
    for k in range(1, 60, 7):
        u = sig["tau_adaptive"][k - 1] - sig["eta_hat"][k - 1]

        def rhs(t, x, k=k, u=u):
            r_t = r[k - 1] + (r[k] - r[k - 1]) * t / dt
            return a_m * x + u - K * (x - r_t)

        sol = solve_ivp(rhs, (0, dt), r_hat[k - 1], method="Radau", rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(r_hat[k], sol.y[:, -1], rtol=1e-8, atol=1e-12)


def test_l1_integer_adaptation_and_first_order_filter_eqs_6_10_6_11():
    dt = 1e-3
    ctx = context(200, dt, seed=10)
    _, _, _, sig = drive(L1FeedForward(**L1, filter_cutoff=60.0), ctx, noise=2e-3)
    P = _l1_p(L1)
    th, sg, n = sig["theta_hat"], sig["sigma_hat"], sig["r_norm"]
    assert np.linalg.norm(th, axis=1).max() < 30 and np.linalg.norm(sg, axis=1).max() < 30
    np.testing.assert_array_equal(th[0], 0.0)
    y = P * sig["r_tilde"]
    assert np.abs(y).max() > 0
    np.testing.assert_allclose(
        th[1:] - th[:-1], dt * L1["gamma"] * y[:-1] * n[:-1], rtol=1e-9, atol=1e-16
    )
    np.testing.assert_allclose(sg[1:] - sg[:-1], dt * L1["gamma"] * y[:-1], rtol=1e-9, atol=1e-16)
    np.testing.assert_allclose(sig["eta_hat"], th * n + sg, rtol=1e-12, atol=1e-16)
    a = math.exp(-60.0 * dt)  # C(s) = 60/(s + 60), exact ZOH
    np.testing.assert_array_equal(sig["tau_adaptive"][0], 0.0)
    np.testing.assert_allclose(
        sig["tau_adaptive"][1:],
        a * sig["tau_adaptive"][:-1] + (1 - a) * sig["eta_hat"][:-1],
        rtol=1e-9,
        atol=1e-16,
    )


def test_l1_projection_keeps_the_estimates_in_the_set():
    dt = 1e-3
    ctx = context(300, dt, seed=11)
    bounds = {"theta_hat": 1e-3, "sigma_hat": 3e-3}  # distinct: each set has its own bound
    _, _, _, sig = drive(
        L1FeedForward(**{**L1, "gamma": 1e7, "theta_max": 1e-3, "sigma_max": 3e-3}), ctx, noise=2e-2
    )
    for name, bound in bounds.items():
        radius = bound * math.sqrt(1.1)
        norms = np.linalg.norm(sig[name], axis=1)
        assert norms.max() <= radius * (1 + 1e-12)
        assert norms.max() > 0.95 * radius  # the projection was active


@pytest.mark.parametrize("scale", [1e-3, 1.0, 30.0])
def test_projection_operator_closed_form_appendix_4(scale):
    """Proj(theta, y) = y - f(theta) (theta theta^T / |theta|^2) y in the band 0 <= f <= 1 for
    outward y; y unchanged inside (f < 0) or for inward y; at f = 1 the outward part is
    removed entirely. Checked at several scales (y small and large against theta)."""
    from veloce_mj_controllers.projection import ProjectionSet

    ps = ProjectionSet(scale, 0.1)
    rng = np.random.default_rng(int(scale * 1e3))
    u = rng.normal(size=4)
    u /= np.linalg.norm(u)
    for f in (0.25, 0.5, 1.0):
        theta = u * scale * math.sqrt(1 + 0.1 * f)  # f(theta) = f
        assert ps.f(theta) == pytest.approx(f, rel=1e-12)
        for y in (0.01 * scale * (u + 0.3 * rng.normal(size=4)), 5 * scale * u):
            radial = u * (u @ y)
            expect = y - f * radial if u @ y > 0 else y
            np.testing.assert_allclose(
                ps.proj(theta, y), expect, rtol=1e-12, atol=4e-15 * np.linalg.norm(y)
            )  # cancellation at f=1
        inward = -0.2 * scale * u
        np.testing.assert_array_equal(ps.proj(theta, inward), inward)
    inside = 0.9 * scale * u
    y = rng.normal(size=4) * scale
    np.testing.assert_array_equal(ps.proj(inside, y), y)
    outside = 2.0 * scale * u
    np.testing.assert_allclose(ps.clip(outside.copy()), ps.radius * u, rtol=1e-12)


def test_l1_fractional_adaptation_is_the_fractional_integral_eqs_6_12_6_13():
    dt, alpha = 1e-3, 0.75
    ctx = context(400, dt, seed=12)
    _, _, _, sig = drive(
        L1FeedForward(**L1, adaptation_order=alpha, y_db=0.1), ctx, noise=2e-3, smooth=True
    )
    y = _l1_p(L1) * sig["r_tilde"]
    for est, rate in (
        (sig["theta_hat"], L1["gamma"] * y * sig["r_norm"]),
        (sig["sigma_hat"], L1["gamma"] * y),
    ):
        ref = fractional_integral_of_held(rate, dt, alpha)
        late = slice(100, None)
        scale = np.abs(ref[late]).max(axis=0)
        np.testing.assert_allclose(est[late] / scale, ref[late] / scale, rtol=0, atol=0.03)


@pytest.mark.parametrize("beta", [0.55, 0.8])
def test_l1_fractional_filter_step_response_eq_6_14(beta):
    """C(s) = 1/(1 + s/omega_c)^beta: the step response is P(beta, omega_c t) (regularized
    lower incomplete gamma), within Charef's ripple (y = 0.1 dB) inside the band."""
    dt, wc = 1e-3, 37.0
    c = L1FeedForward(**L1, filter_order=beta, filter_cutoff=wc, y_db=0.1)
    c.reset(context(2, dt))
    eta = np.array([1.0, -2.0, 0.5, 3.0])
    out = []
    for _ in range(300):  # drive C(s) alone with a constant eta from t = 0
        c.s.eta[:] = eta
        from veloce_mj_controllers.l1_ff import low_pass_step

        low_pass_step(c.s.eta, c.s.tau_ad, c.p, c.s)
        out.append(c.s.tau_ad.copy())
    out = np.array(out)
    t = np.arange(300) * dt
    ref = special.gammainc(beta, wc * t)[:, None] * eta
    late = t >= 0.02
    np.testing.assert_allclose(out[late] / eta, ref[late] / eta, rtol=0, atol=0.02)
