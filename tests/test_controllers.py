"""Adaptive controllers (issue 6): MRAC-PD, L1-FF, the projection operator, validation.

Closed-loop runs use the shipped scenarios shortened to a few seconds at a 0.5 ms control
period (physics 0.1 ms), to keep the file short on 2 cores.

Tolerances are set from what the code gives (stated next to each bound, with the margin) and
checked against independent references where one exists: the projection operator's
definition, the L1 predictor's error filter 1/(s + K - A_m) (its L1 norm bounds the predictor
error by the estimation error), MRAC's reference model as a continuous transfer function
(closed-form step response, ``scipy.signal.lsim``), and Pinocchio's inverse dynamics as the
torque a motion needs.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
import scipy.signal
from scipy.optimize import brentq

import veloce_mj_controllers  # noqa: F401  (registration)
from veloce_mj import report
from veloce_mj.control import controller as ctl
from veloce_mj.dynamics import Dynamics, make_dynamics
from veloce_mj.engine import scenario, simulation
from veloce_mj.errors import ControllerDefinitionError, ParameterError, ScenarioError
from veloce_mj.robot import kinematics
from veloce_mj.trajectory import Trajectory
from veloce_mj_controllers.l1_ff import L1FeedForward
from veloce_mj_controllers.mrac_pd import MracPD
from veloce_mj_controllers.projection import ProjectionSet, proj

FloatArray = npt.NDArray[np.float64]
SCEN = report.scenario_dir()
GRAVITY = 9.81  # m/s^2, the model's |g|


def run(
    name: str,
    duration: float = 2.0,
    period: float = 5e-4,
    overrides: dict[str, Any] | None = None,
    **params: Any,
) -> simulation.SimulationResult:
    scn = scenario.load(SCEN / f"{name}.toml")
    ov = {**report.period_overrides(period), "duration": duration, **(overrides or {})}
    for k, v in params.items():
        ov[f"controller.params.{k}"] = v
    return simulation.simulate(scn.with_overrides(ov))


@cache
def pinocchio() -> Dynamics:
    return make_dynamics("pinocchio")


def needed_torque(res: simulation.SimulationResult) -> tuple[Trajectory, FloatArray]:
    """(desired trajectory on the recorded rows, the torque the motion needs (n, 4) N m):
    Pinocchio's inverse dynamics along q_d plus J^T m (X_ddot + g e_z) of the payload."""
    traj = simulation.build_trajectory(res.scenario, float(res.t[1] - res.t[0]))
    assert len(traj.t) == len(res.t)
    tau = np.asarray(
        pinocchio().inverse_batch(traj.q, traj.q_dot, traj.q_ddot, X=traj.X), dtype=float
    )
    force = np.zeros_like(traj.X)
    force[:, :3] = traj.X_ddot[:, :3]
    force[:, 2] += GRAVITY
    J = kinematics.jacobian(traj.X, traj.q)
    tau += np.einsum("nji,nj->ni", J, force * res.payload[:, None])
    return traj, tau


def reference_model(res: simulation.SimulationResult) -> FloatArray:
    """MRAC's reference-model output for the recorded q_d, (n, 4) rad: the continuous
    omega0^2 / (s^2 + 2 delta omega0 s + omega0^2) driven by q_d interpolated linearly
    between samples (lsim), started at rest at q_d(0)."""
    p = res.scenario["controller"]["params"]
    w, d = p["omega0"], p["delta"]
    system = ([w * w], [1.0, 2.0 * d * w, w * w])
    q0 = res.q_d[0]
    return np.column_stack(
        [scipy.signal.lsim(system, res.q_d[:, j] - q0[j], res.t)[1] + q0[j] for j in range(4)]
    )


# --------------------------------------------------------------------------- projection


def test_projection_operator_definition() -> None:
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


