"""The analytical ODE plant's kernels (veloce_mj.plant.ode) against independent references."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from veloce_mj.dynamics.analytical import AnalyticalDynamics
from veloce_mj.jit import HAVE_NUMBA, compiled
from veloce_mj.plant import ode as op
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS

X0 = np.array([0.02, -0.03, -0.6, 0.01])


def state_at(X, q_dot):
    return op.ode_state(kinematics.ik(X), q_dot, X)


def test_solve4_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.normal(size=(4, 4))
        b = rng.normal(size=4)
        x, work = np.zeros(4), np.zeros((4, 4))
        assert op.solve4(A, b, x, work)
        np.testing.assert_allclose(x, np.linalg.solve(A, b), rtol=1e-10, atol=1e-12)
    assert not op.solve4(np.zeros((4, 4)), b, x, work)


def test_forward_kinematics_recovers_the_pose_from_a_guess():
    """Newton from a 5 mm-off guess returns the pose whose IK gave q (to 1e-12 m)."""
    st = state_at(X0, np.zeros(4))
    st.X[:] = X0 + 0.005
    assert op.forward_kinematics(
        st.qpos[:4], st.X, op.ode_model(DEFAULT_PARAMS, "corrected", 1e-3), st
    )
    np.testing.assert_allclose(st.X, X0, atol=1e-12)


@pytest.mark.parametrize("variant", ["corrected", "thesis"])
def test_acceleration_is_the_inverse_of_the_analytical_model(variant):
    """q_ddot solves M q_ddot = tau - C q_dot - G - tau_f with M, C, G from
    AnalyticalDynamics (numpy, separate code), tau_f = b q_dot + f_c sign(q_dot) for sliding
    joints; agreement to 1e-10 relative."""
    rng = np.random.default_rng(7)
    dyn = AnalyticalDynamics(variant)
    m = op.ode_model(DEFAULT_PARAMS, variant, 5e-4, viscous=0.1, coulomb=0.2)
    for _ in range(5):
        X = X0 + rng.uniform(-0.05, 0.05, 4) * [1, 1, 1, 0.2]
        q, q_dot, tau = kinematics.ik(X), rng.normal(size=4), rng.normal(size=4) * 5
        st = state_at(X, q_dot)
        st.mode[:] = np.sign(q_dot)  # every joint sliding (friction modes of a step)
        q_ddot = np.zeros(4)
        assert op.acceleration(q=q, q_dot=q_dot, tau=tau, X=st.X, m=m, st=st, q_ddot=q_ddot)
        friction = 0.1 * q_dot + 0.2 * np.sign(q_dot)
        ref = np.linalg.solve(dyn.M(q), tau - dyn.coriolis(q, q_dot) - dyn.G(q) - friction)
        np.testing.assert_allclose(q_ddot, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())


def gravity_hold_run(h, n):
    """Free motion from rest holding the gravity torque minus 1 N m: a smooth trajectory."""
    dyn = AnalyticalDynamics("corrected")
    m = op.ode_model(DEFAULT_PARAMS, "corrected", h)
    st = state_at(X0, np.zeros(4))
    st.ctrl[:] = dyn.G(st.qpos[:4]) - np.array([1.0, -0.5, 0.3, 0.8])
    op.publish_pose(st)
    for _ in range(n):
        op.rk4_step(m, st)
    return st


def test_rk4_is_fourth_order():
    """Halving h divides the error at t = 0.02 s by ~16 (RK4's order; bound 12-20)."""
    ref = gravity_hold_run(1e-4 / 4, 800).qpos[:4]
    e1 = np.abs(gravity_hold_run(1e-3, 20).qpos[:4] - ref).max()
    e2 = np.abs(gravity_hold_run(5e-4, 40).qpos[:4] - ref).max()
    assert 12 < e1 / e2 < 20, (e1, e2)


def test_rk4_keeps_energy_balance_without_friction():
    """Power balance: with a held torque tau and no friction, the kinetic + potential energy
    gained equals the work tau . (q - q0) to RK4's accuracy (1e-9 J at h = 0.25 ms)."""
    dyn = AnalyticalDynamics("corrected")
    h, n = 2.5e-4, 80
    st = gravity_hold_run(h, n)
    q0 = kinematics.ik(X0)
    tau = dyn.G(q0) - np.array([1.0, -0.5, 0.3, 0.8])
    q, q_dot = st.qpos[:4].copy(), st.qvel.copy()
    kinetic = 0.5 * q_dot @ dyn.M(q) @ q_dot
    # potential energy of the analytical model: V with dV/dq = G, integrated along the path
    path = np.linspace(0, 1, 401)[:, None] * (q - q0) + q0
    G = dyn.gravity_batch(path)
    V = simpson(G @ (q - q0), dx=1 / 400)
    work = tau @ (q - q0)
    assert abs(kinetic + V - work) < 1e-9 * max(1.0, abs(work)) + 1e-9


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
@pytest.mark.parametrize("name", ["rk4_step", "stick_slip_step"])
def test_compiled_step_equals_interpreted_bit_for_bit(name):
    """Both physics steps of the analytical plant, with friction and cogging on (exact
    equality): what the whole-run check with every effect (a long test) relies on."""
    m = op.ode_model(
        DEFAULT_PARAMS,
        "corrected",
        5e-4,
        viscous=0.1,
        coulomb=0.2,
        cogging=0.05,
        cogging_periods=12,
    )
    q_dot = np.array([0.3, 0.0, -0.2, 0.0])  # two joints at rest: stuck, then released
    a, b = state_at(X0, q_dot), state_at(X0, q_dot)
    a.ctrl[:] = b.ctrl[:] = [1.0, 2.0, -1.0, 0.1]
    reference = getattr(op, name)
    step = compiled(reference)
    stuck_steps = 0
    for _ in range(50):
        reference(m, a)
        step(m, b)
        stuck_steps += int((a.qvel == 0.0).any())
    for field in ("qpos", "qvel", "X", "site_xpos", "time", "mode"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    if name == "stick_slip_step":
        assert 0 < stuck_steps < 50, stuck_steps  # the sticking and the release both ran


def test_reduced_derivative_inverts_pinocchio_inverse_dynamics():
    """The reduced plant's q_ddot, fed back to PinocchioDynamics.inverse (a separate rnea
    path), gives back the applied torque minus friction (1e-9 N m)."""
    from veloce_mj.dynamics.pinocchio_dynamics import PinocchioDynamics

    dyn = PinocchioDynamics()
    m = op.ode_model(DEFAULT_PARAMS, "corrected", 5e-4, viscous=0.1)
    q_dot, tau = np.array([0.3, -0.2, 0.1, 0.4]), np.array([3.0, -1.0, 2.0, 0.5])
    st = state_at(X0, q_dot)
    y, dy = np.stack([st.qpos[:4], st.qvel]), np.zeros((2, 4))
    assert op.reduced_derivative(dyn)(y=y, tau=tau, X=st.X.copy(), m=m, st=st, dy=dy)
    back = dyn.inverse(y[0], q_dot, dy[1])
    np.testing.assert_allclose(back, tau - 0.1 * q_dot, atol=1e-9)
