"""Computed torque and the nominal dynamics a compiled law can call
(veloce_mj.control.nominal_dynamics, veloce_mj.dynamics.analytical_kernels), against the
numpy model, the inverse dynamics by virtual work, and the closed-form error dynamics."""

from __future__ import annotations

import numpy as np
import pytest

import veloce_mj as vm
from veloce_mj.control import nominal_dynamics as nd
from veloce_mj.dynamics.analytical import AnalyticalDynamics
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.jit import HAVE_NUMBA, compiled
from veloce_mj.plant import ode as op
from veloce_mj_controllers.computed_torque import ComputedTorque

#: Measured offsets (rad, rad/s) around the trajectory: within the workspace, away from it.
OFFSET_Q = np.array([2e-3, -3e-3, 1e-3, 4e-3])
OFFSET_QD = np.array([0.2, -0.1, 0.3, -0.2])


def nominal_arrays(context):
    """Params and state tuples holding only the nominal-dynamics fields, as a law's."""
    from collections import namedtuple

    values = nd.values(context)
    P = namedtuple("P", [f.name for f in nd.PARAMS])
    S = namedtuple("S", [f.name for f in nd.STATE])
    p = P(**{f.name: np.array(values[f.name], dtype=float) for f in nd.PARAMS})
    s = S(**{f.name: np.array(values.get(f.name, np.zeros(f.shape)), dtype=float)
             for f in nd.STATE})  # fmt: skip
    return p, s


def test_nominal_terms_equal_M_and_C_q_dot_plus_G_of_the_numpy_model():
    """M(q) and C q_dot + G at measured states near the trajectory, from the kernel (warm
    started from the trajectory's first pose, 30-80 mm away) and from AnalyticalDynamics
    (numpy, separate code, its own forward kinematics): agreement to 1e-12 relative, the
    two paths' rounding (about 1e-15). Interpreted here; the compiled law equals the
    interpreted one bit for bit (the last test)."""
    ctx, _ = vm.context("pd_ff", controller=ComputedTorque(), duration=1.0)
    p, s = nominal_arrays(ctx)
    terms = nd.nominal_terms
    dyn = AnalyticalDynamics("corrected", ctx.params)
    for k in (0, 250, 500, 999):
        q = ctx.trajectory.q[k] + OFFSET_Q
        q_dot = ctx.trajectory.q_dot[k] + OFFSET_QD
        assert terms(q, q_dot, p, s)
        M = dyn.M(q)
        h = dyn.coriolis(q, q_dot) + dyn.G(q)
        np.testing.assert_allclose(s.dyn_M, M, rtol=0, atol=1e-12 * np.abs(M).max())
        np.testing.assert_allclose(s.dyn_h, h, rtol=0, atol=1e-12 * np.abs(h).max())


def test_a_pose_that_cannot_be_found_keeps_the_last_terms():
    """Forearms of 1 mm (no pose closes the chains): False, and the terms unchanged."""
    ctx, _ = vm.context("pd_ff", controller=ComputedTorque(), duration=0.1)
    p, s = nominal_arrays(ctx)
    assert nd.nominal_terms(ctx.trajectory.q[0], np.zeros(4), p, s)
    M, h = s.dyn_M.copy(), s.dyn_h.copy()
    p.dyn_geometry[2] = 1e-3  # forearm length l, m
    assert not nd.nominal_terms(ctx.trajectory.q[0], np.zeros(4), p, s)
    np.testing.assert_array_equal(s.dyn_M, M)
    np.testing.assert_array_equal(s.dyn_h, h)


