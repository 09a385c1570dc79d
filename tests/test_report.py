"""`veloce report --quick`: runs on shortened trajectories and produces every table (issue 6).

The run lengths and the figure sweeps are shortened further here (module constants read in
the main process when the tasks are built) so that the test stays short on 2 cores.
"""

from __future__ import annotations

import argparse

import pytest

from veloce_mj import report
from veloce_mj.cli import report as cli_report


@pytest.fixture
def short_report(monkeypatch):
    monkeypatch.setattr(report, "QUICK_DURATION", 0.6)
    monkeypatch.setattr(report, "CHECK_STEPS", (2.5e-4, 1e-4))
    monkeypatch.setattr(report, "FIG53_TARGETS_MM", (-50.0, 50.0))
    monkeypatch.setattr(report, "FIG615_BETAS", (0.75, 1.0))


def test_report_quick_produces_every_table(tmp_path, short_report, capsys):
    parser = argparse.ArgumentParser()
    cli_report.register(parser.add_subparsers())
    out = tmp_path / "rep"
    args = parser.parse_args(["report", "--quick", "--out", str(out), "--jobs", "2", "--quiet"])
    assert args.handler(args) == 0
    text = (out / "report.md").read_text()
    assert "QUICK MODE" in text
    for number in ("5.3", "5.4", "6.2", "6.3"):
        assert f"## Table {number}:" in text
        assert f"### Table {number} at every control period" in text
    for label in (
        "IO",
        "FO",
        "IO adaptation",
        "FO adaptation",
        "FO filter",
        "PD-FF baseline",
        "ratio FO / IO",
        "Physics-step check",
        "Fig 5.3",
        "Fig 6.15",
        "Where we differ from the thesis",
    ):
        assert label in text
    # thesis' printed values next to ours, every period, both error references for MRAC
    assert "0.3984" in text and "0.2487" in text and "99.790" in text and "34.611" in text
    for p in ("| 1 |", "| 0.5 |", "| 0.2 |", "| 0.1 |"):
        assert p in text
    assert "| IO | q_m |" in text and "| IO | q_d |" in text
    assert "**error**" not in text and "**diverged**" not in text
    for fig in (
        "fig5_3_single_moves.png",
        "fig6_15_beta.png",
        "mrac_pd_io/cartesian_error.png",
        "mrac_pd_io/error_vs_reference_model.png",
        "l1_ff_fo_filter_payload/torques.png",
    ):
        assert (out / "plots" / fig).stat().st_size > 1000
    assert "wrote" in capsys.readouterr().out


def test_override_keeps_unset_defaults():
    from veloce_mj import scenario

    s = scenario.load(report.scenario_dir() / "l1_ff_io.toml")
    o = report.override(
        s,
        {
            **report.period_overrides(5e-4),
            "duration": 1.0,
            "controller.params.adaptation_order": 0.75,
        },
    )
    assert o["simulation"]["control_period"] == 5e-4
    assert o["simulation"]["timestep"] == 1e-4
    assert o["simulation"]["record_every"] == 2
    assert o["controller"]["params"]["adaptation_order"] == 0.75
    assert o["controller"]["params"]["k"] == 3000.0
