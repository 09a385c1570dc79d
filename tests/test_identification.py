"""Identification (issue 19): the closed-chain regressor and its base parameters against
Pinocchio's own inverse dynamics, recovery of synthesized parameters, and the identified
model as a Dynamics. Multibody runs and the CLI: tests/test_identification_runs.py."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from veloce_mj.dynamics import friction
from veloce_mj.dynamics import identified_parameters as parameters_file
from veloce_mj.dynamics.identified import IdentifiedDynamics
from veloce_mj.engine import scenario as sc
from veloce_mj.errors import ModelError, ParameterError
from veloce_mj.identification import IdentificationOptions, Identifier
from veloce_mj.identification.excitation import ExcitationOptions, design_excitation, scenario_toml
from veloce_mj.identification.filtering import SignalOptions, process
from veloce_mj.identification.least_squares import solve, unexcited
from veloce_mj.identification.truth import plant_truth, truth_parameters
from veloce_mj.resources import shipped_scenarios
from veloce_mj.robot import kinematics
from veloce_mj.trajectory import point_to_point

#: Friction the synthesized torques carry (N m s/rad, N m, N m s/rad).
FRICTION = {"viscous": 0.1, "coulomb": 0.2, "passive": 0.002}


@pytest.fixture(scope="module")
def ident() -> Identifier:
    return Identifier()


@pytest.fixture(scope="module")
def excitation():
    """The first 8 moves of the shipped excitation, sampled every 20 ms."""
    points = np.asarray(sc.load(shipped_scenarios()["identification"])["trajectory"]["points"])
    return point_to_point(points[:9], 0.5, 0.02)


def random_samples(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    lo, hi = np.array([-0.12, -0.12, -0.70, -0.015]), np.array([0.12, 0.12, -0.60, 0.015])
    X = lo + (hi - lo) * rng.random((n, 4))
    return X, kinematics.ik(X), rng.normal(size=(n, 4)), 5 * rng.normal(size=(n, 4))


def test_regressor_reproduces_pinocchio_inverse_dynamics(ident):
    """W(q, q_dot, q_ddot) theta (standard parameters of the file) = Phi^T rnea(...) of
    PinocchioDynamics.inverse_batch, to 1e-9 relative (the mapping tau = G^T Y theta)."""
    X, q, qd, qdd = random_samples(12, seed=1)
    W = ident.regressor.matrix(q, qd, qdd, X=X)
    tau = ident.regressor.dynamics.inverse_batch(q, qd, qdd, X=X)
    pred = W @ ident.regressor.standard_parameters()
    assert np.max(np.abs(pred - tau)) <= 1e-9 * np.max(np.abs(tau))


def test_passive_damping_column_is_the_dissipated_power(ident, excitation):
    """q_dot^T (Phi^T D_p Phi q_dot) = sum of the passive hinges' squared rates, the rates
    from finite differences of the closed-loop configurations (an independent path)."""
    tr = excitation
    k = np.arange(20, len(tr.t) - 20, 15)
    D = ident.regressor.passive_damping(tr.q[k], tr.q_dot[k], X=tr.X[k])
    h = 1e-6
    layout = ident.regressor.dynamics.layout
    params = ident.regressor.params

    def passive_q(X: np.ndarray) -> np.ndarray:
        Q = layout.configurations(X, params)
        rods = Q[:, layout.rod_adr.reshape(-1)]
        return np.column_stack([rods, Q[:, layout.alpha_adr]])

    Xd = tr.X_dot[k]
    rates = (passive_q(tr.X[k] + h * Xd) - passive_q(tr.X[k] - h * Xd)) / (2 * h)
    power = np.einsum("ni,ni->n", D, tr.q_dot[k])
    np.testing.assert_allclose(power, np.sum(rates**2, axis=1), rtol=1e-6, atol=1e-9)


def test_base_parameters_of_the_shipped_model(ident):
    """47 base parameters; W theta = W_1 theta_b on fresh samples (the regrouping K)."""
    base = ident.base
    assert base.rank == 47 and len(base.zero) == 52
    assert base.diagonal[base.rank - 1] > 1e-3 and base.diagonal[base.rank] < 1e-12
    X, q, qd, qdd = random_samples(10, seed=7)
    W = ident.regressor.matrix(q, qd, qdd, X=X)
    theta = ident.regressor.standard_parameters()
    full = W @ theta
    np.testing.assert_allclose(base.reduce(W) @ base.base_values(theta), full, rtol=0, atol=1e-12)
    # a random standard vector: the regrouping holds for any parameters, not just the file's
    rng = np.random.default_rng(3)
    other = rng.normal(size=theta.shape)
    np.testing.assert_allclose(
        base.reduce(W) @ base.base_values(other), W @ other, rtol=0, atol=1e-10
    )


@pytest.mark.parametrize("kinds", [(), ("viscous", "coulomb", "passive")])
def test_synthesized_torques_recover_the_base_parameters(ident, excitation, kinds):
    """Torques from Pinocchio's inverse dynamics (and known friction) along the excitation:
    every base parameter back to 1e-9 relative, the rods' spin inertias (1e-7 of the
    torque: round-off) to 1e-7, the zero ones (symmetry) to round-off: 10 eps cond(W) max|theta|
    (the least-squares bound with a factor 10; across OpenBLAS's code paths the zero ones
    land between 1.5e-15 and 3.1e-14, the bound is 2.5e-13 here, a wrong sign gives 1e-1)."""
    tr = excitation
    dyn = ident.regressor.dynamics
    tau = dyn.inverse_batch(tr.q, tr.q_dot, tr.q_ddot, X=tr.X)
    D = ident.regressor.passive_damping(tr.q, tr.q_dot, X=tr.X)
    values = {k: np.full(friction.WIDTH[k], FRICTION[k]) for k in friction.KINDS}
    tau = tau + friction.columns(tr.q_dot, kinds, D) @ np.concatenate(
        [values[k] for k in kinds] or [np.zeros(0)]
    )
    opts = IdentificationOptions(friction=kinds, min_speed=0.05 if kinds else 0.0)
    result, _ = ident.identify_arrays(tr.q, tr.q_dot, tr.q_ddot, tau, opts, X=tr.X)
    true = np.concatenate(
        [ident.base.base_values(ident.regressor.standard_parameters())] + [values[k] for k in kinds]
    )
    err = np.abs(result.fit.values - true)
    zero = np.abs(true) < 1e-12
    spin = np.array([n.endswith(".Izz") and n.startswith("rod") for n in result.names])
    rel = err[~zero] / np.abs(true[~zero])
    assert np.all(rel[~spin[~zero]] < 1e-9), rel.max()
    assert np.all(rel[spin[~zero]] < 1e-7)
    round_off = 10 * np.finfo(float).eps * result.fit.condition * np.max(np.abs(true))
    assert np.all(err[zero] < round_off), (err[zero].max(), round_off)


def test_least_squares_standard_deviations_match_the_scatter():
    """On a linear model with white noise of known std, the reported std of each parameter
    is the scatter over repeated draws (within 20 %), and weighting finds the noise levels."""
    rng = np.random.default_rng(0)
    m, k = 800, 3
    A = rng.normal(size=(m, k)) * np.array([1.0, 10.0, 0.1])
    joint = np.arange(m) % 4
    sigma = np.array([0.01, 0.02, 0.01, 0.04])
    x_true = np.array([1.0, -2.0, 3.0])
    est, stds = [], []
    for _ in range(200):
        b = A @ x_true + rng.normal(size=m) * sigma[joint]
        fit = solve(A, b, joint, weighted=True)
        est.append(fit.values)
        stds.append(fit.std)
    np.testing.assert_allclose(np.std(est, axis=0), np.mean(stds, axis=0), rtol=0.2)
    np.testing.assert_allclose(fit.joint_sigma, sigma, rtol=0.25)


def test_unexcited_columns_are_named():
    rng = np.random.default_rng(1)
    A = rng.normal(size=(100, 4))
    A[:, 3] = 2 * A[:, 0] - A[:, 1]
    assert list(unexcited(A)) in ([0], [1], [3])
    assert list(unexcited(A[:, :3])) == []


def test_filter_and_differentiation_of_a_smooth_signal():
    """Zero-phase filtering and differences recover q_dot, q_ddot of a 1 Hz sine to 1e-3,
    and the torque channel sees the same filter (no phase lag)."""
    fs = 1000.0
    t = np.arange(0, 4, 1 / fs)
    w = 2 * np.pi
    q = np.column_stack([np.sin(w * t + p) for p in (0, 1, 2, 3)])
    sig = process(t, q, q.copy(), SignalOptions(cutoff_hz=20.0, trim=0.2, hold=False))
    tt = sig.t[:, None] + np.arange(4)[None] / w
    np.testing.assert_allclose(sig.q_dot, w * np.cos(w * tt), atol=1e-3 * w)
    np.testing.assert_allclose(sig.q_ddot, -(w**2) * np.sin(w * tt), atol=1e-3 * w**2)
    np.testing.assert_allclose(sig.torque, sig.q, atol=1e-12)
    # zero-order hold: the torque of tick k acts over [t_k, t_k+1), centred half a tick back
    held = process(t, q, q.copy(), SignalOptions(cutoff_hz=20.0, trim=0.2))
    np.testing.assert_allclose(held.torque, sig.q - 0.5e-3 * sig.q_dot, atol=1e-5)
    assert sig.stride == 5  # 1 kHz to 200 Hz
    with pytest.raises(ParameterError, match="uniformly"):
        process(np.r_[t[:10], t[11:20]], q[:19], q[:19], SignalOptions())


def test_identified_dynamics_of_the_true_values_is_pinocchio(ident, tmp_path):
    """A parameters file holding the file's own base values gives M, C, G and the inverse
    dynamics of PinocchioDynamics (crba, gravity, Christoffel C, rnea) to 1e-9."""
    truth = plant_truth(
        ident.regressor,
        sc.validate(
            {"name": "t", "controller": {"name": "pd_ff"}, "trajectory": {"name": "single_move"}}
        ).data,
    )
    assert truth is not None
    path = parameters_file.write(
        tmp_path / "true.json", truth_parameters(ident.regressor, ident.base, truth)
    )
    dyn = IdentifiedDynamics.from_file(path)
    ref = ident.regressor.dynamics
    X, q, qd, qdd = random_samples(6, seed=11)
    for mine, theirs in (
        (dyn.mass_batch(q, X), ref.mass_batch(q, X)),
        (dyn.gravity_batch(q, X), ref.gravity_batch(q, X)),
        (dyn.coriolis_batch(q, qd, X), ref.coriolis_batch(q, qd, X)),
        (dyn.coriolis_matrix_batch(q, qd, X), ref.coriolis_matrix_batch(q, qd, X)),
        (dyn.inverse_batch(q, qd, qdd, X), ref.inverse_batch(q, qd, qdd, X)),
    ):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=1e-9 * np.max(np.abs(theirs)))


def test_identified_feedforward_adds_the_friction(ident, tmp_path):
    truth = plant_truth(
        ident.regressor,
        sc.validate(
            {
                "name": "t",
                "controller": {"name": "pd_ff"},
                "trajectory": {"name": "single_move"},
                "plant": {"viscous_friction": 0.1, "dry_friction": 0.2},
            }
        ).data,
    )
    assert truth is not None
    kinds = ("viscous", "coulomb")
    path = parameters_file.write(
        tmp_path / "f.json", truth_parameters(ident.regressor, ident.base, truth, kinds)
    )
    dyn = IdentifiedDynamics.from_file(path)
    X, q, qd, qdd = random_samples(5, seed=2)
    extra = dyn.inverse_batch(q, qd, qdd, X) - ident.regressor.dynamics.inverse_batch(q, qd, qdd, X)
    np.testing.assert_allclose(
        extra, 0.1 * qd + 0.2 * np.tanh(qd / friction.SMOOTH_SPEED), atol=1e-9
    )


def test_parameters_file_round_trip_and_refusals(ident, tmp_path):
    truth = plant_truth(
        ident.regressor,
        sc.validate(
            {"name": "t", "controller": {"name": "pd_ff"}, "trajectory": {"name": "single_move"}}
        ).data,
    )
    assert truth is not None
    p = truth_parameters(ident.regressor, ident.base, truth, ("viscous", "coulomb"))
    path = parameters_file.write(tmp_path / "p.json", p)
    back = parameters_file.read(path)
    np.testing.assert_array_equal(back.columns, p.columns)
    np.testing.assert_array_equal(back.values, p.values)
    assert back.friction_kinds == ("viscous", "coulomb")
    other = parameters_file.write(
        tmp_path / "o.json", p.__class__(**{**p.__dict__, "model_sha256": "0" * 64})
    )
    with pytest.raises(ModelError, match="another model"):
        IdentifiedDynamics.from_file(other)
    count = parameters_file.write(
        tmp_path / "c.json", p.__class__(**{**p.__dict__, "n_standard": 140})
    )
    with pytest.raises((ModelError, ParameterError), match="140|base.columns"):
        IdentifiedDynamics.from_file(count)
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ParameterError, match="not a parameters file"):
        parameters_file.read(tmp_path / "bad.json")
    with pytest.raises(ParameterError, match="not found"):
        parameters_file.read(tmp_path / "none.json")


def test_scenario_needs_the_parameters_file_of_identified():
    raw = {
        "name": "x",
        "controller": {"name": "pd_ff", "feedforward_model": "identified"},
        "trajectory": {"name": "single_move"},
    }
    with pytest.raises(sc.ScenarioError, match="feedforward_params"):
        sc.validate(raw)
    raw["controller"]["feedforward_params"] = "f.json"
    assert sc.validate(raw)["controller"]["feedforward_params"] == "f.json"


def test_friction_kinds_parse():
    assert friction.parse_kinds("coulomb, viscous") == ("viscous", "coulomb")
    assert friction.parse_kinds("") == ()
    with pytest.raises(ParameterError, match="unknown friction kind 'stribeck'"):
        friction.parse_kinds("viscous,stribeck")


def test_excitation_design_lowers_the_condition_number(ident):
    """A small design (4 moves): feasible, within the limits, better than its random start,
    and its scenario file validates and starts at the workspace centre."""
    o = ExcitationOptions(moves=4, iterations=25, candidates=2, samples_per_move=10, seed=3)
    d = design_excitation(o, ident)
    assert d.condition <= d.initial_condition and np.isfinite(d.condition)
    assert d.peak_torque <= 0.5 * o.torque_limit and d.peak_speed <= 0.5 * o.speed_limit
    assert d.min_det_ratio >= o.min_det_fraction
    raw = tomllib.loads(scenario_toml(d, "test"))
    s = sc.validate(raw)
    np.testing.assert_allclose(s["trajectory"]["points"][0], kinematics.HOME_POSE)
    with pytest.raises(ParameterError):
        ExcitationOptions(moves=1).check()


def test_the_excitation_is_the_same_with_its_starts_in_worker_processes():
    """The random starts drawn first and scored in two workers: the same design as one
    process (every field, the evaluation count included); the progress reaches candidates
    + iterations."""
    o = ExcitationOptions(moves=4, iterations=10, candidates=3, samples_per_move=10, seed=5)
    seen: list[int] = []
    here = design_excitation(o, jobs=1, progress=lambda done, total: seen.append(done))
    two = design_excitation(o, jobs=2)
    assert here.to_json() == two.to_json()
    np.testing.assert_array_equal(np.asarray(here.points), np.asarray(two.points))
    assert seen == list(range(1, 14))
