"""Identification from logs the project makes itself (issue 19, reduced sizes): a noise-free
multibody run, a hardware-preset run (friction), the identified feed-forward in scenarios,
and the one-line refusals of bad input through the command line (exit 2)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from veloce_mj.dynamics import identified_parameters as parameters_file
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import cached_feedforward, clear_feedforward_cache, simulate
from veloce_mj.identification import IdentificationOptions, Identifier, identify_log
from veloce_mj.identification.truth import plant_truth, truth_parameters
from veloce_mj.outputs.mcap import write_mcap
from veloce_mj.resources import shipped_scenarios

KINDS = ("viscous", "coulomb", "passive")


def excitation(**overrides: object) -> sc.Scenario:
    return sc.load(shipped_scenarios()["identification"]).with_overrides(overrides)


def log_of(scenario: sc.Scenario, path) -> str:
    result = simulate(scenario, cache=False)
    assert result.status == "completed", result.message
    return str(write_mcap(result, path))


@pytest.fixture(scope="module")
def ident() -> Identifier:
    return Identifier()


@pytest.fixture(scope="module")
def hardware_logs(tmp_path_factory):
    """8 s of the excitation and 3 s of Appendix 6 on the hardware preset (seed 0: the same
    plant, parameter error included)."""
    folder = tmp_path_factory.mktemp("hw")
    run = log_of(excitation(duration=8.0), folder / "ident.mcap")
    pd_ff = sc.load(shipped_scenarios()["pd_ff"])
    val = log_of(
        pd_ff.with_overrides({"plant.preset": "hardware", "duration": 3.0}), folder / "val.mcap"
    )
    return run, val


def test_noise_free_multibody_run_recovers_the_well_excited_parameters(ident, tmp_path):
    """10 s of the excitation on the ideal multibody plant (physics step 0.25 ms: the
    integrator's half-step offsets are what limits the figure at 0.5 ms): every base
    parameter carrying >= 0.5 % of the torque within 1 % of the MJCF's value."""
    log = log_of(
        excitation(duration=10.0, **{"plant.preset": "ideal", "simulation.timestep": 2.5e-4}),
        tmp_path / "ideal.mcap",
    )
    report = identify_log(log, IdentificationOptions(), identifier=ident).report
    well = [p for p in report.parameters if p.well_excited]
    assert len(well) >= 17
    errors = {p.name: p.relative_error for p in well if p.relative_error is not None}
    assert max(errors.values()) < 0.01, errors
    # the ones not well excited: the rods' spin inertias and the zero (symmetric) ones
    for p in report.parameters:
        if not p.well_excited:
            assert p.name.endswith(".Izz") or p.true is not None and abs(p.true) < 1e-12, p.name
    run = report.identification
    assert run.noise_floor_nm is not None and run.rmse_nm <= 1.05 * run.noise_floor_nm


def test_hardware_run_recovers_friction_and_predicts_a_validation_run(ident, hardware_logs):
    """Hardware preset (quantized encoder, filtered velocity, delay, torque loop, passive
    damping, 10 % parameter error): viscous, Coulomb and passive friction within 10 % of
    the plant's values; validation residual within 2x its noise floor."""
    run, val = hardware_logs
    report = identify_log(
        run, IdentificationOptions(friction=KINDS), validation=val, identifier=ident
    ).report
    fric = [p for p in report.parameters if p.group in KINDS]
    assert len(fric) == 9
    for p in fric:
        assert p.relative_error is not None and p.relative_error < 0.10, (p.name, p.value)
    assert report.validation is not None and report.validation.ratio is not None
    assert report.validation.ratio < 2.0, report.validation.to_json()
    assert report.timing_s["total"] < 30


def test_identified_feedforward_runs_in_a_scenario(ident, tmp_path):
    """feedforward_model = "identified" with the true values is Pinocchio's feed-forward
    (1e-9); a changed file changes it (its content hash keys the caches)."""
    pd_ff = sc.load(shipped_scenarios()["pd_ff"]).with_overrides({"duration": 0.5})
    truth = plant_truth(ident.regressor, pd_ff.data)
    assert truth is not None
    path = parameters_file.write(
        tmp_path / "true.json", truth_parameters(ident.regressor, ident.base, truth)
    )
    s = pd_ff.with_overrides(
        {"controller.feedforward_model": "identified", "controller.feedforward_params": str(path)}
    )
    result = simulate(s, cache=False)
    assert result.status == "completed"
    from veloce_mj.engine.simulation import build_trajectory

    traj = build_trajectory(s, 1e-3)
    _, ff_id = cached_feedforward("identified", ident.regressor.params, traj, None, False, path)
    _, ff_pin = cached_feedforward("pinocchio", ident.regressor.params, traj, None, False)
    np.testing.assert_allclose(ff_id, ff_pin, rtol=0, atol=1e-9 * np.max(np.abs(ff_pin)))
    clear_feedforward_cache()
    data = json.loads(path.read_text())
    data["base"]["values"] = [1.1 * v for v in data["base"]["values"]]
    path.write_text(json.dumps(data))
    _, ff_new = cached_feedforward("identified", ident.regressor.params, traj, None, False, path)
    assert np.max(np.abs(ff_new - ff_id)) > 1e-3


# ----------------------------------------------------------------- the command line
def cli(argv: list[str], capsys) -> tuple[int, str, str]:
    from veloce_mj.cli import main

    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_a_disk_that_fills_during_identify_is_one_line_exit_2(
    hardware_logs, tmp_path, capsys, monkeypatch
):
    """``veloce identify`` with every output file failing as a full disk does (ENOSPC;
    tests/test_full_disk.py covers the other commands): exit 2, one line naming the path,
    no file left in the folder."""
    from helpers import full_disk

    run, _ = hardware_logs
    out = tmp_path / "o"
    full_disk(monkeypatch, out)
    code, _, err = cli(["identify", run, "--out", str(out)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "No space left on device" in lines[0], err
    assert str(out) in lines[0]
    assert not [p for p in out.rglob("*") if p.is_file()]


def test_cli_identify_writes_the_parameters_file(hardware_logs, tmp_path, capsys):
    run, val = hardware_logs
    code, out, err = cli(
        ["identify", run, "--friction", "viscous,coulomb,passive", "--validate", val,
         "--out", str(tmp_path / "o"), "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert report["base_parameters"] == 47 and report["friction"] == list(KINDS)
    assert report["validation_run"]["ratio_to_noise_floor"] < 2
    # the verdict (summary.model_adequate, summary.warnings: contracts) on the plant's friction
    assert report["summary"]["model_adequate"] is True and report["summary"]["warnings"] == []
    assert all(p["std_model_error"] >= p["std"] for p in report["parameters"])
    params = parameters_file.read(tmp_path / "o" / parameters_file.FILE_NAME)
    assert len(params.values) == 47 and len(params.friction_values) == 9
    assert (tmp_path / "o" / "identification.md").read_text().startswith("# Identification")
    # the file feeds a scenario run
    (tmp_path / "s.toml").write_text(
        'name = "s"\nduration = 0.2\n[controller]\nname = "pd_ff"\n'
        'feedforward_model = "identified"\n'
        f'feedforward_params = "{tmp_path / "o" / parameters_file.FILE_NAME}"\n'
        '[trajectory]\nname = "appendix6"\n[plant]\npreset = "hardware"\n'
    )
    code, _, err = cli(
        ["run", str(tmp_path / "s.toml"), "--no-plots", "--no-mcap", "--out", str(tmp_path / "r")],
        capsys,
    )
    assert code == 0, err


def one_line_exit_2(code: int, err: str, progress: bool = False) -> None:
    """Exit 2 with one error line (after the run's progress lines when ``progress``)."""
    assert code == 2, err
    lines = err.strip().splitlines()
    assert lines[-1].startswith("veloce: error: ") and "Traceback" not in err, err
    assert progress or len(lines) == 1, err


def test_cli_refuses_bad_logs_in_one_line(tmp_path, capsys):
    code, _, err = cli(["identify", str(tmp_path / "none.mcap")], capsys)
    one_line_exit_2(code, err)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    code, _, err = cli(["identify", str(tmp_path / "junk.mcap")], capsys)
    one_line_exit_2(code, err)
    # an MCAP of a run with no recorded channel (only its metadata)
    from mcap.writer import Writer

    with open(tmp_path / "empty.mcap", "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("run", {"status": "completed", "rows": "5"})
        w.finish()
    code, _, err = cli(["identify", str(tmp_path / "empty.mcap")], capsys)
    one_line_exit_2(code, err)
    code, _, err = cli(["identify", str(tmp_path / "empty.mcap"), "--friction", "stribeck"], capsys)
    one_line_exit_2(code, err)
    assert "stribeck" in err


def test_cli_refuses_short_and_unexciting_runs(tmp_path, capsys):
    short = log_of(excitation(duration=0.6, **{"plant.preset": "ideal"}), tmp_path / "s.mcap")
    code, _, err = cli(["identify", short, "--out", str(tmp_path / "o")], capsys)
    one_line_exit_2(code, err)
    assert "too short" in err
    z_only = sc.validate(
        {
            "name": "z",
            "controller": {"name": "pd_ff"},
            "trajectory": {"points": [[0, 0, -0.62, 0], [0, 0, -0.68, 0]] * 4, "period": 0.5},
        }
    )
    log = log_of(z_only, tmp_path / "z.mcap")
    code, _, err = cli(["identify", log, "--out", str(tmp_path / "o")], capsys)
    one_line_exit_2(code, err)
    assert "not identifiable" in err and "rod" in err


def test_scenario_with_parameters_of_another_model_is_refused(ident, tmp_path, capsys):
    truth = plant_truth(ident.regressor, sc.load(shipped_scenarios()["pd_ff"]).data)
    assert truth is not None
    p = truth_parameters(ident.regressor, ident.base, truth, model_sha256="ab" * 32)
    path = parameters_file.write(tmp_path / "other.json", p)
    text = (
        'name = "x"\n[controller]\nname = "pd_ff"\nfeedforward_model = "identified"\n'
        f'feedforward_params = "{path}"\n[trajectory]\nname = "single_move"\n'
    )
    (tmp_path / "x.toml").write_text(text)
    run = ["run", str(tmp_path / "x.toml"), "--no-plots", "--out", str(tmp_path / "r")]
    code, _, err = cli(run, capsys)
    one_line_exit_2(code, err, progress=True)
    assert "another model" in err
    (tmp_path / "y.toml").write_text(text.replace(f'feedforward_params = "{path}"\n', ""))
    code, _, err = cli([*run[:1], str(tmp_path / "y.toml"), *run[2:]], capsys)
    one_line_exit_2(code, err, progress=True)
    assert "feedforward_params" in err


def test_a_cutoff_below_one_cycle_over_the_log_is_refused(hardware_logs, tmp_path, capsys):
    """``--cutoff 1e-300`` reached a singular Butterworth design (LinAlgError, internal
    error): a cut-off below one cycle over the log (or above 0.4 x its rate) is one line
    naming the range, exit 2."""
    run, _ = hardware_logs
    for cutoff in ("1e-300", "0.05", "1e6"):
        code, _, err = cli(["identify", run, "--cutoff", cutoff, "--out", str(tmp_path)], capsys)
        assert code == 2 and "must lie in [" in err and "one cycle over the log" in err, err
