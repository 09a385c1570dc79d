"""Identification that knows its limits (issue 26 item 5): the noise estimate, the adequacy
rule, the model-error standard deviations and the warnings, on both sides: a model that
matches its plant (adequate, intervals not widened by the rule) and one that lacks an
effect of the plant (not adequate, the missing friction kind named, intervals widened).

Synthesized logs (Pinocchio's torques along the excitation, quantized positions, through
the same filter as a log) keep most tests free of MuJoCo; short hardware-preset runs check
the whole ``veloce identify``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from veloce_mj.dynamics import friction
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.identification import IdentificationOptions, Identifier, identify_log
from veloce_mj.identification import adequacy as ad
from veloce_mj.identification.filtering import SignalOptions, process
from veloce_mj.identification.least_squares import block_jackknife, solve
from veloce_mj.outputs.mcap import write_mcap
from veloce_mj.resources import shipped_scenarios
from veloce_mj.trajectory import point_to_point

KINDS = ("viscous", "coulomb", "passive")
#: The plant's friction in the synthesized logs (N m s/rad, N m, N m s/rad).
FRICTION = {"viscous": 0.1, "coulomb": 0.2, "passive": 0.002}


# ----------------------------------------------------------------- the rule and its parts
def test_rule_decides_on_both_sides():
    assert ad.decide(1.0, None) == (True, [])
    assert ad.decide(1.49, 1.49) == (True, [])
    assert ad.decide(1.6, None) == (False, ["residual"])
    assert ad.decide(0.9, 1.6) == (False, ["validation"])  # 1.6 > 1.5 x max(1, 0.9)
    assert ad.decide(3.0, 4.4) == (False, ["residual"])  # 4.4 <= 1.5 x 3.0: agrees
    assert ad.decide(3.0, 4.6) == (False, ["residual", "validation"])
    assert ad.decide(None, None) == (False, ["noise"])


def test_interior_rows_keep_a_guard_from_the_left_out_rows():
    mask = np.ones((12, 4), dtype=bool)
    mask[5, 1] = False
    inner = ad.interior(mask, 2)
    assert not inner[:2].any() and not inner[-2:].any()  # the ends
    np.testing.assert_array_equal(inner[2:10, 0], True)
    np.testing.assert_array_equal(np.flatnonzero(inner[:, 1]), [2, 8, 9])  # 3..7: near row 5
    assert not ad.interior(mask[:4], 2).any()


def test_noise_estimate_separates_noise_from_model_error():
    """Noise near the cut-off (as quantization noise through differentiated positions) and
    a model error in the motion's band: the estimate is the noise's RMS and does not move
    when the model error grows tenfold."""
    fs, fc = 200.0, 20.0
    t = np.arange(0, 20, 1 / fs)
    rng = np.random.default_rng(0)
    import scipy.signal

    band = scipy.signal.butter(4, [10.0, 19.0], btype="bandpass", fs=fs, output="sos")
    noise = scipy.signal.sosfiltfilt(band, rng.normal(size=(len(t), 4)), axis=0)
    noise *= 0.004 / np.sqrt(np.mean(noise**2))
    error = 0.02 * np.sin(2 * np.pi * np.outer(t, [0.5, 1.0, 2.0, 3.0]) + 1.0)
    mask = np.ones((len(t), 4), dtype=bool)
    mask[::100] = False  # left-out rows, as at velocity reversals
    small = ad.noise_estimate(noise + error, mask, fs, fc)
    large = ad.noise_estimate(noise + 10 * error, mask, fs, fc)
    assert small.noise_nm is not None and large.noise_nm is not None
    assert abs(small.noise_nm / 0.004 - 1) < 0.15
    assert abs(large.noise_nm / small.noise_nm - 1) < 0.05
    assert small.ratio is not None and large.ratio is not None
    assert small.ratio > 3 and large.ratio > 10 * 0.8 * small.ratio / 1.2
    assert ad.noise_estimate(noise, mask, fs, fc).ratio == pytest.approx(1.0, abs=0.1)


def test_jackknife_is_the_white_std_on_white_noise_and_widens_on_a_correlated_residual():
    rng = np.random.default_rng(2)
    m = 4000
    A = np.column_stack([np.ones(m), np.sin(np.arange(m) / 50), rng.normal(size=m)])
    x = np.array([1.0, 2.0, -1.0])
    joint = np.arange(m) % 4
    block = (np.arange(m) * 16) // m
    b = A @ x + 0.01 * rng.normal(size=m)
    fit = solve(A, b, joint)
    jack = block_jackknife(A, b, block, 1 / fit.joint_sigma[joint])
    np.testing.assert_allclose(jack, fit.std, rtol=0.5)
    # an error constant over each block (an unmodelled effect of the motion of that span)
    b2 = b + 0.05 * rng.normal(size=16)[block]
    fit2 = solve(A, b2, joint)
    jack2 = block_jackknife(A, b2, block, 1 / fit2.joint_sigma[joint])
    assert jack2[0] > 5 * fit2.std[0]
    assert (
        abs(fit2.values[0] - x[0]) < 4 * jack2[0] and abs(fit2.values[0] - x[0]) > 4 * fit2.std[0]
    )
    assert np.isnan(block_jackknife(A, b, np.minimum(block, 1))).all()  # 2 blocks: none


# ----------------------------------------------------------------- synthesized logs
@pytest.fixture(scope="module")
def ident() -> Identifier:
    return Identifier()


@pytest.fixture(scope="module")
def synthesized(ident):
    """8 moves of the excitation at 500 Hz: the encoder's positions (quadrature, 5000 ppr),
    the rigid-body torques and, per friction kind, its torque at the plant's values."""
    points = np.asarray(sc.load(shipped_scenarios()["identification"])["trajectory"]["points"])
    tr = point_to_point(points[:9], 0.5, 0.002)
    tau = ident.regressor.dynamics.inverse_batch(tr.q, tr.q_dot, tr.q_ddot, X=tr.X)
    D = ident.regressor.passive_damping(tr.q, tr.q_dot, X=tr.X)
    step = 2 * np.pi / 20000
    parts = {
        k: friction.columns(tr.q_dot, (k,), D) @ np.full(friction.WIDTH[k], FRICTION[k])
        for k in KINDS
    }
    return tr.t, np.round(tr.q / step) * step, tau, parts