def test_projection_never_leaves_the_set() -> None:
    rng = np.random.default_rng(0)
    for theta_max, eps in ((30.0, 0.1), (1.0, 0.5), (1e-3, 0.01)):
        ps = ProjectionSet(theta_max, eps)
        theta = np.zeros(4)
        worst = 0.0
        for _ in range(5000):
            step = rng.normal(size=4) * theta_max * rng.choice([0.01, 0.3, 5.0])
            step += 0.5 * theta_max * theta / max(float(np.linalg.norm(theta)), 1e-300)  # push out
            ps.project_step(theta, step)
            worst = max(worst, float(np.linalg.norm(theta)) / ps.radius)
            assert ps.contains(theta)
        assert worst == pytest.approx(1.0, rel=1e-9)  # the boundary was reached


def test_projection_parameters_validated() -> None:
    with pytest.raises(ParameterError, match="theta_max"):
        ProjectionSet(-1.0)
    with pytest.raises(ParameterError, match="eps_theta"):
        ProjectionSet(1.0, 1.5)


# --------------------------------------------------------------------------- L1 core

A_M, K_GAIN = -8.0, 3000.0  # 1/s: A_m and the predictor gain K of the linear-plant runs


def l1_on_zero_trajectory(dt: float, **params: Any) -> L1FeedForward:
    """An L1-FF controller reset on a resting trajectory at control period dt (s)."""
    c = L1FeedForward(**params)
    z = np.zeros((2, 4))
    traj = Trajectory(dt * np.arange(2, dtype=np.float64), z, z, z, z, z, z, z, 1.0)
    c.reset(ctl.ControlContext(trajectory=traj, dt=dt))
    return c


def test_l1_reset_twice_gives_the_same_controller() -> None:
    """A second reset of one L1-FF instance (as a sweep or a tuner reuses it) succeeds and
    returns it to the first reset's state: the same torques over 50 ticks, bit for bit."""
    c = l1_on_zero_trajectory(1e-3)
    z = np.zeros((2, 4))
    traj = Trajectory(1e-3 * np.arange(2, dtype=np.float64), z, z, z, z, z, z, z, 1.0)
    q, q_dot = np.full(4, 0.01), np.full(4, -0.02)
    first = np.array([c(1e-3 * k, q, q_dot) for k in range(50)])
    c.reset(ctl.ControlContext(trajectory=traj, dt=1e-3))
    again = np.array([c(1e-3 * k, q, q_dot) for k in range(50)])
    np.testing.assert_array_equal(first, again)
    assert np.any(first != 0.0)


@dataclass
class LinearRun:
    """What :func:`_linear_run` saw: max ||r_tilde|| (rad/s), max ||theta_hat||, max
    ||sigma_hat||, sup_t |eta_tilde_j| per joint (4,) (eta_hat - eta, rad/s^2), the core."""

    worst: float
    theta_norm: float
    sigma_norm: float
    eta_tilde_sup: FloatArray
    core: L1FeedForward

    def predictor_bound(self) -> float:
        """||r_tilde|| <= ||sup|eta_tilde_j| ||_2 / (K - A_m): r_tilde = -eta_tilde filtered by
        1/(s + K - A_m), whose impulse response is positive with integral 1/(K - A_m)."""
        return float(np.linalg.norm(self.eta_tilde_sup)) / (K_GAIN - A_M)


def _linear_run(
    gamma: float,
    theta_true: npt.ArrayLike,
    sigma_true: npt.ArrayLike,
    dt: float = 1e-4,
    n: int = 20000,
    theta_max: float = 2.0,
    sigma_max: float = 2.0,
    r0: tuple[float, ...] = (0.5, -0.3, 0.2, 0.1),
    adaptation_order: float = 1.0,
) -> LinearRun:
    """L1 core on the linear plant r' = A_m r + Gamma_ad - (theta ||r_t|| + sigma)."""
    a_m = np.full(4, A_M)
    core = l1_on_zero_trajectory(
        dt,
        a_m=A_M,
        k=K_GAIN,
        gamma=gamma,
        theta_max=theta_max,
        sigma_max=sigma_max,
        adaptation_order=adaptation_order,
    )
    theta, sigma = np.asarray(theta_true, dtype=float), np.asarray(sigma_true, dtype=float)
    r = np.array(r0, dtype=float)
    ea = np.exp(a_m * dt)
    eb = np.expm1(a_m * dt) / a_m
    worst, th_norm, sg_norm = 0.0, 0.0, 0.0
    eta_sup = np.zeros(4)
    sig = core.sig
    for _ in range(n):
        tau = core.core_step(r).copy()
        worst = max(worst, float(np.linalg.norm(sig.r_tilde)))
        th_norm = max(th_norm, float(np.linalg.norm(sig.theta_hat)))
        sg_norm = max(sg_norm, float(np.linalg.norm(sig.sigma_hat)))
        eta = theta * sig.r_norm[0] + sigma
        eta_sup = np.maximum(eta_sup, np.abs(sig.eta_hat - eta))
        r = ea * r + eb * (tau - eta)
    return LinearRun(worst, th_norm, sg_norm, eta_sup, core)


