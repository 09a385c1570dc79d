"""Tests of the dynamics issue: three dynamic models, their comparison and the bound b.

Every test compares against a reference computed independently of the code under test, with
its tolerance stated in the test: MuJoCo vs Pinocchio (two engines), a simulated holding
torque, finite differences of the reduced mass matrix, a lumped-rod MuJoCo model for the
corrected analytical model, and numbers computed by hand from Table 2.1 for the thesis model.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
from helpers import workspace_poses
from helpers_core import velocity_maps

from veloce_mj.dynamics import (
    MODEL_NAMES,
    AnalyticalDynamics,
    PinocchioDynamics,
    make_dynamics,
)
from veloce_mj.dynamics.base import velocity_map
from veloce_mj.dynamics.mujoco_dynamics import MujocoDynamics
from veloce_mj.errors import ParameterError, VeloceError
from veloce_mj.robot import kinematics
from veloce_mj.robot.params import DEFAULT_PARAMS
from veloce_mj.trajectory import named_trajectory


@pytest.fixture(scope="module")
def models():
    return {name: make_dynamics(name) for name in MODEL_NAMES}


@pytest.fixture(scope="module")
def pin_dyn(models):
    return models["pinocchio"]


@pytest.fixture(scope="module")
def mj_dyn(models):
    return models["mujoco"]


def _poses(n, seed):
    X = workspace_poses(n, seed)
    return X, kinematics.ik(X)


def _rel_fro(A, B):
    return np.linalg.norm(A - B, axis=(-2, -1)) / np.linalg.norm(B, axis=(-2, -1))


def _mass_derivatives(dyn, q, h=1e-5):
    """dM/dq_k (n, 4, 4, 4) [.., k] by central differences of the reduced M (FK inside)."""
    n = len(q)
    shifts = np.concatenate(
        [q[:, None, :] + s * h * np.eye(4)[None] for s in (1.0, -1.0)], axis=1
    ).reshape(-1, 4)
    M = dyn.mass_batch(shifts).reshape(n, 2, 4, 4, 4)  # (n, sign, k, i, j)
    return np.moveaxis((M[:, 0] - M[:, 1]) / (2 * h), 1, -1)


def _christoffel_matrix(dM, q_dot):
    """C_ij = sum_k Gamma_ijk q_dot_k, Gamma_ijk = (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) / 2."""
    gamma = 0.5 * (dM + np.swapaxes(dM, -1, -2) - np.moveaxis(dM, -1, 1))
    return np.einsum("nijk,nk->nij", gamma, q_dot)


# ----------------------------------------------------------------------------- projection


def test_batched_configurations_match_kinematics_configuration(vm, pin_dyn):
    """The batched qpos equals veloce_mj.robot.kinematics.configuration pose by pose (1e-12)."""
    X, _ = _poses(5, 11)
    Q = pin_dyn.layout.configurations(X, DEFAULT_PARAMS, quaternion="wxyz")
    for k in range(len(X)):
        np.testing.assert_allclose(Q[k], vm.configuration(X[k]), atol=1e-12, rtol=0)


def test_constraint_jacobian_matches_pinocchio_getConstraintsJacobian(pin_dyn):
    """The anchor-frame world Jacobian is pin.getConstraintsJacobian rotated by the contact
    frame (R1^T J_world = J_local, 1e-12), and Phi spans its null space (1e-10)."""
    import pinocchio as pin

    X, _ = _poses(3, 12)
    Q = pin_dyn.configurations(X)
    Jw, _, _ = pin_dyn.constraint_jacobians(Q)
    m = pin_dyn.pin_model
    d = m.createData()
    cdatas = pin.StdVec_RigidConstraintData()
    for c in pin_dyn.constraint_models:
        cdatas.append(c.createData())
    pin.initConstraintDynamics(m, d, pin_dyn.constraint_models, cdatas)
    Phi, _ = velocity_map(Jw, pin_dyn.layout)
    for k in range(len(Q)):
        pin.computeJointJacobians(m, d, Q[k])
        for c, cd in zip(pin_dyn.constraint_models, cdatas, strict=True):
            c.calc(m, d, cd)
        J_local = pin.getConstraintsJacobian(m, d, pin_dyn.constraint_models, cdatas)
        for c in range(8):
            R1 = cdatas[c].oMc1.rotation
            np.testing.assert_allclose(
                J_local[3 * c : 3 * c + 3], R1.T @ Jw[k, 3 * c : 3 * c + 3], atol=1e-12, rtol=0
            )
            assert np.linalg.norm(cdatas[c].oMc1.translation - cdatas[c].oMc2.translation) < 1e-12
        assert np.abs(J_local @ Phi[k]).max() < 1e-10


def test_velocity_map_matches_analytical_jacobian(pin_dyn, mj_dyn):
    """Phi's plate rows equal the kinematic Jacobian J = J_x^-1 J_q (eq 2.8) and the plate does
    not rotate (1e-10), in both engines."""
    X, q = _poses(6, 13)
    J = kinematics.jacobian(X, q)
    layout = pin_dyn.layout
    rows = [*layout.slide_dof, layout.s_dof]
    ball = slice(layout.ball_dof, layout.ball_dof + 3)
    for dyn in (pin_dyn, mj_dyn):
        Phi = velocity_maps(pin_dyn, q, X)[0] if dyn is pin_dyn else _mujoco_phi(mj_dyn, X)
        np.testing.assert_allclose(Phi[:, rows, :], J, atol=1e-10, rtol=0)
        assert np.abs(Phi[:, ball, :]).max() < 1e-10
        alpha = Phi[:, layout.alpha_dof, :]
        np.testing.assert_allclose(alpha, DEFAULT_PARAMS.screw_ratio * J[:, 3, :], atol=1e-9)


def _mujoco_phi(mj_dyn, X):
    Q = mj_dyn.layout.configurations(X, DEFAULT_PARAMS)
    Jc = np.stack([mj_dyn._position(Qk)[0] for Qk in Q])
    return velocity_map(Jc, mj_dyn.layout)[0]


def test_constraint_drift_matches_finite_difference(pin_dyn):
    """Phi_dot q_dot from the classical accelerations vs a central difference of Phi(q(t)) q_dot
    along q(t) = q + t q_dot (h = 1e-6 s; agreement 1e-6 relative)."""
    X, q = _poses(4, 14)
    rng = np.random.default_rng(14)
    qd = rng.normal(size=(4, 4))
    h = 1e-6
    Phi, Q = velocity_maps(pin_dyn, q, X)
    Jc, _, _ = pin_dyn.constraint_jacobians(Q)
    _, P = velocity_map(Jc, pin_dyn.layout)
    V = np.einsum("nvi,ni->nv", Phi, qd)
    zero = np.zeros(pin_dyn.pin_model.nv)
    a0 = np.stack([pin_dyn.with_drift(pin_dyn.pin_data, Q[k], V[k], zero, P[k]) for k in range(4)])
    Pp, _ = velocity_maps(pin_dyn, q + h * qd)
    Pm, _ = velocity_maps(pin_dyn, q - h * qd)
    ref = np.einsum("nvi,ni->nv", (Pp - Pm) / (2 * h), qd)
    assert np.abs(a0 - ref).max() < 1e-6 * np.abs(ref).max()


# ----------------------------------------------------------------------------- issue tests


def test_pinocchio_vs_mujoco_mass_matrix_50_random_poses(pin_dyn, mj_dyn):
    """Reduced M, Pinocchio vs MuJoCo, 50 random reachable poses: relative Frobenius < 1e-8."""
    X, q = _poses(50, 1)
    Mp = pin_dyn.mass_batch(q, X)
    Mm = mj_dyn.mass_batch(q, X)
    assert _rel_fro(Mp, Mm).max() < 1e-8


def test_pinocchio_vs_mujoco_gravity_and_bias(pin_dyn, mj_dyn):
    """G (1e-12 N m) and C q_dot (1e-10 relative) agree between the engines."""
    X, q = _poses(10, 2)
    qd = np.random.default_rng(2).normal(size=(10, 4))
    np.testing.assert_allclose(
        pin_dyn.gravity_batch(q, X), mj_dyn.gravity_batch(q, X), atol=1e-12, rtol=0
    )
    cp, cm = pin_dyn.coriolis_batch(q, qd, X), mj_dyn.coriolis_batch(q, qd, X)
    assert np.abs(cp - cm).max() < 1e-10 * np.abs(cm).max()


@pytest.mark.parametrize(
    "X", [[0.1, -0.05, -0.62, 0.015], [-0.15, 0.15, -0.70, -0.02], [0.0, 0.0, -0.65, 0.0]]
)
def test_gravity_vs_mujoco_static_holding_torque(vm, pin_dyn, mj_dyn, models, X):
    """Hold a pose in the MuJoCo simulation with a joint PD (Kp 600, Kd 4) for 1.5 s, read the
    actuator force once settled (|qvel| < 1e-9): Pinocchio's, MuJoCo's and the corrected
    analytical G at the settled q match it to < 1e-4 N m."""
    import mujoco

    X = np.asarray(X)
    d = vm.make_data(X)
    ids = vm.ids
    q_hold = d.qpos[ids.qpos_q].copy()
    for _ in range(int(1.5 / vm.mj.opt.timestep)):
        d.ctrl[ids.actuators] = 600.0 * (q_hold - d.qpos[ids.qpos_q]) - 4.0 * d.qvel[ids.dof_q]
        mujoco.mj_step(vm.mj, d)
    mujoco.mj_forward(vm.mj, d)
    assert np.abs(d.qvel).max() < 1e-9
    q = d.qpos[ids.qpos_q].copy()
    held = d.actuator_force[ids.actuators].copy()
    assert np.abs(held).max() > 0.05  # the test is not vacuous
    for dyn in (pin_dyn, mj_dyn, models["corrected"]):
        assert np.abs(dyn.G(q) - held).max() < 1e-4, dyn.name
    # The thesis' printed gravity is far off (errata: up to ~30 %).
    assert np.abs(models["thesis"].G(q) - held).max() > 1e-2


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_inverse_dynamics_consistent_with_M_C_G(models, name):
    """inverse(q, q_dot, q_ddot) = M q_ddot + C(q, q_dot) q_dot + G (1e-10 of the torque scale),
    for one sample and batched, and C (matrix) q_dot = coriolis (1e-12)."""
    dyn = models[name]
    X, q = _poses(5, 3)
    rng = np.random.default_rng(3)
    qd, qdd = rng.normal(size=(5, 4)), 20 * rng.normal(size=(5, 4))
    tau = dyn.inverse_batch(q, qd, qdd, X)
    C = dyn.coriolis_matrix_batch(q, qd, X)
    ref = (
        np.einsum("nij,nj->ni", dyn.mass_batch(q, X), qdd)
        + np.einsum("nij,nj->ni", C, qd)
        + dyn.gravity_batch(q, X)
    )
    scale = np.abs(ref).max()
    assert np.abs(tau - ref).max() < 1e-10 * scale
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", C, qd), dyn.coriolis_batch(q, qd, X), atol=1e-12 * scale, rtol=0
    )
    one = dyn.inverse(q[0], qd[0], qdd[0])
    assert one.shape == (4,)
    assert np.abs(one - ref[0]).max() < 1e-9 * scale
    Mt, Gt, taut = dyn.terms_batch(q, qd, qdd, X)
    assert np.abs(taut - ref).max() < 1e-10 * scale
    np.testing.assert_allclose(Mt, dyn.mass_batch(q, X), atol=1e-14)
    np.testing.assert_allclose(Gt, dyn.gravity_batch(q, X), atol=1e-14)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_mass_matrix_symmetric_positive_definite(models, name):
    """M symmetric (1e-12 relative) with eigenvalues > 1e-3 kg m^2 at 20 poses."""
    X, q = _poses(20, 4)
    M = models[name].mass_batch(q, X)
    assert np.abs(M - np.swapaxes(M, 1, 2)).max() < 1e-12 * np.abs(M).max()
    assert np.linalg.eigvalsh(M).min() > 1e-3
    one = models[name].M(q[0])
    assert one.shape == (4, 4)
    np.testing.assert_allclose(one, M[0], atol=1e-10)  # fk(q) vs the sampled X


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_coriolis_matches_finite_difference_christoffel(models, name):
    """C q_dot against the Christoffel symbols of finite differences (h = 1e-5 rad) of the
    model's own reduced M: < 1e-6 relative. For the multibody models, whose C is the
    Christoffel matrix, the whole 4x4 C matches too (1e-6 relative)."""
    dyn = models[name]
    X, q = _poses(4, 5)
    qd = np.random.default_rng(5).normal(size=(4, 4))
    C_ref = _christoffel_matrix(_mass_derivatives(dyn, q), qd)
    c_ref = np.einsum("nij,nj->ni", C_ref, qd)
    c = dyn.coriolis_batch(q, qd, X)
    assert np.abs(c - c_ref).max() < 1e-6 * np.abs(c_ref).max()
    if name in ("pinocchio", "mujoco"):
        C = dyn.coriolis_matrix_batch(q, qd, X)
        assert np.abs(C - C_ref).max() < 1e-6 * np.abs(C_ref).max()


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_M_dot_minus_2C_is_skew_symmetric(models, name):
    """N = M_dot - 2C is skew (||N + N^T|| < 1e-6 ||C||), with M_dot = dM/dq q_dot by central
    differences (h = 1e-6 s along q_dot). Pinocchio and MuJoCo: C is the Christoffel matrix;
    analytical: C = J^T M_p J_dot with M_p constant (module docstrings)."""
    dyn = models[name]
    X, q = _poses(4, 6)
    qd = np.random.default_rng(6).normal(size=(4, 4))
    h = 1e-6
    M_dot = (dyn.mass_batch(q + h * qd) - dyn.mass_batch(q - h * qd)) / (2 * h)
    C = dyn.coriolis_matrix_batch(q, qd, X)
    N = M_dot - 2 * C
    sym = np.linalg.norm(N + np.swapaxes(N, 1, 2), axis=(1, 2))
    assert (sym < 1e-6 * np.linalg.norm(C, axis=(1, 2))).all()
    if name == "pinocchio":  # single-sample interface
        assert dyn.C(q[0], qd[0]).shape == (4, 4)


def test_corrected_analytical_vs_lumped_rod_mujoco(tmp_path, models):
    """The corrected eqs 2.12-2.21 are the exact dynamics of the multibody model whose rods
    carry half their mass at each end (model_builder lumped_rods=True): M, G, C q_dot and the
    inverse dynamics agree to < 1e-5 relative at 10 random poses."""
    from veloce_mj.robot.builder import generate

    path = tmp_path / "veloce_lumped.xml"
    path.write_text(generate(lumped_rods=True))
    lumped = MujocoDynamics(path)
    corrected = models["corrected"]
    X, q = _poses(10, 7)
    rng = np.random.default_rng(7)
    qd, qdd = rng.normal(size=(10, 4)), 20 * rng.normal(size=(10, 4))
    assert _rel_fro(corrected.mass_batch(q, X), lumped.mass_batch(q, X)).max() < 1e-5
    G_ref = lumped.gravity_batch(q, X)
    assert (
        np.linalg.norm(corrected.gravity_batch(q, X) - G_ref, axis=1)
        < 1e-5 * np.linalg.norm(G_ref, axis=1)
    ).all()
    c_ref = lumped.coriolis_batch(q, qd, X)
    assert (
        np.linalg.norm(corrected.coriolis_batch(q, qd, X) - c_ref, axis=1)
        < 1e-5 * np.linalg.norm(c_ref, axis=1)
    ).all()
    t_ref = lumped.inverse_batch(q, qd, qdd, X)
    assert (
        np.linalg.norm(corrected.inverse_batch(q, qd, qdd, X) - t_ref, axis=1)
        < 1e-5 * np.linalg.norm(t_ref, axis=1)
    ).all()
    # ... while the real (distributed) rods differ by several percent (rod inertia).
    assert _rel_fro(corrected.mass_batch(q, X), models["pinocchio"].mass_batch(q, X)).max() > 0.02


def test_thesis_variant_reproduces_printed_formulas_on_hand_computed_pose():
    """At the thesis' X0 = [0, 0, -0.6, 0.010] m (Fig 2.7), from Table 2.1 alone (r_g = 0.08 m
    is the documented assumption): M = I_a + J^T M_p J with M_p = diag(M_tot x3, I_s/p),
    M_tot = 0.280 + 0.142 + 4 (0.080/2) = 0.582 kg; G = M_tot g J[z, :] + Ml_Ga g cos q with
    Ml_Ga = 0.541 r_g + 0.080 l = 0.08568 kg m (eq 2.16 as printed). The geometry (IK, J_x, J_q
    of eqs 2.9-2.10) is written out here, not taken from the package. Tolerance 1e-10."""
    l, L, m_ra, m_fa, I_a = 0.530, 0.200, 0.541, 0.080, 5.27e-3
    m_tp, m_s, I_s, R, r, h, p, g = 0.280, 0.142, 7.6e-5, 0.135, 0.048, 0.078, 0.060, 9.81
    r_g = 0.08
    assert DEFAULT_PARAMS.r_g == r_g and DEFAULT_PARAMS.g == g
    E, s = np.array([0.0, 0.0, -0.6]), 0.010
    up = [0, 1, 0, 1]
    ez = np.array([0.0, 0.0, 1.0])
    q = np.zeros(4)
    Jx, Jq = np.zeros((4, 4)), np.zeros((4, 4))
    for i in range(4):
        u = np.array([np.cos(i * np.pi / 2), np.sin(i * np.pi / 2), 0.0])
        C = E + r * u + (h + up[i] * s) * ez
        A = R * u
        cu, cz = (C - A) @ u, (C - A) @ ez  # C - A lies in the chain's vertical plane here
        K = (L**2 + cu**2 + cz**2 - l**2) / (2 * L)
        q[i] = np.arctan2(cz, cu) + np.arccos(K / np.hypot(cu, cz))  # elbow out
        B = A + L * (np.cos(q[i]) * u + np.sin(q[i]) * ez)
        assert abs(np.linalg.norm(C - B) - l) < 1e-12
        t = L * (-np.sin(q[i]) * u + np.cos(q[i]) * ez)
        Jx[i] = [*(C - B), (C - B)[2] * up[i]]
        Jq[i, i] = (C - B) @ t
    J = np.linalg.solve(Jx, Jq)
    M_tot = m_tp + m_s + 4 * m_fa / 2
    M_expected = I_a * np.eye(4) + J.T @ np.diag([M_tot, M_tot, M_tot, I_s / p]) @ J
    G_expected = M_tot * g * J[2] + (m_ra * r_g + m_fa * l) * g * np.cos(q)
    # The numbers (computed once with the lines above):
    np.testing.assert_allclose(q, [-0.351182923611, -0.307463181886] * 2, atol=1e-11)
    np.testing.assert_allclose(G_expected, [1.444407320005, 0.801104058471] * 2, atol=1e-11)
    np.testing.assert_allclose(
        np.diag(M_expected), [0.03379741363952, 0.02526132641938] * 2, atol=1e-13
    )
    thesis = AnalyticalDynamics("thesis")
    assert thesis.Ml_Ga == pytest.approx(0.08568, abs=1e-15)
    np.testing.assert_allclose(
        thesis.M_p, np.diag([0.582, 0.582, 0.582, 7.6e-5 / 0.06]), rtol=1e-14
    )
    np.testing.assert_allclose(thesis.M(q), M_expected, atol=1e-10, rtol=0)
    np.testing.assert_allclose(thesis.G(q), G_expected, atol=1e-10, rtol=0)


def test_corrected_parameters_are_the_documented_corrections():
    """Corrected M_p, Ml_Ga, I_a from Table 2.1 by hand (1e-12): M_up = 0.140 + 0.080 kg,
    s entry M_up + I_s (pi/p)^2, Ml_Ga = 0.541 r_g + 0.040 L, I_a = 5.27e-3 + 0.040 L^2."""
    c = AnalyticalDynamics()
    assert c.variant == "corrected"
    M_up = 0.140 + 0.080
    expected = np.diag([0.582, 0.582, 0.582, M_up + 7.6e-5 * (np.pi / 0.06) ** 2])
    expected[2, 3] = expected[3, 2] = M_up
    np.testing.assert_allclose(c.M_p, expected, atol=1e-12)
    assert c.Ml_Ga == pytest.approx(0.541 * 0.08 + 0.040 * 0.2, abs=1e-12)
    assert c.I_a == pytest.approx(5.27e-3 + 0.040 * 0.04, abs=1e-12)


# ----------------------------------------------------------------------------- trajectory


def test_feedforward_pinocchio_matches_inverse(pin_dyn, mj_dyn):
    """Feed-forward for Appendix 6 (10.5 s at 1 kHz, 10501 samples) equals inverse_batch
    without the poses (FK path) and MuJoCo's at every 500th sample (1e-9 N m). Its speed
    (< 2 s) is measured by benchmarks/bench_feedforward.py, not asserted here."""
    traj = named_trajectory("appendix6", 0.5, 1e-3)
    assert len(traj.t) == 10501
    tau = pin_dyn.feedforward(traj)
    assert tau.shape == (10501, 4) and np.all(np.isfinite(tau))
    idx = np.arange(0, 10501, 500)
    via_fk = pin_dyn.inverse_batch(traj.q[idx], traj.q_dot[idx], traj.q_ddot[idx])
    np.testing.assert_allclose(via_fk, tau[idx], atol=1e-9, rtol=0)
    ref = mj_dyn.inverse_batch(traj.q[idx], traj.q_dot[idx], traj.q_ddot[idx], traj.X[idx])
    np.testing.assert_allclose(tau[idx], ref, atol=1e-9, rtol=0)


def test_benchmark_function_reports_per_sample_cost():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_feedforward.py"
    spec = importlib.util.spec_from_file_location("bench_feedforward", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.bench_feedforward(period=0.5, dt=1e-2, repeats=1)
    assert out["samples"] == 1051
    assert out["per_sample_us"] == pytest.approx(1e6 * out["total_s"] / 1051)
    assert set(out) >= {"total_s", "per_sample_us", "limit_s", "ok", "load_s"}


def test_compare_reports_pairs_forward_check_and_files(tmp_path, models):
    """Comparison along a short move: Pinocchio vs MuJoCo agree (M 1e-8 relative, torque
    1e-9 N m); the forward-check RMSE is ordered multibody < corrected < thesis < PD only;
    the report files are written."""
    from veloce_mj.dynamics import compare as cmp

    result = cmp.compare("single_move", period=0.2, duration=0.4, models=models)
    s = result.summary
    assert set(s["pairs"]) == {
        "thesis_vs_pinocchio",
        "corrected_vs_pinocchio",
        "pinocchio_vs_mujoco",
    }
    pm = s["pairs"]["pinocchio_vs_mujoco"]
    assert pm["M_rel_frobenius_max"] < 1e-8 and pm["torque_abs_max_Nm"] < 1e-9
    assert pm["G_abs_max_Nm"] < 1e-12
    cp = s["pairs"]["corrected_vs_pinocchio"]
    assert cp["G_abs_max_Nm"] < 1e-12 and 0.01 < cp["M_rel_frobenius_max"] < 0.15
    assert s["pairs"]["thesis_vs_pinocchio"]["G_rel_max"] > 0.1
    rmse = {k: v["rmse_cartesian_mm"] for k, v in s["forward"].items()}
    assert rmse["pinocchio"] == pytest.approx(rmse["mujoco"], rel=1e-6)
    assert rmse["pinocchio"] < rmse["corrected"] < rmse["thesis"] < rmse["none"]
    files = cmp.write_report(result, tmp_path / "cmp")
    for path in files.values():
        assert (tmp_path / "cmp").joinpath(path.split("/")[-1]).stat().st_size > 100
    assert json.loads((tmp_path / "cmp" / "comparison.json").read_text())["pairs"]
    assert "| pinocchio vs mujoco |" in (tmp_path / "cmp" / "comparison.md").read_text()


def test_forward_check_rejects_wrong_sampling(vm, models):
    from veloce_mj.dynamics.compare import track

    traj = named_trajectory("single_move", 0.2, 1e-3)
    with pytest.raises(ParameterError):
        track(vm, traj, np.zeros_like(traj.q))


# ----------------------------------------------------------------------------- bound


def test_bound_per_model_on_small_grid(tmp_path, models):
    """b = max ||M^-1||_inf: identical for the two engines (1e-9 relative), equal to a direct
    evaluation at the reported pose, and the files are written."""
    from veloce_mj.dynamics import bound as bnd

    result = bnd.bound(models=models, n_xy=3, n_z=2, n_s=2)
    s = result.summary
    assert s["grid"]["poses"] == 36
    b = {k: v["b"] for k, v in s["models"].items()}
    assert b["pinocchio"] == pytest.approx(b["mujoco"], rel=1e-9)
    for name, info in s["models"].items():
        q = np.asarray(info["q_rad"])
        direct = np.abs(np.linalg.inv(models[name].M(q))).sum(axis=1).max()
        assert direct == pytest.approx(info["b"], rel=1e-9)
        assert result.norms[name].max() == pytest.approx(info["b"])
    assert b["thesis"] > bnd.THESIS_B > b["pinocchio"] > b["corrected"]
    files = bnd.write_report(result, tmp_path / "b")
    assert all((tmp_path / "b" / n).exists() for n in ("bound.md", "bound.json", "bound.png"))
    assert set(files) == {"markdown", "json", "png"}


def test_workspace_grid_excludes_unreachable_poses():
    from veloce_mj.dynamics.bound import workspace_grid

    box = ((-0.6, 0.6), (0.0, 0.0), (-0.65, -0.65), (0.0, 0.0))
    X, q, axes, excluded = workspace_grid(5, 1, 1, box=box)
    assert excluded >= 2 * 5 and len(X) + excluded == 25  # x and y both get 5 points
    np.testing.assert_allclose(kinematics.ik(X), q)
    with pytest.raises(ParameterError):
        workspace_grid(0)


# ----------------------------------------------------------------------------- CLI, errors


def _parser():
    from veloce_mj.cli.dynamics import register

    parser = argparse.ArgumentParser(prog="veloce")
    register(parser.add_subparsers(dest="command", required=True))
    return parser


def test_cli_compare_and_bound_json(tmp_path, capsys):
    parser = _parser()
    args = parser.parse_args(
        [
            "dynamics",
            "compare",
            "--trajectory",
            "single_move",
            "--period",
            "0.2",
            "--duration",
            "0.2",
            "--no-forward",
            "--out",
            str(tmp_path / "c"),
            "--json",
        ]
    )
    assert args.handler(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["pairs"]["pinocchio_vs_mujoco"]["M_rel_frobenius_max"] < 1e-8
    assert out["forward"] == {}
    args = parser.parse_args(["dynamics", "bound", "--grid", "2", "--out", str(tmp_path / "b")])
    assert args.handler(args) == 0
    text = capsys.readouterr().out
    assert "| pinocchio |" in text and "bound.png" in text


def test_cli_bad_input_raises_veloce_error(tmp_path):
    parser = _parser()
    args = parser.parse_args(
        ["dynamics", "compare", "--trajectory", "nope", "--out", str(tmp_path)]
    )
    with pytest.raises(VeloceError):
        args.handler(args)
    args = parser.parse_args(["dynamics", "compare", "--period", "-1", "--out", str(tmp_path)])
    with pytest.raises(VeloceError):
        args.handler(args)


def test_invalid_arguments_raise_parameter_errors(models):
    with pytest.raises(ParameterError):
        AnalyticalDynamics(variant="printed")
    with pytest.raises(ParameterError):
        make_dynamics("rbdl")
    with pytest.raises(ParameterError):
        models["corrected"].M(np.zeros(3))
    with pytest.raises(ParameterError):
        models["corrected"].inverse_batch(np.zeros((2, 4)), np.zeros((3, 4)), np.zeros((2, 4)))
    with pytest.raises(ParameterError):
        models["pinocchio"].G(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(VeloceError):
        PinocchioDynamics(model_path="/nonexistent/veloce.xml")


def test_pinocchio_composite_joint_coriolis_canary(pin_dyn, mj_dyn):
    """Why C and the drift avoid computeCoriolisMatrix / getFrameJacobianTimeVariation: with the
    MJCF parser's composite joints, Pinocchio 4.1's C_f v + g_f disagrees with rnea (which
    matches MuJoCo's qfrc_bias to 1e-12). If this canary fails, Pinocchio fixed it."""
    import pinocchio as pin

    X, _ = _poses(1, 15)
    Q = pin_dyn.configurations(X)[0]
    m, d = pin_dyn.pin_model, pin_dyn.pin_data
    v = np.random.default_rng(15).normal(size=m.nv)
    nle = pin.nonLinearEffects(m, d, Q, v).copy()
    mj_dyn._position(mj_dyn.layout.configurations(X, DEFAULT_PARAMS)[0])
    bias, _ = mj_dyn._velocity(v)
    assert np.abs(nle - bias).max() < 1e-12
    Cv = pin.computeCoriolisMatrix(m, d, Q, v) @ v + pin.computeGeneralizedGravity(m, d, Q)
    assert np.abs(Cv - nle).max() > 1e-2
