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
    (
        GOOD + "[output]\nplot_window = [0, inf]\n",
        "output.plot_window: expected [t1, t2] in s with 0 <= t1 < t2, both finite",
    ),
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


def test_a_byte_order_mark_is_accepted(tmp_path):
    """A UTF-8 byte-order mark, as Windows editors write it, is not part of the document."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + GOOD.encode())
    s = sc.load(path)
    assert s.text == GOOD and s["simulation"]["control_period"] == 1e-3


@pytest.mark.parametrize("depth", [3000, 100000])
def test_a_document_nested_too_deeply_is_one_line(tmp_path, depth):
    """Nesting beyond the parser's recursion limit is a syntax error, not a RecursionError."""
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(ScenarioError, match=r"deep\.toml: TOML syntax error: nested too deeply"):
        sc.load(path)


def test_cli_refuses_a_deep_document_with_exit_2(tmp_path):
    path = tmp_path / "deep.toml"
    path.write_text("x = " + "[" * 3000 + "]" * 3000 + "\n")
    proc = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "run", str(path)], capture_output=True, text=True
    )
    assert proc.returncode == 2, proc.stderr
    assert "nested too deeply" in proc.stderr and "Traceback" not in proc.stderr


@pytest.mark.parametrize(
    "table, key",
    [
        ('name = "a\\u0000b"', "name"),
        ('name = "run\\nnext"', "name"),
        ('name = "t"\n[output]\ndir = "out\\u0000put"', "output.dir"),
        ('name = "t"\n[output]\ndir = "out\\u001b[2J"', "output.dir"),
    ],
)
def test_control_characters_in_names_and_folders_are_refused(tmp_path, table, key):
    """A name or folder that becomes a path holds no control character (a NUL byte made
    the run's folder an internal error)."""
    path = tmp_path / "c.toml"
    path.write_text(table + "\n" + GOOD.replace('name = "t"\n', "", 1))
    with pytest.raises(ScenarioError, match=rf"c\.toml: {key}: expected"):
        sc.load(path)


def test_a_control_delay_as_long_as_the_trajectory_is_refused_before_any_work():
    """Without a duration the run is the trajectory's (10501 ticks of Appendix 6 at 1 ms): a
    longer delay line is refused in one line, before anything is allocated (1e9 periods
    asked for 30 GiB)."""
    from veloce_mj.engine.simulation import simulate

    for delay in (10501, 1e9):
        s = sc.validate({**sc.load("pd_ff").raw, "plant": {"control_delay": delay}}, "t.toml")
        with pytest.raises(ScenarioError, match="plant.control_delay: .* not shorter than the run"):
            simulate(s)


def test_a_trajectory_too_long_for_the_memory_is_refused_before_any_work():
    """Without a duration the run lasts the trajectory's segments times its period: a
    period of 1e3 s makes Appendix 6 a 21000 s run (a MemoryError at allocation before)."""
    from veloce_mj.engine.simulation import simulate

    s = sc.validate(
        {**sc.load("pd_ff").raw, "trajectory": {"name": "appendix6", "period": 1e3}}, "t"
    )
    with pytest.raises(ScenarioError, match=r"trajectory.period: a 21000 s run .* needs about"):
        simulate(s)
