"""Adaptive controllers (issue 6): MRAC-PD, L1-FF, the projection operator, validation.

Closed-loop runs use the shipped scenarios shortened to a few seconds at a 0.5 ms control
period (physics 0.1 ms), to keep the file short on 2 cores.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import veloce_mj_controllers  # noqa: F401  (registration)
from veloce_mj import controller as ctl
from veloce_mj import report, scenario, simulation
from veloce_mj.errors import ParameterError, ScenarioError
from veloce_mj.trajectory import Trajectory
from veloce_mj_controllers.l1_ff import L1FeedForward
from veloce_mj_controllers.mrac_pd import MracPD
from veloce_mj_controllers.projection import ProjectionSet, proj

SCEN = report.scenario_dir()


def run(name: str, duration: float = 2.0, period: float = 5e-4, **params):
    scn = scenario.load(SCEN / f"{name}.toml")
    ov = {**report.period_overrides(period), "duration": duration}
    for k, v in params.items():
        ov[f"controller.params.{k}"] = v
    return simulation.simulate(report.override(scn, ov))


# --------------------------------------------------------------------------- projection


def test_projection_operator_definition():
    ps = ProjectionSet(2.0, 0.2)
    y = np.array([1.0, -2.0, 0.5, 0.0])
    inside = np.array([0.1, 0.2, 0.0, 0.0])
    assert np.array_equal(ps.proj(inside, y), y)  # f < 0: untouched
    edge = np.array([ps.radius, 0.0, 0.0, 0.0])  # f = 1
    out = ps.proj(edge, np.array([3.0, 1.0, 0.0, 0.0]))
    assert out[0] == pytest.approx(0.0, abs=1e-12)  # outward component removed at f = 1
    assert out[1] == pytest.approx(1.0)
    inward = np.array([-3.0, 1.0, 0.0, 0.0])  # grad f^T y <= 0: untouched
    assert np.array_equal(ps.proj(edge, inward), inward)
    mid = np.array([2.0 * math.sqrt(1.1), 0, 0, 0])  # f = 0.5: half the radial part removed
    assert ps.f(mid) == pytest.approx(0.5)
    assert proj(mid, [1.0, 0, 0, 0], 2.0, 0.2)[0] == pytest.approx(0.5)


def test_projection_never_leaves_the_set():
    rng = np.random.default_rng(0)
    for theta_max, eps in ((30.0, 0.1), (1.0, 0.5), (1e-3, 0.01)):
        ps = ProjectionSet(theta_max, eps)
        theta = np.zeros(4)
        worst = 0.0
        for _ in range(5000):
            step = rng.normal(size=4) * theta_max * rng.choice([0.01, 0.3, 5.0])
            step += 0.5 * theta_max * theta / max(np.linalg.norm(theta), 1e-300)  # push out
            ps.project_step(theta, step)
            worst = max(worst, np.linalg.norm(theta) / ps.radius)
            assert ps.contains(theta)
        assert worst == pytest.approx(1.0, rel=1e-9)  # the boundary was reached


def test_projection_parameters_validated():
    with pytest.raises(ParameterError, match="theta_max"):
        ProjectionSet(-1.0)
    with pytest.raises(ParameterError, match="eps_theta"):
        ProjectionSet(1.0, 1.5)


# --------------------------------------------------------------------------- L1 core


def l1_on_zero_trajectory(dt: float, **params) -> L1FeedForward:
    """An L1-FF controller reset on a resting trajectory at control period dt (s)."""
    c = L1FeedForward(**params)
    z = np.zeros((2, 4))
    traj = Trajectory(np.arange(2) * dt, z, z, z, z, z, z, z, 1.0)
    c.reset(ctl.ControlContext(trajectory=traj, dt=dt))
    return c


def _linear_run(
    gamma,
    theta_true,
    sigma_true,
    dt=1e-4,
    n=20000,
    theta_max=2.0,
    sigma_max=2.0,
    r0=(0.5, -0.3, 0.2, 0.1),
    adaptation_order=1.0,
):
    """L1 core on the linear plant r' = A_m r + Gamma_ad - (theta ||r_t|| + sigma)."""
    a_m = np.full(4, -8.0)
    core = l1_on_zero_trajectory(
        dt,
        a_m=-8.0,
        k=3000.0,
        gamma=gamma,
        theta_max=theta_max,
        sigma_max=sigma_max,
        adaptation_order=adaptation_order,
    )
    r = np.array(r0, dtype=float)
    ea = np.exp(a_m * dt)
    eb = np.expm1(a_m * dt) / a_m
    worst, th_norm, sg_norm = 0.0, 0.0, 0.0
    sig = core.sig
    for _ in range(n):
        tau = core.core_step(r).copy()
        worst = max(worst, float(np.linalg.norm(sig.r_tilde)))
        th_norm = max(th_norm, float(np.linalg.norm(sig.theta_hat)))
        sg_norm = max(sg_norm, float(np.linalg.norm(sig.sigma_hat)))
        eta = theta_true * sig.r_norm[0] + sigma_true
        r = ea * r + eb * (tau - eta)
    return worst, th_norm, sg_norm, core