@pytest.mark.parametrize("gamma", [1e2, 1e4, 1e6])
def test_l1_predictor_error_bound_eq_3_33(gamma: float) -> None:
    # true parameters on the boundary of the set, estimates start at 0: theta_tilde(0) large
    theta = np.array([1.0, -1.0, 1.0, -1.0])
    sigma = np.array([-1.0, 1.0, 1.0, -1.0])
    lr = _linear_run(gamma, theta, sigma)
    core = lr.core
    # eq 3.33 for the pair (theta, sigma): ||r_tilde|| <= sqrt(theta_max / (lambda_min(P) gamma))
    # with theta_max = 4 (max|theta|^2 + max|sigma|^2) over the projection sets; gives
    # 3e-4 (gamma 1e2) to 3e-2 (1e6) of it: the theorem ignores K
    bound = math.sqrt(
        4 * (core.theta_set.radius**2 + core.sigma_set.radius**2) / (1.0 / 16.0 * gamma)
    )
    assert 0 < lr.worst <= bound
    # The tight reference, with K: gives 0.970 (gamma 1e6) to 1.0000007 (1e2) of
    # predictor_bound(); bounds [0.95, 1.005]: a predictor run with K = 1500 gives 1.99
    # (checked), a K term of the wrong sign makes the predictor unstable
    assert 0.95 * lr.predictor_bound() <= lr.worst <= 1.005 * lr.predictor_bound()
    assert lr.theta_norm <= core.theta_set.radius * (1 + 1e-12)
    assert lr.sigma_norm <= core.sigma_set.radius * (1 + 1e-12)


def test_l1_core_estimates_stay_in_the_set_when_projection_acts() -> None:
    theta = np.full(4, 3.0)  # far outside the bound 0.5: projection must act
    for order in (1.0, 0.75):
        lr = _linear_run(
            1e6, theta, theta, n=5000, theta_max=0.5, sigma_max=0.5, adaptation_order=order
        )
        core = lr.core
        # pressed against the boundary and held on it: gives radius x (1 + 4e-16)
        assert lr.theta_norm == pytest.approx(core.theta_set.radius, rel=1e-12)
        assert lr.sigma_norm == pytest.approx(core.sigma_set.radius, rel=1e-12)


@pytest.mark.parametrize("dt", [1e-3, 5e-4, 2e-4, 1e-4])
def test_l1_core_stable_at_coarse_periods(dt: float) -> None:
    # the stiff predictor (K - A_m = 3008 1/s) is exact: no explicit-Euler blow-up at 1 ms.
    # gives 1.0028 (1 ms) down to 0.970 (0.1 ms) of the continuous-time bound (sup
    # |eta_tilde_j| = sigma = 0.5 at the start, so the bound is 1/3008 rad/s); bound 1.005x
    lr = _linear_run(1e6, np.zeros(4), np.full(4, 0.5), dt=dt, n=int(2 / dt))
    assert np.isfinite(lr.worst)
    assert lr.predictor_bound() == pytest.approx(1.0 / (K_GAIN - A_M), rel=1e-12)
    assert 0.95 * lr.predictor_bound() <= lr.worst <= 1.005 * lr.predictor_bound()


# --------------------------------------------------------------------------- closed loop

NOMINAL = ["mrac_pd_io", "mrac_pd_fo", "l1_ff_io", "l1_ff_fo_adaptation", "l1_ff_fo_filter"]


