"""Physics-step convergence check (:mod:`veloce_mj.engine.convergence`, ``veloce run
--convergence``): the pure helpers against hand values, and the flag's files and exit codes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from veloce_mj.cli import main
from veloce_mj.engine import convergence as cv
from veloce_mj.engine import scenario as sc
from veloce_mj.errors import ScenarioError
from veloce_mj.resources import model_dir, scenario_file


def test_halved_halves_the_scenario_step_or_the_model_step() -> None:
    own = sc.load(scenario_file("l1_ff_io"))
    assert own["simulation"]["timestep"] == pytest.approx(1e-4)
    half = cv.halved(own)
    assert half["simulation"]["timestep"] == pytest.approx(5e-5)
    assert half["simulation"]["control_period"] == own["simulation"]["control_period"]
    assert half.overrides == {"simulation.timestep": pytest.approx(5e-5)}
    shipped = sc.load(scenario_file("pd_ff"))
    assert shipped["simulation"]["timestep"] is None
    h = cv.model_timestep()
    assert cv.halved(shipped)["simulation"]["timestep"] == pytest.approx(h / 2)
    assert cv.halved(shipped, default=1e-3)["simulation"]["timestep"] == pytest.approx(5e-4)
    twice = cv.halved(cv.halved(shipped))
    assert twice["simulation"]["timestep"] == pytest.approx(h / 4)


def test_model_timestep_reads_the_option_and_refuses_a_bad_file(tmp_path: Path) -> None:
    assert cv.model_timestep(model_dir() / "veloce.xml") == cv.model_timestep()
    bare = tmp_path / "bare.xml"
    bare.write_text("<mujoco><worldbody/></mujoco>")
    assert cv.model_timestep(bare) == 0.002  # MuJoCo's default
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco>")
    with pytest.raises(ScenarioError, match="bad.xml"):
        cv.model_timestep(bad)


def test_metric_changes_compares_shared_numbers_only() -> None:
    a = {"rmse_cartesian_mm": 2.0, "max_torque_nm": 1.0, "status": "completed", "t2_s": 1.0}
    b = {"rmse_cartesian_mm": 2.02, "max_torque_nm": 1.0, "status": "completed", "t2_s": 2.0}
    a["only_a_mm"] = 1.0
    a["saturated"] = True  # a bool is not a figure
    b["saturated"] = False
    changes = cv.metric_changes(a, b)
    assert list(changes) == ["rmse_cartesian_mm", "max_torque_nm"]
    assert changes["rmse_cartesian_mm"] == pytest.approx(0.01)
    assert changes["max_torque_nm"] == 0.0


def test_relative_change_edges() -> None:
    assert cv.relative_change(-2.0, -1.0) == pytest.approx(0.5)
    assert cv.relative_change(0.0, 0.0) == 0.0
    assert math.isnan(cv.relative_change(0.0, 1.0))
    assert math.isnan(cv.relative_change(math.nan, 1.0))
    assert math.isnan(cv.relative_change(1.0, math.inf))


def test_richardson_removes_the_leading_term() -> None:
    # f(h) = 1 + 3 h (order 1) and g(h) = 1 + 3 h^2 (order 2), h = 0.1
    assert cv.richardson(1.3, 1.15) == pytest.approx(1.0)
    assert cv.richardson(1.03, 1.0075, order=2) == pytest.approx(1.0)


def test_convergence_report_fields_and_verdict() -> None:
    a = {"rmse_cartesian_mm": 1.0, "max_torque_nm": 2.0}
    b = {"rmse_cartesian_mm": 1.01, "max_torque_nm": 2.5}
    rep = cv.convergence_report("x", 5e-4, a, b)
    assert rep["timestep_s"] == 5e-4 and rep["half_timestep_s"] == 2.5e-4
    assert rep["converged"] is True  # judged by RMSE_c only
    assert rep["primary_relative_change_fraction"] == pytest.approx(0.01)
    row = rep["metrics"]["max_torque_nm"]
    assert row == {
        "at_h": 2.0,
        "at_half_h": 2.5,
        "relative_change_fraction": pytest.approx(0.25),
        "richardson": pytest.approx(3.0),
    }
    assert not cv.convergence_report("x", 5e-4, a, b, tolerance=0.005)["converged"]
    diverged = cv.convergence_report("x", 5e-4, a, b, status=("completed", "diverged"))
    assert not diverged["converged"]
    lines = cv.format_report(rep)
    assert lines[-1].endswith("converged") and "+1.000 %" in lines[-1]
    assert any(line.split()[0] == "max_torque_nm" for line in lines[2:-1])
    json.dumps(rep)  # plain JSON


def test_verdicts_from_the_step_change_and_the_sensitivity() -> None:
    """converged below the tolerance; above it, sensitive when within 2x the larger
    sensitivity change, else not converged; a run that did not complete: diverged."""
    assert cv.verdict(0.019, True, 0.02, None) == "converged"
    assert cv.verdict(-0.04, True, 0.02, None) == "not converged"
    assert cv.verdict(-0.04, True, 0.02, 0.021) == "sensitive"
    assert cv.verdict(-0.04, True, 0.02, 0.019) == "not converged"
    assert cv.verdict(0.0, False, 0.02, None) == "diverged"
    a, b = {"rmse_cartesian_mm": 1.0}, {"rmse_cartesian_mm": 0.96}
    rep = cv.convergence_report("x", 1e-4, a, b, sensitivity=0.045)
    assert (rep["verdict"], rep["converged"]) == ("sensitive", False)
    assert rep["sensitivity_relative_change_fraction"] == 0.045
    lines = cv.format_report(rep)
    assert lines[-2].endswith(": sensitive") and "judge this figure over seeds" in lines[-1]
    assert cv.format_report(cv.convergence_report("x", 1e-4, a, b))[-1].endswith("NOT converged")


def test_a_change_that_scatters_at_h4_is_sensitive_one_that_shrinks_is_not() -> None:
    """The h / 4 rule: a change at h / 4 of the opposite sign and at least half the size of
    the change at h / 2 is scatter ("sensitive"); a step error shrinks keeping its sign
    (first order: to 1/2, second: 1/4) and stays "not converged", with h / 2 called
    converged when its own change is within the tolerance. The measured case of
    docs/convergence.md, l1_ff_fo_adaptation on the hardware plant (0.5313, 0.5565,
    0.5522 mm at h, h / 2, h / 4: +4.74 %, then -0.77 %), is "not converged" at h and
    converged at h / 2."""
    assert cv.verdict(0.0474, True, 0.02, 0.0008, quarter_change=-0.053) == "sensitive"
    assert cv.verdict(0.0474, True, 0.02, 0.0008, quarter_change=-0.0240) == "sensitive"
    assert cv.verdict(0.0474, True, 0.02, 0.0008, quarter_change=-0.0230) == "not converged"
    assert cv.verdict(0.0474, True, 0.02, 0.0008, quarter_change=0.0237) == "not converged"
    assert cv.verdict(-0.08, True, 0.02, None, quarter_change=-0.09) == "not converged"
    assert not cv.scatters(0.05, math.nan)
    a, b = {"rmse_cartesian_mm": 0.5313}, {"rmse_cartesian_mm": 0.5565}
    measured = {"rmse_cartesian_mm": 0.5522, "status": "completed"}
    rep = cv.convergence_report("x", 1e-4, a, b, sensitivity=0.0008, quarter=measured)
    assert rep["verdict"] == "not converged" and rep["converged_at_half_h"] is True
    assert rep["quarter_timestep_s"] == 2.5e-5
    assert rep["quarter_step_relative_change_fraction"] == pytest.approx(0.5522 / 0.5565 - 1)
    assert cv.format_report(rep)[-1] == (
        "  at h/4 = 2.5e-05 s it moves -0.773 % from h/2: h/2 is converged; "
        "run this scenario at timestep = 5e-05 s"
    )
    scatter = {"rmse_cartesian_mm": 0.5565 * (1 - 0.03), "status": "completed"}
    rep = cv.convergence_report("x", 1e-4, a, b, sensitivity=0.0008, quarter=scatter)
    assert rep["verdict"] == "sensitive" and rep["converged_at_half_h"] is False
    assert "it scatters as the step shrinks" in cv.format_report(rep)[-1]
    slow = {"rmse_cartesian_mm": 0.5565 * 1.03, "status": "completed"}
    rep = cv.convergence_report("x", 1e-4, a, b, sensitivity=0.0008, quarter=slow)
    assert rep["verdict"] == "not converged" and rep["converged_at_half_h"] is False
    assert cv.format_report(rep)[-1].endswith("from h/2")
    diverged = {"rmse_cartesian_mm": math.nan, "status": "diverged"}
    rep = cv.convergence_report("x", 1e-4, a, b, sensitivity=0.0008, quarter=diverged)
    assert rep["verdict"] == "diverged" and rep["status_at_quarter_h"] == "diverged"
    json.dumps(rep)  # plain JSON (NaN as JSON's NaN)


class FakeRun:
    """A completed run whose RMSE_c is given (what check() reads of a SimulationResult)."""

    status, timestep = "completed", None

    def __init__(self, rmse: float) -> None:
        self.rmse = rmse

    def metrics(self, window: object = None) -> dict[str, float]:
        return {"rmse_cartesian_mm": self.rmse}


def test_check_runs_h4_only_when_neither_tolerance_nor_sensitivity_explains_the_change(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """check(): h / 2, then the two sensitivity runs, then h / 4, each only when the verdict
    so far is "not converged" (fake runs whose RMSE_c is a function of the step)."""
    from veloce_mj.engine import simulation

    def run(rmse_of_step: dict[float, float]) -> tuple[dict, list[float]]:
        steps: list[float] = []

        def fake_simulate(scenario: sc.Scenario, **kw: object) -> FakeRun:
            h = scenario.data["simulation"]["timestep"]
            steps.append(h)
            return FakeRun(rmse_of_step.get(h, 1.0))

        monkeypatch.setattr(simulation, "simulate", fake_simulate)
        s = sc.load("pd_ff").with_overrides({"simulation.timestep": 5e-4})
        report, _ = cv.check(s, FakeRun(1.0))
        return report, steps

    report, steps = run({2.5e-4: 1.001})
    assert steps == [2.5e-4] and report["quarter_timestep_s"] is None
    report, steps = run({2.5e-4: 1.10, 1.25e-4: 1.099})
    assert steps == [2.5e-4, 5e-4, 5e-4, 1.25e-4]
    assert report["converged_at_half_h"] is True and report["verdict"] == "not converged"
    report, steps = run({2.5e-4: 1.10, 1.25e-4: 1.02})
    assert report["verdict"] == "sensitive"


def test_seed_judgement_is_the_change_of_the_seed_mean() -> None:
    """Closed form: three seeds whose single changes scatter (+10 %, -10 %, 0 %) around an
    unmoved mean; a step error of +5 % on every seed moves the mean by +5 % (exact to
    1e-12); an incomplete run is never converged; fewer than two seeds are refused."""
    judged = cv.seed_judgement([4, 5, 6], [1.0, 2.0, 3.0], [1.1, 1.8, 3.0], completed=True)
    assert judged["relative_change_fractions"] == pytest.approx([0.1, -0.1, 0.0], abs=1e-12)
    assert judged["mean_relative_change_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert judged["sd_relative_change_fraction"] == pytest.approx(0.1, abs=1e-12)
    assert judged["seed_mean_relative_change_fraction"] == pytest.approx(-0.1 / 6, abs=1e-12)
    assert judged["seed_mean_standard_error_fraction"] == pytest.approx(1 / math.sqrt(3) / 2)
    assert judged["converged_over_seeds"] and judged["seeds"] == [4, 5, 6]
    shifted = cv.seed_judgement([0, 1], [1.0, 3.0], [1.05, 3.15], completed=True)
    assert shifted["seed_mean_relative_change_fraction"] == pytest.approx(0.05, abs=1e-12)
    assert not shifted["converged_over_seeds"]  # 5 % > the 2 % tolerance
    assert not cv.seed_judgement([0, 1], [1.0, 1.0], [1.0, 1.0], completed=False)[
        "converged_over_seeds"
    ]
    with pytest.raises(ValueError, match="two or more seeds"):
        cv.seed_judgement([0], [1.0], [1.0], completed=True)
    json.dumps(judged)


def test_check_judges_over_seeds_only_a_figure_not_converged_run_by_run(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """check(seeds=3): a converged figure runs nothing more (over_seeds None); a scattering
    one runs the scenario's next two seeds at h and h/2, in that order, and judges the
    seed mean (fake runs whose RMSE_c is a function of seed and step)."""
    from veloce_mj.engine import simulation

    def run(figure: dict[tuple[int, float], float]) -> tuple[dict, list[tuple[int, float]]]:
        calls: list[tuple[int, float]] = []

        def fake_simulate(scenario: sc.Scenario, **kw: object) -> FakeRun:
            key = (scenario.data["seed"], scenario.data["simulation"]["timestep"])
            calls.append(key)
            return FakeRun(figure.get(key, 1.0))

        monkeypatch.setattr(simulation, "simulate", fake_simulate)
        s = sc.load("pd_ff").with_overrides({"simulation.timestep": 5e-4, "seed": 7})
        report, _ = cv.check(s, FakeRun(1.0), seeds=3)
        return report, calls

    report, calls = run({})
    assert calls == [(7, 2.5e-4)] and report["over_seeds"] is None
    # seed 7 moves +10 % at h/2 and scatters at h/4; seeds 8 and 9 move -5 % each
    scatter = {(7, 2.5e-4): 1.10, (7, 1.25e-4): 1.02, (8, 2.5e-4): 0.95, (9, 2.5e-4): 0.95}
    report, calls = run(scatter)
    assert report["verdict"] == "sensitive"
    assert calls[-4:] == [(8, 5e-4), (8, 2.5e-4), (9, 5e-4), (9, 2.5e-4)]
    judged = report["over_seeds"]
    assert judged["seeds"] == [7, 8, 9] and judged["at_half_h"] == [1.10, 0.95, 0.95]
    assert judged["seed_mean_relative_change_fraction"] == pytest.approx(0.0, abs=1e-12)
    assert judged["converged_over_seeds"]
    assert cv.format_report(report)[-1].endswith("converged over seeds")


def test_perturbed_raises_the_effective_viscous_friction() -> None:
    """The perturbation adds to the preset's value (0.1 N m s/rad in the hardware preset),
    never replaces it, and is 0 + 1e-9 on the ideal plant."""
    s = sc.load("pd_ff")
    hw = s.with_overrides({"plant.preset": "hardware"})
    assert cv.perturbed(hw, 2).data["plant"]["viscous_friction"] == 0.1 + 2e-9
    assert cv.perturbed(s).data["plant"]["viscous_friction"] == 1e-9


def test_run_convergence_writes_its_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    argv = ["run", "pd_ff", "--duration", "0.2", "--no-plots", "--no-mcap", "--quiet"]
    assert main([*argv, "--out", str(out), "--convergence"]) == 0
    rep = json.loads((out / "convergence.json").read_text())
    assert rep["scenario"] == "pd_ff"
    assert rep["timestep_s"] == pytest.approx(cv.model_timestep())
    assert rep["half_timestep_s"] == pytest.approx(rep["timestep_s"] / 2)
    assert (rep["status_at_h"], rep["status_at_half_h"]) == ("completed", "completed")
    metrics = json.loads((out / "metrics.json").read_text())  # the run at h
    assert rep["metrics"]["rmse_cartesian_mm"]["at_h"] == metrics["rmse_cartesian_mm"]
    assert "wall_time_s" not in rep["metrics"]
    printed = capsys.readouterr().out
    assert "rmse_cartesian_mm moves" in printed and "convergence.json" in printed


def test_run_convergence_bad_input_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["run", "pd_ff", "--duration", "0.2", "--no-plots", "--no-mcap", "--quiet"]
    assert main([*argv, "--out", str(tmp_path / "a"), "--convergence", "--live"]) == 2
    assert "--live" in capsys.readouterr().err
    text = (
        scenario_file("pd_ff")
        .read_text()
        .replace("control_period = 1e-3", "control_period = 3e-6\ntimestep = 1.5e-6")
    )
    tiny = tmp_path / "tiny.toml"
    tiny.write_text(text)
    assert main(["run", str(tiny), "--out", str(tmp_path / "b"), "--convergence"]) == 2
    assert "simulation.timestep" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()  # refused before the run
    assert main([*argv, "--out", str(tmp_path / "c"), "--convergence-seeds", "3"]) == 2
    assert "only with --convergence" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
    with pytest.raises(SystemExit) as exit_:
        main([*argv, "--out", str(tmp_path / "d"), "--convergence", "--convergence-seeds", "1"])
    assert exit_.value.code == 2