@pytest.mark.parametrize("gamma", [1e2, 1e4, 1e6])
def test_l1_predictor_error_bound_eq_3_33(gamma):
    # true parameters on the boundary of the set, estimates start at 0: theta_tilde(0) large
    theta = np.array([1.0, -1.0, 1.0, -1.0])
    sigma = np.array([-1.0, 1.0, 1.0, -1.0])
    worst, th, sg, core = _linear_run(gamma, theta, sigma)
    # eq 3.33 for the pair (theta, sigma): ||r_tilde|| <= sqrt(theta_max / (lambda_min(P) gamma))
    # with theta_max = 4 (max|theta|^2 + max|sigma|^2) over the projection sets
    bound = math.sqrt(
        4 * (core.theta_set.radius**2 + core.sigma_set.radius**2) / (1.0 / 16.0 * gamma)
    )
    assert 0 < worst <= bound
    assert th <= core.theta_set.radius * (1 + 1e-12)
    assert sg <= core.sigma_set.radius * (1 + 1e-12)


def test_l1_core_estimates_stay_in_the_set_when_projection_acts():
    theta = np.full(4, 3.0)  # far outside the bound 0.5: projection must act
    for order in (1.0, 0.75):
        _, th, sg, core = _linear_run(
            1e6, theta, theta, n=5000, theta_max=0.5, sigma_max=0.5, adaptation_order=order
        )
        assert th <= core.theta_set.radius * (1 + 1e-12)
        assert sg <= core.sigma_set.radius * (1 + 1e-12)
        assert sg > 0.9 * core.sigma_set.radius  # it did press against the boundary


def test_l1_core_stable_at_coarse_periods():
    # the stiff predictor (K - A_m = 3008 1/s) is exact: no explicit-Euler blow-up at 1 ms
    for dt in (1e-3, 5e-4, 2e-4, 1e-4):
        worst, _, _, _ = _linear_run(1e6, np.zeros(4), np.full(4, 0.5), dt=dt, n=int(2 / dt))
        assert np.isfinite(worst) and worst < 1.0


# --------------------------------------------------------------------------- closed loop


@pytest.mark.parametrize(
    "name", ["mrac_pd_io", "mrac_pd_fo", "l1_ff_io", "l1_ff_fo_adaptation", "l1_ff_fo_filter"]
)
def test_controller_stabilizes_its_nominal_scenario(name):
    res = run(name, duration=2.0)
    assert res.status == "completed", res.message
    m = res.metrics()
    assert m["max_torque_nm"] < 127.0
    if name.startswith("l1"):
        assert m["max_error_cartesian_mm"] < 1.0
        sig = res.signals
        assert np.abs(sig["theta_hat"]).max() <= 30 * math.sqrt(1.1)
        assert np.all(np.isfinite(sig["r_tilde"]))
    else:
        # against q_d the reference-model lag dominates; against q_m it is sub-millimetre
        assert m["max_error_cartesian_mm"] < 10.0
        e_m = np.degrees(np.abs(res.q - res.signals["q_m"])).max()
        assert e_m < 0.5
    # no divergence: the error in the last 0.5 s stays of the order of the earlier errors
    err = np.linalg.norm(res.X - res.X_d, axis=1)
    late = res.t > res.t[-1] - 0.5
    assert err[late].max() <= 2.0 * err[~late].max() + 1e-5