#: The FO variants' nominal runs are in the slow step: their laws' FO elements are checked
#: against their IO twins by test_fo_variant_differs_and_tends_to_io below.
@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if "_fo" in n else n for n in NOMINAL]
)
def test_controller_stabilizes_its_nominal_scenario(name: str) -> None:
    res = run(name, duration=2.0)
    assert res.status == "completed", res.message
    m = res.metrics()
    sig = res.signals
    _, needed = needed_torque(res)
    if name.startswith("l1"):
        # The feed-forward is Pinocchio's inverse dynamics along q_d (the recorded 1 ms rows
        # are the nodes of its 1 ms grid): gives 7e-17 N m
        np.testing.assert_allclose(sig["tau_ff"], needed, rtol=0.0, atol=1e-9)
        # gives 0.9996 x max |needed| (the adaptive and A_m r terms add 0.09 N m); 1e-3
        assert m["max_torque_nm"] == pytest.approx(np.abs(needed).max(), rel=1e-3)
        # gives 0.0733 (IO), 0.0667 (FO adaptation), 0.0709 mm (FO filter); bound 0.11 mm
        # (1.5x): the feed-forward scaled by 0.9 gives 0.267 mm, of the wrong sign 5.4 mm.
        # (The adaptation switched off, gamma = 1, gives 0.089 mm: the nominal case barely
        # needs it; the payload test below is the one that fails without it.)
        assert m["max_error_cartesian_mm"] < 0.11
        # projection: the estimates stay in Omega_1 (gives ||theta_hat|| ~ 2e-3, radius 31.5)
        assert np.abs(sig["theta_hat"]).max() <= 30 * math.sqrt(1.1)
        assert np.all(np.isfinite(sig["r_tilde"]))
    else:
        # gives 1.026 (IO), 1.031 (FO) x max |needed| (no feed-forward: the PD and the
        # adaptive terms catch up with the start); bound 5 % (1.6x)
        assert m["max_torque_nm"] == pytest.approx(np.abs(needed).max(), rel=0.05)
        # Against q_d the reference model's lag (~5 ms) dominates: the error is the lag's,
        # ||FK(q_m) - X_d|| (5.63 mm), within the tracking error of q_m. gives 5.461 (IO),
        # 5.569 mm (FO), 0.165 and 0.057 mm from it; bound 0.25 mm (1.5x)
        X_m = kinematics.fk(sig["q_m"], guess=res.X_d)
        lag = 1e3 * np.linalg.norm(X_m - res.X_d, axis=1).max()
        assert m["max_error_cartesian_mm"] == pytest.approx(lag, abs=0.25)
        # against q_m: gives 0.178 (IO), 0.170 deg (FO) RMS; bound 0.26 deg (1.5x); the
        # adaptation switched off (gamma1 = gamma2 = 1) gives 0.337 deg
        assert m["rmse_joint_vs_qm_deg"] < 0.26
    # no divergence: the error in the last 0.5 s stays of the order of the earlier errors;
    # gives 0.99 (MRAC), 1.33-1.35 (L1: the last moves are faster ones); bound 2 (1.5x)
    err = np.linalg.norm(res.X - res.X_d, axis=1)
    late = res.t > res.t[-1] - 0.5
    assert err[late].max() <= 2.0 * err[~late].max()