def synthesized_fit(ident, synthesized, plant, model):
    t, q, tau, parts = synthesized
    torque = tau + sum((parts[k] for k in plant), np.zeros_like(tau))
    opts = IdentificationOptions(friction=model, signals=SignalOptions(hold=False))
    sig = process(t, q, torque, opts.signals)
    obs = ident.observe_signals(sig, model, opts.min_speed)
    fit = ident.fit(obs, opts, len(sig.t))
    true = np.concatenate(
        [ident.base.base_values(ident.regressor.standard_parameters())]
        + [np.full(friction.WIDTH[k], FRICTION[k]) for k in model]
    )
    return fit, ad.assess(ident, fit, obs, opts, sig.fs / sig.stride), true


def test_synthesized_log_of_the_model_is_adequate_and_its_intervals_hold(ident, synthesized):
    """The plant is the model (viscous and Coulomb friction) and the residual is the
    encoder's quantization: adequate, no warning, no residual inflation, and the intervals
    (the jackknife's: the quantization error of a smooth motion is correlated in time) hold
    the truth without being widened much."""
    fit, a, true = synthesized_fit(
        ident, synthesized, ("viscous", "coulomb"), ("viscous", "coulomb")
    )
    assert a.adequate and a.warnings == () and a.candidates == ()
    assert a.noise.ratio is not None and a.noise.ratio < 1.2
    assert a.inflation < 1.2
    sel = fit.well_excited & (np.abs(true) > 1e-12)
    widening = (a.std_model_error / fit.fit.std)[sel]
    assert np.all(widening >= 1.0) and np.median(widening) < 2.5
    z = np.abs(fit.fit.values - true)[sel] / a.std_model_error[sel]
    assert z.max() < 3.5 and np.median(z) < 1.2


@pytest.mark.parametrize(
    ("plant", "model", "missing", "covers"),
    [
        (KINDS, ("viscous", "coulomb"), "passive", True),
        (("viscous", "coulomb"), ("viscous",), "coulomb", False),
    ],
)
def test_synthesized_log_with_an_effect_the_model_lacks(
    ident, synthesized, plant, model, missing, covers
):
    """The plant has a friction kind the model lacks: not adequate, the warning names it
    with the --friction to try, and the friction intervals widen (without passive, to hold
    the truth; without Coulomb the viscous estimates take the Coulomb torque, a bias no
    interval of the residual holds: the warning is what tells)."""
    fit, a, true = synthesized_fit(ident, synthesized, plant, model)
    assert not a.adequate and a.failed == ("residual",)
    assert a.noise.ratio is not None and a.noise.ratio > 2
    (warning,) = a.warnings
    wanted = ",".join(k for k in KINDS if k in model or k == missing)
    assert f"may lack `{missing}`" in warning and f"--friction {wanted}" in warning, warning
    best = [c for c in a.candidates if c.added == (missing,)]
    assert best and best[0].ratio is not None and best[0].ratio < ad.ADEQUACY_RATIO
    fric = np.arange(ident.base.rank, len(true))
    err = np.abs(fit.fit.values - true)[fric]
    assert np.max(err / fit.fit.std[fric]) > 5  # the white intervals miss
    assert np.median(a.std_model_error[fric] / fit.fit.std[fric]) > 4
    if covers:
        assert np.max(err / a.std_model_error[fric]) < 4


# ----------------------------------------------------------------- hardware-preset runs
def log_of(scenario: sc.Scenario, path) -> str:
    result = simulate(scenario, cache=False)
    assert result.status == "completed", result.message
    return str(write_mcap(result, path))