@pytest.mark.parametrize("name", ["mrac_pd_io_payload", "l1_ff_io_payload"])
def test_controller_rejects_the_payload(name):
    # MRAC: 2 kg added at 2 s (a move); L1 trajectory: added at 2.8 s (a move), dwell 3-4 s
    res = run(name, duration=4.0)
    assert res.status == "completed", res.message
    assert len(res.payload_events) >= 1 and res.payload.max() == 2.0
    assert res.metrics()["max_torque_nm"] < 127.0
    if name.startswith("l1"):
        err = np.linalg.norm(res.X - res.X_d, axis=1)
        after = res.t > 2.8
        assert err[after].max() < 3e-3
        assert err[res.t > 3.9].max() < 0.3 * err[after].max()  # rejected during the dwell
    else:
        e_m = np.degrees(np.abs(res.q - res.signals["q_m"])).max()
        assert e_m < 1.0


def _deviation(name, key, values, **base):
    ref = run(name, duration=1.5)
    out = []
    for v in values:
        r = run(name, duration=1.5, **{**base, key: v})
        out.append(float(np.sqrt(np.mean((r.q - ref.q) ** 2))))
    return out


@pytest.mark.parametrize(
    "name, key, beta",
    [
        ("mrac_pd_io", "order", 0.8),
        ("l1_ff_io", "adaptation_order", 0.75),
        ("l1_ff_io", "filter_order", 0.55),
    ],
)
def test_fo_variant_differs_and_tends_to_io(name, key, beta):
    """RMS joint-trajectory difference from the integer-order twin for beta -> 1.

    Charef's approximation keeps a ripple of +-y dB around the fractional operator whatever
    beta, so with the scenarios' y = 1 dB the FO variant tends to its twin only down to that
    ripple (about 10-20 % of the beta = 0.8 effect); a finer y = 0.1 dB shows the limit itself.
    """
    d = _deviation(name, key, [beta, 0.97, 0.995], y_db=0.1)
    assert d[0] > 1e-7  # differs (MRAC ~2e-4 rad, L1 ~4e-6 rad: the adaptation does little)
    assert d[1] < 0.5 * d[0]
    assert d[2] < 0.5 * d[1]
    d_y1 = _deviation(name, key, [beta])  # the scenarios' approximation gives the same effect
    assert d_y1[0] == pytest.approx(d[0], rel=0.1)


def test_mrac_signals_and_reference_model():
    res = run("mrac_pd_io", duration=1.5)
    sig = res.signals
    for k in ("tau_pd", "tau_ff", "tau_adaptive", "theta1", "theta2", "q_m", "q_m_dot"):
        assert sig[k].shape == (len(res.t), 4)
    # torque split adds up
    assert np.allclose(sig["tau_pd"] + sig["tau_adaptive"], res.torque_cmd, atol=1e-9)
    # the reference model lags q_d by ~2 delta/omega_0 = 5 ms in the moves and meets it at rest
    assert np.abs(sig["q_m"][0] - res.q_d[0]).max() < 1e-12
    assert np.abs(sig["q_m"][-1] - res.q_d[-1]).max() < 1e-4


def test_reference_model_step_response():
    """omega_0 = 282.84, delta = 1/sqrt(2): 10-90 % rise 7.6 ms, overshoot 4.32 % (errata)."""
    from veloce_mj.trajectory import Trajectory

    c = MracPD()
    dt = 1e-5
    n = 4000
    t = np.arange(n) * dt
    q = np.zeros((n, 4))
    q[1:] = 1.0  # a step command
    z = np.zeros((n, 4))
    traj = Trajectory(t, z, z, z, q, z, z, np.zeros((2, 4)), 1.0)
    c.reset(ctl.ControlContext(trajectory=traj, dt=dt))
    y = np.empty(n)
    for k in range(n):
        c(k * dt, np.zeros(4), np.zeros(4))
        y[k] = c.signals()["q_m"][0]
    overshoot = y.max() - 1.0
    rise = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    assert overshoot == pytest.approx(0.0432, abs=5e-4)
    assert rise == pytest.approx(0.0076, abs=2e-4)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "name, params, match",
    [
        ("mrac_pd", {"kp": -1.0}, "kp"),
        ("mrac_pd", {"gamma2": -5.0}, "gamma2"),
        ("mrac_pd", {"delta": -0.7}, "Hurwitz"),
        ("mrac_pd", {"omega0": 0.0}, "omega0"),
        ("mrac_pd", {"epsilon": 0.0}, "epsilon"),
        ("mrac_pd", {"order": 1.5}, "order"),
        ("l1_ff", {"a_m": 8.0}, "Hurwitz"),
        ("l1_ff", {"a_m": [-8.0, -8.0, 0.0, -8.0]}, "Hurwitz"),
        ("l1_ff", {"lam": -40.0}, "Lambda"),
        ("l1_ff", {"gamma": -1e6}, "gamma"),
        ("l1_ff", {"k": -3000.0}, "K"),
        ("l1_ff", {"theta_max": -30.0}, "theta_max"),
        ("l1_ff", {"filter_num": [40.0], "filter_den": [1.0, 50.0]}, r"C\(0\) = 1"),
        ("l1_ff", {"filter_num": [1.0, 50.0], "filter_den": [1.0, 50.0]}, "strictly proper"),
        ("l1_ff", {"filter_num": [-50.0], "filter_den": [1.0, -50.0]}, "Hurwitz"),
        ("l1_ff", {"filter_cutoff": -50.0}, "filter_cutoff"),
        ("l1_ff", {"filter_order": 0.0}, "filter_order"),
        ("l1_ff", {"adaptation_order": 2.0}, "adaptation_order"),
        ("l1_ff", {"norm": "sup"}, "norm"),
    ],
)
def test_parameter_validation(name, params, match):
    with pytest.raises(ParameterError, match=match):
        ctl.create(name, params)