@pytest.mark.parametrize("name", ["mrac_pd_io_payload", "l1_ff_io_payload"])
def test_controller_rejects_the_payload(name: str) -> None:
    # MRAC: 2 kg added at 2 s (a move); L1 trajectory: added at 2.8 s (a move), dwell 3-4 s
    res = run(name, duration=4.0)
    assert res.status == "completed", res.message
    assert len(res.payload_events) >= 1 and res.payload.max() == 2.0
    _, needed = needed_torque(res)
    # gives 1.098 (MRAC), 1.056 (L1) x max |needed| with the payload; bound 15 % (1.5x)
    assert res.metrics()["max_torque_nm"] == pytest.approx(np.abs(needed).max(), rel=0.15)
    if name.startswith("l1"):
        err = np.linalg.norm(res.X - res.X_d, axis=1)
        after = res.t > 2.8
        # gives 1.270 mm; bound 1.9 mm (1.5x); gamma = 1e5 gives 3.2 mm, no adaptation 4.3 mm
        assert err[after].max() < 1.9e-3
        # rejected during the dwell: gives 0.0048 x the peak (6.2 um); bound 0.0075 (1.5x);
        # gamma = 1e5 gives 0.11, no adaptation 0.64
        assert err[res.t > 3.9].max() < 0.0075 * err[after].max()
    else:
        # RMS against q_m with the payload on (2-4 s): gives 0.456 deg (0.178 before it);
        # bound 0.68 deg (1.5x); the adaptation switched off gives 0.741 deg
        assert res.metrics(window=(2.0, 4.0))["rmse_joint_vs_qm_deg"] < 0.68
        # gives 0.527 deg at worst (its quasi-static share J^T m g / kp: 0.365 deg); 0.8 deg
        e_m = np.degrees(np.abs(res.q - res.signals["q_m"])).max()
        assert e_m < 0.8


#: Duration of the FO-limit runs, s.
FO_LIMIT_S = 0.5


def _deviation(ref: Any, name: str, key: str, values: list[float], **base: Any) -> list[float]:
    """RMS of ``q - ref.q`` (rad) over FO_LIMIT_S runs of ``name``, ``key`` at each value."""
    out = []
    for v in values:
        r = run(name, duration=FO_LIMIT_S, **{**base, key: v})
        out.append(float(np.sqrt(np.mean((r.q - ref.q) ** 2))))
    return out


@pytest.mark.parametrize(
    "name, key, beta, d0, ratios, y1_rel",
    [
        # d(beta) at y = 0.1 dB (rad), d(0.97)/d(beta), d(0.995)/d(0.97), |d_y1 / d - 1|,
        # measured over 0.5 s on the RK4 stepping (over 1 s: 1.907e-4, 7.729e-6, 3.826e-6
        # rad, ratios 0.164/0.162, 0.164/0.197, 0.077/0.306, y1_rel 4.2e-4, 6.8e-4, 0.020)
        ("mrac_pd_io", "order", 0.8, 1.764e-4, (0.152, 0.139), 1.0e-3),
        ("l1_ff_io", "adaptation_order", 0.75, 6.796e-6, (0.166, 0.195), 5.4e-4),
        ("l1_ff_io", "filter_order", 0.55, 3.437e-6, (0.077, 0.302), 0.019),
    ],
    ids=["mrac_order", "l1_adaptation_order", "l1_filter_order"],
)
def test_fo_variant_differs_and_tends_to_io(
    name: str, key: str, beta: float, d0: float, ratios: tuple[float, float], y1_rel: float
) -> None:
    """RMS joint-trajectory difference from the integer-order twin for beta -> 1.

    Charef's approximation keeps a ripple of +-y dB around the fractional operator whatever
    beta, so with the scenarios' y = 1 dB the FO variant tends to its twin only down to that
    ripple (about 10-20 % of the beta = 0.8 effect); a finer y = 0.1 dB shows the limit itself.
    To first order d is proportional to 1 - beta: the ratios would be 0.15, 0.167 (MRAC),
    0.12, 0.167 (L1 adaptation), 0.067, 0.167 (L1 filter); the values given are measured.
    """
    ref = run(name, duration=FO_LIMIT_S)
    d = _deviation(ref, name, key, [beta, 0.97, 0.995], y_db=0.1)
    # differs: gives d0; bound d0 / 1.5 (the effect of the FO element is there, at its size)
    assert d0 / 1.5 < d[0] < 1.5 * d0
    assert d[1] < 1.5 * ratios[0] * d[0]  # gives ratios[0]; bound 1.5x
    assert d[2] < 1.5 * ratios[1] * d[1]  # gives ratios[1]; bound 1.5x
    d_y1 = _deviation(ref, name, key, [beta])  # the scenarios' approximation gives the same effect
    assert d_y1[0] == pytest.approx(d[0], rel=1.5 * y1_rel)  # gives y1_rel; bound 1.5x


