"""Every script in ``examples/`` runs as a user would run it, and prints the right number.

Each example runs in a fresh process (``sys.executable``, working directory a temporary
folder outside the repository, outputs into a folder given as argument) and must exit 0; then
one number it prints is checked against a reference computed here independently of the
example (a closed form, a finite difference, a linear model), with the tolerance stated next
to it. A new example without a check fails :func:`test_every_example_has_a_check`.
"""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
import pytest
import scipy.signal

from veloce_mj.engine import scenario
from veloce_mj.resources import scenario_file
from veloce_mj.robot import kinematics
from veloce_mj.robot.model import VeloceModel
from veloce_mj.trajectory import named_trajectory

FloatArray = npt.NDArray[np.float64]
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))
NUM = r"([-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?)"  # a printed float


def number(pattern: str, text: str) -> float:
    """The float captured by ``pattern``'s first group in ``text`` (fails if absent)."""
    found = re.search(pattern, text)
    assert found, f"{pattern!r} not in the output:\n{text}"
    return float(found.group(1))


# --------------------------------------------------------------------------- references


def check_run_scenario(stdout: str, out: Path) -> None:
    """Printed RMSE = eq 24 recomputed from the errors the script saved (plain numpy)."""
    printed = number(r"rmse_cartesian_mm = " + NUM, stdout)
    e = np.loadtxt(out / "errors.csv", delimiter=",", skiprows=1)[:, 1:]
    rmse_mm = 1e3 * math.sqrt(float(np.mean(np.sum(e**2, axis=1))))
    assert printed == pytest.approx(rmse_mm, rel=1e-5)  # printed to 6 digits
    assert printed < 0.011  # gives 0.00745 mm (PD-FF, 2 s); bound 0.011 mm (1.5x)
    assert len(list(out.glob("*.png"))) >= 4


def check_compare_controllers(stdout: str, out: Path) -> None:
    """MRAC-PD's RMSE against q_d is its reference model's lag: ||FK(q_m) - X_d|| with q_m
    the continuous model omega0^2 / (s^2 + 2 delta omega0 s + omega0^2) driven by q_d."""
    printed = number(r"\| mrac_pd \| " + NUM, stdout)
    params = scenario.load(scenario_file("mrac_pd_io"))["controller"]["params"]
    w, d = params["omega0"], params["delta"]
    traj = named_trajectory("appendix6", 0.5, 1e-3, 2.0)
    q0 = traj.q[0]
    system = ([w * w], [1.0, 2.0 * d * w, w * w])
    q_m = np.column_stack(
        [scipy.signal.lsim(system, traj.q[:, j] - q0[j], traj.t)[1] + q0[j] for j in range(4)]
    )
    lag = 1e3 * np.linalg.norm(kinematics.fk(q_m, guess=traj.X) - traj.X, axis=1)
    # gives 3.1248 mm, the lag 3.1050 mm (0.64 % apart: the tracking of q_m); bound 1 %
    assert printed == pytest.approx(math.sqrt(float(np.mean(lag**2))), rel=0.01)
    assert (out / "table.md").read_text().count("\n") == 5


def check_fractional_filter(stdout: str, out: Path) -> None:
    """Step response of 1/s^0.5 at t = 1 s: exactly 1/Gamma(3/2) = 2/sqrt(pi)."""
    printed = number(r"step response at t = 1 s: " + NUM, stdout)
    # gives 1.128010, exact 1.128379 (3.3e-4 apart; Charef's y = 1 dB design); bound 5e-4
    assert printed == pytest.approx(2.0 / math.sqrt(math.pi), rel=5e-4)
    assert (out / "step.png").stat().st_size > 0


def potential_energy_gravity(X0: FloatArray, h: float = 1e-6) -> FloatArray:
    """G = dV/dq at pose X0 (4,) m by central differences of the potential energy V = -sum
    m_i g . c_i of every body of the MJCF (rad steps h), each perturbed pose assembled by
    forward kinematics: independent of both dynamics projections. (4,) N m."""
    vm = VeloceModel()
    data = mujoco.MjData(vm.mj)
    q0 = kinematics.ik(X0)

    def energy(q: FloatArray) -> float:
        data.qpos[:] = vm.configuration(kinematics.fk(q, guess=X0))
        mujoco.mj_kinematics(vm.mj, data)
        return -float(np.sum(vm.mj.body_mass * (data.xipos @ vm.mj.opt.gravity)))

    return np.array([(energy(q0 + h * e) - energy(q0 - h * e)) / (2 * h) for e in np.eye(4)])