def test_scenario_with_bad_controller_parameters_is_rejected(tmp_path):
    good = (SCEN / "l1_ff_io.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(good.replace("a_m = -8.0", "a_m = 8.0"))
    with pytest.raises(ParameterError, match="Hurwitz"):
        simulation.simulate(scenario.load(bad))
    bad.write_text(good.replace("a_m = -8.0", "a_mm = -8.0"))
    with pytest.raises(ScenarioError, match="a_mm"):
        simulation.simulate(scenario.load(bad))


def test_general_filter_equals_first_order():
    """C(s) given as num/den = the default 50/(s + 50)."""
    ca = l1_on_zero_trajectory(1e-3)
    cb = l1_on_zero_trajectory(1e-3, filter_num=[50.0], filter_den=[1.0, 50.0])
    rng = np.random.default_rng(1)
    for _ in range(500):
        r = rng.normal(size=4) * 1e-2
        assert np.allclose(ca.core_step(r), cb.core_step(r), rtol=1e-9, atol=1e-12)


def test_every_thesis_scenario_loads():
    names = [
        "mrac_pd_io",
        "mrac_pd_fo",
        "mrac_pd_io_payload",
        "mrac_pd_fo_payload",
        "l1_ff_io",
        "l1_ff_fo_adaptation",
        "l1_ff_fo_filter",
        "l1_ff_io_payload",
        "l1_ff_fo_adaptation_payload",
        "l1_ff_fo_filter_payload",
        "single_move_mrac",
    ]
    for n in names:
        s = scenario.load(SCEN / f"{n}.toml")
        ctl.create(s["controller"]["name"], s["controller"]["params"])
        # MRAC-PD at 1 kHz on the 0.5 ms physics step (converged); L1-FF at 0.1 ms / 0.1 ms
        # (its metrics still move with the physics step), see scenarios/README.md.
        expected = (1e-3, None) if n.startswith(("mrac", "single")) else (1e-4, 1e-4)
        assert (s["simulation"]["control_period"], s["simulation"]["timestep"]) == expected


@pytest.mark.parametrize("name", ["pd_ff", "mrac_pd", "l1_ff", "slotine_li"])
@pytest.mark.parametrize("value", ["600", True, [1.0, 2.0, 3.0], [[1.0, 2.0]], "abc", None])
def test_gains_that_are_not_numbers_are_refused(name, value):
    """issue 17 items 5-6: strings, booleans and wrong shapes are one ParameterError (exit 2
    from the CLI), never a traceback nor a silently converted gain."""
    key = {"pd_ff": "kp", "mrac_pd": "kp", "l1_ff": "lam", "slotine_li": "kd"}[name]
    with pytest.raises(ParameterError, match=key):
        ctl.create(name, {key: value})


@pytest.mark.parametrize(
    "params, match",
    [
        ({"epsilon": [1e-4, 1e-4, 1e-4]}, "epsilon"),
        ({"epsilon": "1e-4"}, "epsilon"),
        ({"delta": "0.7"}, "delta"),
        ({"theta1_0": [0.0, 1.0]}, "theta1_0"),
        ({"theta2_0": "x"}, "theta2_0"),
    ],
)
def test_mrac_vector_parameters_are_validated(params, match):
    with pytest.raises(ParameterError, match=match):
        ctl.create("mrac_pd", params)