def test_law_is_the_inverse_dynamics_of_the_commanded_acceleration():
    """Gamma = M v + C q_dot + G with v = q_ddot_d + K_d e_dot + K_p e, against the model's
    inverse dynamics by the virtual-work sum (eq. 2.18, a path separate from M, C, G):
    1e-12 relative. A wrong sign of e or a missing M would be off by order one."""
    kp, kd = np.array([3600.0, 2500.0, 4900.0, 1600.0]), np.array([120.0, 100.0, 140.0, 80.0])
    ctx, c = vm.context("pd_ff", controller=ComputedTorque(kp=kp, kd=kd), duration=1.0)
    traj = ctx.trajectory
    dyn = AnalyticalDynamics("corrected", ctx.params)
    for k in (10, 400, 800):
        q, q_dot = traj.q[k] + OFFSET_Q, traj.q_dot[k] + OFFSET_QD
        tau = c(traj.t[k], q, q_dot)
        v = traj.q_ddot[k] + kd * (traj.q_dot[k] - q_dot) + kp * (traj.q[k] - q)
        ref = dyn.inverse_batch(q[None], q_dot[None], v[None])[0]
        np.testing.assert_allclose(tau, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
        signals = c.signals()
        np.testing.assert_allclose(signals["v"], v, rtol=1e-13)
        assert signals["model_ok"][0] == 1.0


def test_error_decays_as_the_closed_form_on_the_exact_model():
    """On the analytical plant (the model itself, no friction), from an initial error e0,
    each joint's error follows e_ddot + K_d e_dot + K_p e = 0: with K_p = omega^2,
    K_d = 2 omega (critical damping), e(t) = e0 (1 + omega t) exp(-omega t), whatever the
    coupling. Control and physics at 0.1 ms (RK4, torque held over the tick); the held
    torque acts as a delay of half a tick, so the figure departs from the closed form by
    about omega dt / 2 = 0.3 % of e0: tolerance 1 % of e0. Omitting M, or the sign of e,
    gives errors of order e0."""
    omega, dt, n = 60.0, 1e-4, 1500
    ctx, c = vm.context(
        "pd_ff",
        controller=ComputedTorque(kp=omega**2, kd=2 * omega),
        duration=n * dt,
        overrides={"simulation.control_period": dt, "simulation.timestep": dt},
    )
    traj = ctx.trajectory
    e0 = np.array([4e-3, -3e-3, 2e-3, -5e-3])
    m = op.ode_model(ctx.params, "corrected", dt)
    st = op.ode_state(traj.q[0] - e0, traj.q_dot[0], traj.X[0])
    assert op.forward_kinematics(st.qpos[:4], st.X, m, st)
    step = compiled(op.rk4_step) if HAVE_NUMBA else op.rk4_step
    worst = 0.0
    for k in range(n):
        t = k * dt
        e = traj.q[k] - st.qpos[:4]
        closed = e0 * (1 + omega * t) * np.exp(-omega * t)
        worst = max(worst, float(np.max(np.abs(e - closed))))
        st.ctrl[:] = c(t, st.qpos[:4].copy(), st.qvel.copy())
        step(m, st)
    assert worst < 1e-2 * np.abs(e0).max(), worst


def test_shipped_scenario_runs_compiled_equal_to_interpreted():
    """The shipped scenario on the multibody plant: compiled equals interpreted bit for bit,
    and the tracking error stays below 0.2 mm over 0.2 s (the nominal model is the analytical
    one, whose lumped rods differ from the multibody plant's: the residual error is that
    mismatch through the 60 rad/s loop; a wrong sign or a missing M diverges)."""
    s = sc.load("computed_torque").with_overrides({"duration": 0.2})
    fast = simulate(s)
    ref = simulate(s.with_overrides({"simulation.fast_path": False}))
    np.testing.assert_array_equal(fast.torque, ref.torque)
    assert fast.status == "completed"
    assert fast.metrics()["rmse_cartesian_mm"] < 0.2


@pytest.mark.slow  # two cold compilations in a fresh process, then every index read
def test_the_shared_kernels_cache_only_types_any_process_can_read():
    """The kernels compiled once and called (forward kinematics, M and h, the 4x4 solve, the
    plant's steps, the drive's) keep one on-disk cache index over all their callers, in
    which numba pickles the argument types by reference. After the computed-torque law and
    the analytical plant have both compiled them, a process that has imported no controller
    reads every such index (a law's own tuple types, made at run time, once made it fail:
    "Can't get attribute 'ComputedTorque_params'"). The loop's indexes (``run_ticks``, one
    per law, the law's types inside) are the law's own and not read here."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    cache = Path(os.environ["VELOCE_CACHE_DIR"])  # the suite's own (tests/conftest.py)
    env = dict(os.environ)
    compile_both = (
        "import veloce_mj as vm\n"
        "vm.run('computed_torque', duration=0.01)\n"
        "vm.run('pd_ff', duration=0.01, plant={'model': 'analytical', 'dry_friction': 0.1})\n"
    )
    subprocess.run([sys.executable, "-c", compile_both], env=env, check=True, timeout=600)
    read_all = (
        "import pickle, sys, pathlib\n"
        "bad = []\n"
        "found = pathlib.Path(sys.argv[1]).rglob('*.nbi')\n"
        "paths = [p for p in found if 'run_ticks' not in p.name]\n"
        "for p in paths:\n"
        "    with open(p, 'rb') as f:\n"
        "        pickle.load(f)\n"
        "        try:\n"
        "            pickle.loads(f.read())\n"
        "        except Exception as exc:\n"
        "            bad.append(f'{p.name}: {exc}')\n"
        "assert 'veloce_mj_controllers' not in sys.modules\n"
        "print(len(paths), bad)\n"
        "sys.exit(1 if bad or not paths else 0)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", read_all, str(cache)], env=env, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr
    assert "forward_kinematics" in str(sorted(p.name for p in cache.rglob("*.nbi")))