@pytest.fixture(scope="module")
def hardware(tmp_path_factory):
    """5 s of the excitation and 3 s of Appendix 6 on the hardware preset (passive damping
    0.002 N m s/rad), and Appendix 6 on a plant 20 % heavier."""
    folder = tmp_path_factory.mktemp("adequacy")
    ex = sc.load(shipped_scenarios()["identification"]).with_overrides({"duration": 5.0})
    pd_ff = sc.load(shipped_scenarios()["pd_ff"])
    val = {"plant.preset": "hardware", "duration": 3.0}
    return (
        log_of(ex, folder / "ident.mcap"),
        log_of(pd_ff.with_overrides(val), folder / "val.mcap"),
        log_of(pd_ff.with_overrides({**val, "plant.mass_scale": 1.2}), folder / "heavy.mcap"),
    )


def friction_rows(report):
    return [p for p in report.parameters if p.group in KINDS]


def test_hardware_run_with_the_plants_friction_is_adequate(ident, hardware):
    run, val, _ = hardware
    report = identify_log(
        run, IdentificationOptions(friction=KINDS), validation=val, identifier=ident
    ).report
    s = report.to_json()["summary"]
    assert s["model_adequate"] is True and s["warnings"] == []
    assert report.adequacy is not None and report.adequacy["std_inflation"] < 1.5
    for p in friction_rows(report):
        assert p.std_model_error is not None and p.std_model_error >= p.std
        assert abs(p.value - p.true) < 4 * p.std_model_error, p.name


def test_hardware_run_without_passive_is_flagged_and_names_it(ident, hardware):
    """The measured case of the issue: viscous and Coulomb only on a plant with passive
    damping: not adequate, `passive` named, the friction intervals widened to hold the
    truth (the white ones miss it)."""
    run, val, _ = hardware
    report = identify_log(
        run,
        IdentificationOptions(friction=("viscous", "coulomb")),
        validation=val,
        identifier=ident,
    ).report
    s = report.to_json()["summary"]
    assert s["model_adequate"] is False
    assert any(
        "`passive`" in w and "--friction viscous,coulomb,passive" in w for w in s["warnings"]
    ), s["warnings"]
    rows = friction_rows(report)
    assert max(abs(p.value - p.true) / p.std for p in rows) > 5
    for p in rows:
        assert p.std_model_error is not None and p.std_model_error > 3 * p.std, p.name
        assert abs(p.value - p.true) < 4 * p.std_model_error, p.name


def test_hardware_run_without_coulomb_names_it(ident, hardware):
    run, _, _ = hardware
    report = identify_log(
        run, IdentificationOptions(friction=("viscous", "passive")), identifier=ident
    ).report
    assert report.model_adequate is False
    assert any("`coulomb`" in w for w in report.warnings), report.warnings


def test_validation_on_another_plant_disagrees(ident, hardware):
    """The fit is adequate on its own log; the validation run's plant is 20 % heavier: its
    residual stands far above its noise, the rule's validation clause fails."""
    run, _, heavy = hardware
    report = identify_log(
        run, IdentificationOptions(friction=KINDS), validation=heavy, identifier=ident
    ).report
    assert report.model_adequate is False
    assert report.adequacy is not None and report.adequacy["failed"] == ["validation"]
    assert any(w.startswith("validation residual") for w in report.warnings)


def test_cli_json_carries_the_verdict(hardware, tmp_path, capsys):
    from veloce_mj.cli import main

    run, _, _ = hardware
    out = tmp_path / "o"
    code = main(["identify", run, "--friction", "viscous,coulomb", "--out", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    report = json.loads(captured.out)
    assert report["summary"]["model_adequate"] is False
    assert any("passive" in w for w in report["summary"]["warnings"])
    for p in report["parameters"]:
        assert p["std"] is not None and p["std_model_error"] >= p["std"]
    assert "not adequate" in (out / "identification.md").read_text()
    saved = json.loads((out / "identified_model.json").read_text())["identification"]
    assert saved["model_adequate"] is False and len(saved["std_model_error"]["friction"]) == 8


@pytest.mark.parametrize(
    "effect",
    [
        # cogging in the slow step: its plant is a loop compilation of its own
        pytest.param(
            {"plant.cogging_torque": 0.05, "plant.cogging_periods": 12}, marks=pytest.mark.slow
        ),
        {"plant.screw_friction": 2.0},
    ],
    ids=["cogging", "screw_friction"],
)
def test_hardware_run_with_an_effect_no_friction_kind_models(ident, tmp_path, effect):
    """Cogging (0.05 N m, 12 periods per revolution) or the screw's friction (2 N) on the
    hardware preset, identified with every friction kind: not adequate, no kind named (none
    explains the residual), the actuated joints' friction intervals widened to hold the
    truth (``passive``, the screw's rotation damped among others, takes the screw's
    friction: a bias no interval holds, the warning is what tells)."""
    ex = sc.load(shipped_scenarios()["identification"])
    run = log_of(ex.with_overrides({"duration": 4.0, **effect}), tmp_path / "run.mcap")
    report = identify_log(run, IdentificationOptions(friction=KINDS), identifier=ident).report
    assert report.model_adequate is False
    (warning,) = report.warnings
    assert "no friction kind left out explains it" in warning, warning
    for p in friction_rows(report):
        if p.group == "passive":
            continue
        assert p.std_model_error is not None and p.std_model_error > 3 * p.std, p.name
        assert abs(p.value - p.true) < 4 * p.std_model_error, p.name