def check_dynamics_compare(stdout: str, out: Path) -> None:
    """Pinocchio's gravity torque = the finite difference of the potential energy."""
    line = next(s for s in stdout.splitlines() if s.startswith("pinocchio"))
    printed = np.array([float(v) for v in line.split()[1:5]])
    expected = potential_energy_gravity(np.array([0.05, -0.03, -0.64, 0.01]))
    # gives 6.7e-10 N m from the difference before rounding to 6 decimals; bound 1e-6
    np.testing.assert_allclose(printed, expected, rtol=0.0, atol=1e-6)
    assert (out / "dynamics.json").is_file()


def check_custom_controller(stdout: str, out: Path) -> None:
    """The plain PD's RMSE = its quasi-static error J tau_needed / kp (tests/test_simulation)."""
    from test_simulation import cartesian_rmse_mm, make, quasi_static

    printed = number(r"plain_pd: rmse_cartesian_mm = " + NUM, stdout)
    traj, e_q = quasi_static(make())  # Appendix 6, T = 0.5 s, 1.5 s, kp 600 N m/rad
    # gives 0.551207 mm, quasi-static 0.5531 mm (0.34 % apart); bound 1 % (3x)
    assert printed == pytest.approx(cartesian_rmse_mm(traj, e_q), rel=0.01)
    assert (out / "summary.txt").is_file()


def check_plain_pd(stdout: str, out: Path) -> None:
    """The guide's controller is a plugin module: run as a script it only registers itself
    (its closed-loop number is custom_controller.py's); one tick of its law, loaded as a
    plugin, is kp (q_d - q) + kd (q_dot_d - q_dot) exactly."""
    from veloce_mj.control import controller as ctl
    from veloce_mj.trajectory import Trajectory

    assert stdout == ""
    ctl.load_plugin(str(EXAMPLES / "plain_pd.py"))
    pd = ctl.create("plain_pd", {"kp": 600.0, "kd": 4.0})
    q_d = np.tile([0.1, -0.2, 0.3, -0.4], (3, 1))
    v_d = np.tile([1.0, 2.0, -1.0, 0.5], (3, 1))
    z = np.zeros((3, 4))
    traj = Trajectory(1e-3 * np.arange(3, dtype=np.float64), z, z, z, q_d, v_d, z, z, 1.0)
    pd.reset(ctl.ControlContext(trajectory=traj, dt=1e-3))
    q, q_dot = np.array([0.0, -0.1, 0.35, -0.5]), np.array([0.5, 2.5, -1.0, 0.0])
    tau = pd(1e-3, q, q_dot)
    np.testing.assert_allclose(tau, 600.0 * (q_d[1] - q) + 4.0 * (v_d[1] - q_dot), rtol=1e-15)


CHECKS: dict[str, Callable[[str, Path], None]] = {
    "compare_controllers.py": check_compare_controllers,
    "custom_controller.py": check_custom_controller,
    "dynamics_compare.py": check_dynamics_compare,
    "fractional_filter.py": check_fractional_filter,
    "plain_pd.py": check_plain_pd,
    "run_scenario.py": check_run_scenario,
}


# --------------------------------------------------------------------------- tests


def test_every_example_has_a_check() -> None:
    assert SCRIPTS and sorted(CHECKS) == SCRIPTS


#: The examples that compile several laws in their fresh process run in the slow step (CI's
#: own step runs every example).
SLOW_SCRIPTS = {"compare_controllers.py", "custom_controller.py"}


@pytest.mark.parametrize(
    "script",
    [pytest.param(s, marks=pytest.mark.slow) if s in SLOW_SCRIPTS else s for s in SCRIPTS],
)
def test_example_runs_and_prints_the_reference_number(script: str, tmp_path: Path) -> None:
    out = tmp_path / "out"
    env = {k: v for k, v in os.environ.items() if k != "VELOCE_PLUGINS"}
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), str(out)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-4000:]
    if script != "plain_pd.py":  # the plugin module takes no output folder
        assert out.is_dir()
    CHECKS[script](proc.stdout, out)


@pytest.mark.parametrize("script", sorted(set(SCRIPTS) - {"plain_pd.py"}))
def test_example_is_documented(script: str) -> None:
    """A module docstring saying what it shows and how to run it; short; listed in the docs."""
    text = (EXAMPLES / script).read_text()
    doc = text.split('"""')[1]
    assert f"Run: python examples/{script}" in doc
    assert len(text.splitlines()) <= 65
    docs = (EXAMPLES.parent / "docs" / "examples.md").read_text()
    assert f"examples/{script}" in docs
