"""Metrics (appendix 7, eqs 22-25; eq 5.8) against hand-computed values on synthetic signals.

Tolerances: piecewise-linear integrands are integrated exactly by the trapezoidal rule, so
those checks use rel = 1e-12. Curved integrands (t^2, |sin|) use the trapezoidal error bound
(t2 - t1) h^2 max|f''| / 12, stated at each check.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from veloce_mj import metrics
from veloce_mj.errors import ParameterError


def test_constant_signal_closed_form():
    t = np.linspace(0.0, 4.0, 401)
    e = np.full((t.size, 2), [3.0, 4.0])  # Euclidean norm 5
    assert metrics.iae(t, e) == pytest.approx(5.0 * 4.0, rel=1e-12)
    assert metrics.itae(t, e) == pytest.approx(5.0 * 4.0**2 / 2.0, rel=1e-12)
    assert metrics.rmse(t, e) == pytest.approx(5.0, rel=1e-12)
    np.testing.assert_allclose(metrics.rmse_per_component(t, e), [3.0, 4.0], rtol=1e-12)
    assert metrics.max_error(t, e) == pytest.approx(5.0, rel=1e-12)


def test_ramp_signal_closed_form():
    T, a = 2.0, 0.5
    t = np.linspace(0.0, T, 2001)
    h = t[1] - t[0]
    e = a * t  # one component; also negative values must count by magnitude
    assert metrics.iae(t, -e) == pytest.approx(a * T**2 / 2.0, rel=1e-12)  # linear: exact
    # ITAE integrand a t^2: trapezoidal error = T h^2 (2a) / 12 exactly for a quadratic.
    exact = a * T**3 / 3.0
    assert metrics.itae(t, e) == pytest.approx(exact + T * h**2 * 2 * a / 12.0, rel=1e-10)
    assert abs(metrics.itae(t, e) - exact) <= T * h**2 * 2 * a / 12.0 * (1 + 1e-6)
    # RMSE of a ramp: sample mean of (a t_k)^2 = a^2 h^2 (n-1)(2n-1)/6 / n ... closed form
    n = t.size
    ms = a**2 * h**2 * (n - 1) * (2 * n - 1) / 6.0
    assert metrics.rmse(t, e) == pytest.approx(math.sqrt(ms), rel=1e-12)
    # and it tends to the continuous value a T / sqrt(3)
    assert metrics.rmse(t, e) == pytest.approx(a * T / math.sqrt(3.0), rel=1e-3)


def test_sine_closed_form():
    A, w, m = 2.0, 2.0 * math.pi, 3  # 3 periods = 6 half periods on [0, 3] s
    t = np.linspace(0.0, m * 2 * math.pi / w, 30001)
    h = t[1] - t[0]
    e = A * np.sin(w * t)
    # int |A sin(w t)| over m periods = 4 A m / w; ITAE over 2m half periods = A (2m)^2 pi / w^2
    # |f''| <= A w^2 (ITAE: <= A w^2 t2 + 2 A w); corners of |sin| at zeros add O(h^2) too.
    tol_iae = 3.0 * h**2 * A * w**2 / 12.0 * 4  # generous factor 4 for the 2m corners
    assert metrics.iae(t, e) == pytest.approx(4 * A * m / w, abs=tol_iae)
    tol_itae = 3.0 * h**2 * (A * w**2 * 3.0 + 2 * A * w) / 12.0 * 4
    assert metrics.itae(t, e) == pytest.approx(A * (2 * m) ** 2 * math.pi / w**2, abs=tol_itae)
    # RMSE of a sine sampled over whole periods: A / sqrt(2) up to one end sample (1/n)
    assert metrics.rmse(t, e) == pytest.approx(A / math.sqrt(2.0), rel=1e-4)


def test_window_between_samples_is_exact_for_linear_integrand():
    t = np.linspace(0.0, 10.0, 101)  # h = 0.1
    e = 3.0 * t
    t1, t2 = 2.05, 6.03  # not on samples: integrand interpolated at the boundaries
    assert metrics.iae(t, e, (t1, t2)) == pytest.approx(1.5 * (t2**2 - t1**2), rel=1e-12)
    # ITAE uses the absolute time t (not t - t1): int t * 3 t dt = t^3 |_{t1}^{t2}
    const = np.ones_like(t)
    assert metrics.itae(t, const, (2.0, 6.0)) == pytest.approx((36.0 - 4.0) / 2.0, rel=1e-12)
    # RMSE over the samples inside [2, 6]: t = 2.0 ... 6.0
    inside = t[(t >= 2.0) & (t <= 6.0)]
    assert metrics.rmse(t, e, (2.0, 6.0)) == pytest.approx(
        math.sqrt(np.mean((3 * inside) ** 2)), rel=1e-12
    )


def test_tracking_metrics_units_and_keys():
    t = np.linspace(0.0, 2.0, 201)
    n = t.size
    q = np.zeros((n, 4))
    q_d = np.zeros((n, 4))
    q_d[:, 0] = math.radians(0.5)  # 0.5 deg error on q1
    X = np.zeros((n, 4))
    X_d = np.zeros((n, 4))
    X_d[:, 0] = 0.003  # 3 mm on x
    X_d[:, 3] = -0.004  # 4 mm on s
    torque = np.zeros((n, 4))
    torque[:, 1] = 2.0
    torque[t >= 1.0, 2] = -127.0
    r = metrics.tracking_metrics(t, q, q_d, X, X_d, torque)
    assert r["iae_joint_deg_s"] == pytest.approx(1.0, rel=1e-12)
    assert r["itae_joint_deg_s2"] == pytest.approx(0.5 * 2.0**2 / 2, rel=1e-12)
    assert r["rmse_joint_deg"] == pytest.approx(0.5, rel=1e-12)
    assert r["rmse_q1_deg"] == pytest.approx(0.5, rel=1e-12)
    assert r["rmse_q2_deg"] == 0.0
    assert r["iae_cartesian_mm_s"] == pytest.approx(10.0, rel=1e-12)
    assert r["itae_cartesian_mm_s2"] == pytest.approx(10.0, rel=1e-12)
    assert r["rmse_cartesian_mm"] == pytest.approx(5.0, rel=1e-12)
    assert r["max_error_cartesian_mm"] == pytest.approx(5.0, rel=1e-12)
    assert r["rmse_x_mm"] == pytest.approx(3.0, rel=1e-12)
    assert r["rmse_s_mm"] == pytest.approx(4.0, rel=1e-12)
    assert r["rmse_y_mm"] == 0.0 and r["rmse_z_mm"] == 0.0
    assert r["max_torque_nm"] == pytest.approx(127.0)
    # |Gamma| = 2 on [0, 1), sqrt(2^2 + 127^2) from 1 s; trapezoid exact except the jump cell
    h = t[1] - t[0]
    big = math.hypot(2.0, 127.0)
    assert r["iau_nm_s"] == pytest.approx(2.0 * 1.0 + big * 1.0 + (big - 2.0) * h / 2, rel=1e-12)
    assert all(isinstance(v, float) for v in r.values())
    for key in (
        "iae_joint_deg_s",
        "itae_joint_deg_s2",
        "rmse_joint_deg",
        "iae_cartesian_mm_s",
        "itae_cartesian_mm_s2",
        "rmse_cartesian_mm",
        "max_error_cartesian_mm",
        "iau_nm_s",
        "max_torque_nm",
        "rmse_x_mm",
        "rmse_y_mm",
        "rmse_z_mm",
        "rmse_s_mm",
        "rmse_q1_deg",
        "rmse_q2_deg",
        "rmse_q3_deg",
        "rmse_q4_deg",
    ):
        assert key in r
    w = metrics.tracking_metrics(t, q, q_d, X, X_d, torque, window=(0.5, 1.5))
    assert w["iae_cartesian_mm_s"] == pytest.approx(5.0, rel=1e-12)
    assert (w["t1_s"], w["t2_s"]) == (0.5, 1.5)


def test_saturation_time_zero_order_hold():
    t = np.linspace(0.0, 1.0, 11)  # h = 0.1
    tau = np.zeros((11, 4))
    tau[3:6, 2] = 127.0  # samples 3, 4, 5 -> [0.3, 0.6)
    tau[8, 0] = -130.0  # sample 8 -> [0.8, 0.9)
    tau[10, 1] = 127.0  # last sample: no interval after it
    assert metrics.saturation_time(t, tau, 127.0) == pytest.approx(0.4, abs=1e-12)
    assert metrics.saturation_time(t, tau, 127.0, window=(0.35, 1.0)) == pytest.approx(
        0.35, abs=1e-12
    )
    assert metrics.saturation_time(t, tau, 200.0) == 0.0
    assert metrics.saturation_time(t, tau, math.inf) == 0.0
    with pytest.raises(ParameterError):
        metrics.saturation_time(t, tau, 0.0)


def test_pso_cost_constant_and_weights():
    t = np.linspace(0.0, 10.0, 1001)
    e = np.full((t.size, 4), 0.5e-3)  # |e| = 1e-3 rad
    tau = np.full((t.size, 4), 1.5)  # |Gamma| = 3 N m
    J = metrics.pso_cost(t, e, tau)
    assert J == pytest.approx(10.0 * (1e-3 + 0.02 * 3.0), rel=1e-12)
    assert metrics.pso_cost(t, e, tau, alpha1=2.0, alpha2=0.0) == pytest.approx(0.02, rel=1e-12)


@pytest.mark.parametrize(
    "call",
    [
        lambda: metrics.iae([0.0, 1.0, 1.0], [1, 2, 3]),  # not increasing
        lambda: metrics.iae([0.0, 1.0], [1.0, 2.0, 3.0]),  # length mismatch
        lambda: metrics.iae([0.0, 1.0], [1.0, np.nan]),  # non-finite
        lambda: metrics.iae([0.0, 1.0], [1.0, 2.0], window=(0.5, 2.0)),  # outside record
        lambda: metrics.iae([0.0, 1.0], [1.0, 2.0], window=(0.7, 0.2)),  # t1 >= t2
        lambda: metrics.rmse([0.0, 1.0], [1.0, 2.0], window=(0.2, 0.7)),  # no sample inside
    ],
)
def test_bad_inputs_raise_parameter_error(call):
    with pytest.raises(ParameterError):
        call()