def test_mrac_signals_and_reference_model() -> None:
    res = run("mrac_pd_io", duration=1.5, overrides={"simulation.record_every": 1})
    sig = res.signals
    for k in ("tau_pd", "tau_ff", "tau_adaptive", "theta1", "theta2", "q_m", "q_m_dot"):
        assert sig[k].shape == (len(res.t), 4)
    # torque split adds up (gives 0 exactly)
    np.testing.assert_array_equal(sig["tau_pd"] + sig["tau_adaptive"], res.torque_cmd)
    # q_m is the continuous reference model driven by q_d with a first-order hold (the
    # discretization is exact): gives 1.3e-15 rad from lsim; bound 1e-12 rad. A damping of
    # 0.70 instead of 1/sqrt(2) is 1.5e-4 rad off, a zero-order hold ~1e-4 rad.
    assert np.abs(sig["q_m"][0] - res.q_d[0]).max() == 0.0
    np.testing.assert_allclose(sig["q_m"], reference_model(res), rtol=0.0, atol=1e-12)


def foh_step_response(t: FloatArray, h: float, omega0: float, delta: float) -> FloatArray:
    """Closed form: omega0^2 / (s^2 + 2 delta omega0 s + omega0^2) driven by a unit step
    reached linearly over [0, h] (a first-order hold of samples 0, 1, 1, ...): (R(t) -
    R(t - h)) / h with R the unit-ramp response (underdamped, delta < 1)."""
    wd = omega0 * math.sqrt(1.0 - delta * delta)

    def ramp(tt: FloatArray) -> FloatArray:
        tp = np.maximum(tt, 0.0)
        decay = np.exp(-delta * omega0 * tp)
        osc = (2 * delta / omega0) * np.cos(wd * tp) + ((2 * delta**2 - 1) / wd) * np.sin(wd * tp)
        return np.where(tt > 0, tp - 2 * delta / omega0 + decay * osc, 0.0)

    return (ramp(t) - ramp(t - h)) / h


