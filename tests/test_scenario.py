"""Scenario parsing: every bad input gives one line naming the file and key, and exit 2."""

import subprocess
import sys

import pytest

from veloce_mj.engine import scenario as sc
from veloce_mj.engine.scenario import payload_schedule
from veloce_mj.errors import ScenarioError

GOOD = """
name = "t"
[controller]
name = "pd_ff"
[trajectory]
name = "appendix6"
"""

BAD = [
    ("", "name: missing"),
    ('name = "t"\n[trajectory]\nname = "appendix6"\n', "controller.name: missing"),
    (GOOD + "colour = 3\n", "colour: unknown key"),
    (GOOD.replace('name = "t"', 'name = "t"\nseed = -1'), "seed: expected >= 0"),
    (GOOD.replace('name = "t"', 'name = "t"\nseed = 1.5'), "seed: expected int"),
    (GOOD + "[simulation]\ncontrol_period = 0\n", "simulation.control_period: expected >= 1e-06"),
    (GOOD + "[simulation]\ncontrol_period = 'fast'\n", "expected int/float, got str"),
    (GOOD + "[simulation]\ntimestep = 4e-4\ncontrol_period = 1e-3\n", "a multiple of"),
    (GOOD + "[plant]\ntorque_limit = -1\n", "plant.torque_limit: expected > 0"),
    (GOOD + "[plant.payload]\nmass = 12.0\n", "plant.payload.mass: expected <= 10.0"),
    (GOOD + "[plant.payload]\nschedule = [[2.0, 1.0], [1.0, 0.0]]\n", "strictly increasing"),
    (GOOD + "[plant]\nmass_scale = true\n", "expected int/float, got bool"),
    (GOOD.replace('name = "appendix6"', "points = [[0, 0, -0.65]]"), "trajectory.points"),
    (
        GOOD.replace('name = "appendix6"', 'name = "x"\npoints = [[0,0,-0.6,0],[0,0,-0.65,0]]'),
        "exactly one of",
    ),
    (GOOD + "[output]\nplot_window = [3.0, 1.0]\n", "output.plot_window"),
    ("name = [", "TOML syntax error"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_bad_scenarios_raise_one_line_naming_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        sc.load(path)
    assert message in str(exc.value)
    assert str(path) in str(exc.value) and "\n" not in str(exc.value)


def test_missing_file():
    with pytest.raises(ScenarioError, match="scenario file not found"):
        sc.load("/nonexistent/x.toml")


def test_defaults_filled(tmp_path):
    path = tmp_path / "ok.toml"
    path.write_text(GOOD)
    s = sc.load(path)
    assert s["simulation"]["control_period"] == 1e-3
    assert s["plant"]["torque_limit"] == 127.0 and s["seed"] == 0
    assert s.text == GOOD
    s2 = s.with_overrides({"plant.payload.mass": 2.0, "duration": 3.0})
    assert s2["plant"]["payload"]["mass"] == 2.0 and s2["duration"] == 3.0
    with pytest.raises(ScenarioError, match="plant.payload.mass"):
        s.with_overrides({"plant.payload.mass": -2.0})


def test_payload_schedule_toggles(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text(GOOD + "[plant.payload]\nmass = 2.0\nstart = 2.0\ntoggle_period = 2.0\n")
    assert payload_schedule(sc.load(path), 10.5) == [
        (2.0, 2.0),
        (4.0, 0.0),
        (6.0, 2.0),
        (8.0, 0.0),
        (10.0, 2.0),
    ]


def test_cli_exit_code_2_without_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(GOOD + "[plant]\nfriction = 1\n")
    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "run", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert "plant.friction: unknown key" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