def test_reference_model_step_response() -> None:
    """omega_0 = 282.84, delta = 1/sqrt(2): 10-90 % rise 7.6 ms, overshoot 4.32 % (errata)."""
    c = MracPD()
    dt = 1e-5
    n = 4000
    t = dt * np.arange(n, dtype=np.float64)
    q = np.zeros((n, 4))
    q[1:] = 1.0  # a step command
    z = np.zeros((n, 4))
    traj = Trajectory(t, z, z, z, q, z, z, np.zeros((2, 4)), 1.0)
    c.reset(ctl.ControlContext(trajectory=traj, dt=dt))
    y = np.empty(n)
    for k in range(n):
        c(k * dt, np.zeros(4), np.zeros(4))
        y[k] = c.signals()["q_m"][0]
    omega0, delta = 282.84, 1.0 / math.sqrt(2.0)
    # gives 5.8e-14 from the closed form; bound 1e-12
    np.testing.assert_allclose(y, foh_step_response(t, dt, omega0, delta), rtol=0.0, atol=1e-12)
    # the thesis' figures, from the exact formulas: overshoot exp(-pi delta / sqrt(1 -
    # delta^2)) = exp(-pi) (gives 3e-8 from it: the peak seen on the 10 us grid; bound 1e-6)
    assert y.max() - 1.0 == pytest.approx(math.exp(-math.pi), abs=1e-6)
    assert y.max() - 1.0 == pytest.approx(0.0432, abs=5e-5)  # the thesis' 4.32 %
    # rise: the crossings of the continuous step response (7.5945 ms); gives 7.59 ms on the
    # grid, 4.5e-6 s from it; bound one sample
    wd = omega0 * math.sqrt(1.0 - delta * delta)

    def step(tt: float) -> float:
        c, s = math.cos(wd * tt), math.sin(wd * tt)
        return 1.0 - math.exp(-delta * omega0 * tt) * (c + delta * omega0 / wd * s)

    first_peak = math.pi / wd
    exact = brentq(lambda tt: step(tt) - 0.9, 0.0, first_peak)
    exact -= brentq(lambda tt: step(tt) - 0.1, 0.0, first_peak)
    rise = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    assert rise == pytest.approx(exact, abs=dt)
    # and the thesis' rounded figures (half a unit of their last digit)
    assert rise == pytest.approx(0.0076, abs=5e-5)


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
def test_parameter_validation(name: str, params: dict[str, Any], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        ctl.create(name, params)


def _init_defaults(cls: type[ctl.Controller]) -> dict[str, Any]:
    """The keyword defaults of ``cls.__init__`` in signature order, read independently."""
    params = list(inspect.signature(cls.__init__).parameters.values())[1:]
    return {p.name: p.default for p in params if p.default is not inspect.Parameter.empty}


@pytest.mark.parametrize("name", sorted(ctl.REGISTRY))
def test_parameters_are_the_init_defaults(name: str) -> None:
    """PARAMETERS (what a scenario may set, and the defaults tuning and the reports read)
    is the __init__ signature's keyword defaults, in order: written once."""
    cls = ctl.REGISTRY[name]
    assert "PARAMETERS" in cls.__dict__  # derived on the class itself
    defaults = _init_defaults(cls)
    assert list(cls.PARAMETERS) == list(defaults)
    for key, value in defaults.items():
        assert cls.PARAMETERS[key] is value
    # the unknown-parameter message lists them in that order
    with pytest.raises(ScenarioError, match="expected: " + ", ".join(defaults) + r"\)"):
        ctl.create(name, {"no_such_parameter": 1.0})


def test_parameters_that_disagree_with_init_are_refused() -> None:
    """A class that still declares PARAMETERS registers only when they are the defaults of
    its __init__; a class without its own __init__ declares them (the base __init__ stores
    each as an attribute)."""

    def law(k, t, q, q_dot, tau, p, s, tab, sig):  # type: ignore[no-untyped-def]
        pass

    def controller(parameters: dict[str, Any] | None, init: Any = None) -> type:
        body: dict[str, Any] = {"law": staticmethod(law)}
        if parameters is not None:
            body["PARAMETERS"] = parameters
        if init is not None:
            body["__init__"] = init
        return type("Declared", (ctl.Controller,), body)

    def init(self: Any, kp: float = 600.0, kd: float = 4.0) -> None:
        self.kp, self.kd = kp, kd

    def init_required(self: Any, kp: float, kd: float = 4.0) -> None:
        pass

    try:
        derived = ctl.register("declared_a")(controller(None, init))
        assert derived.PARAMETERS == {"kp": 600.0, "kd": 4.0}
        same = ctl.register("declared_b")(controller({"kp": 600.0, "kd": 4.0}, init))
        assert same.PARAMETERS == {"kp": 600.0, "kd": 4.0}
        plain = ctl.register("declared_c")(controller({"kp": 1.0}))  # the base __init__
        assert ctl.create("declared_c", {"kp": 2.0}).kp == 2.0  # type: ignore[attr-defined]
        assert plain.PARAMETERS == {"kp": 1.0}
        for wrong in ({"kp": 600.0, "kd": 5.0}, {"kd": 4.0, "kp": 600.0}, {"kp": 600.0}):
            with pytest.raises(ControllerDefinitionError, match="disagree with the defaults"):
                ctl.register("declared_d")(controller(wrong, init))
        with pytest.raises(ControllerDefinitionError, match="kp without a default"):
            ctl.register("declared_e")(controller(None, init_required))
        assert "declared_d" not in ctl.REGISTRY and "declared_e" not in ctl.REGISTRY
    finally:
        for n in ("declared_a", "declared_b", "declared_c"):
            ctl.REGISTRY.pop(n, None)


def test_scenario_with_bad_controller_parameters_is_rejected(tmp_path: Path) -> None:
    good = (SCEN / "l1_ff_io.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(good.replace("a_m = -8.0", "a_m = 8.0"))
    with pytest.raises(ParameterError, match="Hurwitz"):
        simulation.simulate(scenario.load(bad))
    bad.write_text(good.replace("a_m = -8.0", "a_mm = -8.0"))
    with pytest.raises(ScenarioError, match="a_mm"):
        simulation.simulate(scenario.load(bad))


def test_general_filter_equals_first_order() -> None:
    """C(s) given as num/den = the default 50/(s + 50)."""
    ca = l1_on_zero_trajectory(1e-3)
    cb = l1_on_zero_trajectory(1e-3, filter_num=[50.0], filter_den=[1.0, 50.0])
    rng = np.random.default_rng(1)
    for _ in range(500):
        r = rng.normal(size=4) * 1e-2
        assert np.allclose(ca.core_step(r), cb.core_step(r), rtol=1e-9, atol=1e-12)


def test_every_thesis_scenario_loads() -> None:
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
def test_gains_that_are_not_numbers_are_refused(name: str, value: object) -> None:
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
def test_mrac_vector_parameters_are_validated(params: dict[str, Any], match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        ctl.create("mrac_pd", params)


LAW_VARIANTS = [
    (MracPD, {}, {"MRAC_FRACTIONAL_ADAPTATION": False}),
    (MracPD, {"order": 0.6}, {"MRAC_FRACTIONAL_ADAPTATION": True}),
    (
        L1FeedForward,
        {},
        dict.fromkeys(
            ("L1_FRACTIONAL_ADAPTATION", "L1_RATIONAL_FILTER", "L1_FRACTIONAL_FILTER"), False
        ),
    ),
    (
        L1FeedForward,
        {"adaptation_order": 0.7, "filter_order": 0.5},
        {
            "L1_FRACTIONAL_ADAPTATION": True,
            "L1_RATIONAL_FILTER": False,
            "L1_FRACTIONAL_FILTER": True,
        },
    ),
    (
        L1FeedForward,
        {"filter_num": [2500.0], "filter_den": [1.0, 70.0, 2500.0]},
        {
            "L1_FRACTIONAL_ADAPTATION": False,
            "L1_RATIONAL_FILTER": True,
            "L1_FRACTIONAL_FILTER": False,
        },
    ),
]


@pytest.mark.parametrize(
    ("cls", "params", "expected"),
    LAW_VARIANTS,
    ids=["mrac_io", "mrac_fo", "l1_io", "l1_fo", "l1_rational"],
)
def test_law_constants_state_what_the_arrays_decide(
    cls: type[ctl.Controller], params: dict[str, Any], expected: dict[str, bool]
) -> None:
    """Each variant's compile-time constants are the branches its arrays take; its law with
    them bound (the branches they rule out removed) gives the unbound law's torques and
    signals over 200 ticks of a moving trajectory, bit for bit (interpreted, both)."""
    from veloce_mj.jit import specialize

    dt, n = 1e-3, 201
    t = dt * np.arange(n, dtype=np.float64)
    wave = 0.05 * np.sin(2 * np.pi * 2.0 * t)[:, None] * np.ones(4)
    traj = Trajectory(t, wave, 0 * wave, 0 * wave, wave, 0 * wave, 0 * wave, wave, 1.0)
    runs = []
    for bound in (False, True):
        c = cls(**params)
        c.reset(ctl.ControlContext(trajectory=traj, dt=dt, feedforward=np.zeros((n, 4))))
        assert c.law_constants() == expected
        law = specialize(type(c).law, **c.law_constants()) if bound else type(c).law
        tau, rows = np.zeros(4), []
        for k in range(n - 1):
            q = wave[k] + 0.01 * np.cos(7.0 * k * dt)
            law(k, k * dt, q, np.full(4, 0.02), tau, c.p, c.s, c.tab, c.sig)
            rows.append(np.concatenate([tau, *c.signals().values()]))
        runs.append(np.array(rows))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert np.all(np.isfinite(runs[0])) and np.any(runs[0] != 0.0)
    from veloce_mj.engine.loop import loop_function
    from veloce_mj.jit import HAVE_NUMBA

    if HAVE_NUMBA:  # the compiled loop binds them in its law (nothing compiled here)
        loop = loop_function(type(c).law, True, None, c.law_constants())
        law_globals = loop.py_func.__globals__["law"].py_func.__globals__
        if cls is L1FeedForward:  # read by its core step (a callee) and what that calls
            law_globals = law_globals["l1_core_step"].py_func.__globals__
        assert {k: law_globals[k] for k in expected} == expected
