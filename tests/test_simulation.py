"""Simulation engine: tracking, determinism, callback hygiene, divergence, payload, sensors.

Tolerances are set from what the code gives (stated next to each bound, with the margin);
where a reference exists the run is checked against it instead of a loose upper bound. The
reference for the joint PD without feed-forward is its quasi-static error: the PD must
supply the torque the motion needs, so ``q_d - q ~= tau_needed / kp`` with ``tau_needed``
Pinocchio's inverse dynamics along the desired trajectory (plus the payload's weight and
inertia or the viscous friction the plant adds). It holds closely here because the PD's
bandwidth (sqrt(kp / M): 110-210 rad/s) is far above the trajectory's (~13 rad/s), and it
is independent of the engine (MuJoCo) that produces the run.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt
import pytest

from veloce_mj.control.controller import ControlContext, Controller
from veloce_mj.dynamics import Dynamics, make_dynamics
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import (
    WARNING_CHECK_PERIOD,
    SimulationResult,
    build_trajectory,
    simulate,
)
from veloce_mj.robot import kinematics
from veloce_mj.trajectory import Trajectory

FloatArray = npt.NDArray[np.float64]
REPO = Path(__file__).resolve().parent.parent
KP, KD = 600.0, 4.0  # N m/rad, N m s/rad: the thesis PD (section 5.6)
GRAVITY = 9.81  # m/s^2, the model's |g|

BASE = {
    "name": "test",
    "controller": {"name": "pd_ff"},
    "trajectory": {"name": "appendix6", "period": 0.5},
    "duration": 1.5,
}


def make(**over: Any) -> sc.Scenario:
    s = sc.validate(BASE)
    return s.with_overrides(over) if over else s


class PD(Controller):
    """Joint PD without feed-forward (the engine tests must not depend on the dynamics)."""

    def __init__(self, kp: float = KP, kd: float = KD, fail_after: int | None = None) -> None:
        self.kp, self.kd, self.fail_after, self.calls = kp, kd, fail_after, 0

    def reset(self, context: ControlContext) -> None:
        self.ctx, self.calls = context, 0

    def __call__(self, t: float, q: npt.ArrayLike, q_dot: npt.ArrayLike) -> FloatArray:
        self.calls += 1
        if self.fail_after is not None and self.calls > self.fail_after:
            raise RuntimeError("controller failure")
        k = self.ctx.tick(t)
        tr = self.ctx.trajectory
        e, e_dot = tr.q[k] - np.asarray(q), tr.q_dot[k] - np.asarray(q_dot)
        return np.asarray(self.kp * e + self.kd * e_dot, dtype=float)

    def signals(self) -> dict[str, npt.NDArray[Any]]:
        return {"calls": np.array([float(self.calls)])}


# --------------------------------------------------------------------------- reference


@cache
def pinocchio() -> Dynamics:
    return make_dynamics("pinocchio")


def needed_torque(traj: Trajectory) -> FloatArray:
    """Pinocchio's M q_ddot + C q_dot + G along the desired trajectory, (n, 4) N m."""
    return np.asarray(
        pinocchio().inverse_batch(traj.q, traj.q_dot, traj.q_ddot, X=traj.X), dtype=float
    )


def payload_torque(traj: Trajectory, mass: FloatArray) -> FloatArray:
    """J^T F of a point mass (n,) kg at the end-effector: F = m (X_ddot + g e_z), (n, 4) N m."""
    force = np.zeros_like(traj.X)
    force[:, :3] = traj.X_ddot[:, :3]
    force[:, 2] += GRAVITY
    force *= mass[:, None]
    J = kinematics.jacobian(traj.X, traj.q)
    return np.asarray(np.einsum("nji,nj->ni", J, force), dtype=float)


def quasi_static(
    s: sc.Scenario, extra: Callable[[Trajectory], FloatArray] | None = None
) -> tuple[Trajectory, FloatArray]:
    """(trajectory, predicted joint error q_d - q (n, 4) rad) of the PD at 1 ms ticks."""
    traj = build_trajectory(s, 1e-3)
    tau = needed_torque(traj) + (extra(traj) if extra is not None else 0.0)
    return traj, tau / KP


def cartesian_rmse_mm(traj: Trajectory, e_q: FloatArray) -> float:
    e_X = np.einsum("nij,nj->ni", kinematics.jacobian(traj.X, traj.q), e_q)
    return float(1e3 * np.sqrt(np.mean(np.sum(e_X**2, axis=1))))


def joint_rmse_deg(e_q: FloatArray) -> float:
    return float(np.degrees(np.sqrt(np.mean(np.sum(e_q**2, axis=1)))))


# --------------------------------------------------------------------------- tests


def test_pd_tracks_and_records_every_tick() -> None:
    r = simulate(make(), controller=PD())
    assert r.status == "completed"
    assert len(r.t) == 1501 and r.t[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(np.diff(r.t), 1e-3, atol=1e-12)
    assert r.physics_steps == 3000
    # The recorded torque is the law applied to the recorded state (no noise: q_meas = q).
    law = KP * (r.q_d - r.q) + KD * (r.q_dot_d - r.q_dot)
    np.testing.assert_array_equal(r.torque_cmd, law)
    m = r.metrics()
    traj, e_q = quasi_static(make())
    # gives 0.5512 mm, quasi-static 0.5531 mm (0.34 % apart); bound 1 % (3x margin): a 5 %
    # gain or mass error fails it (kp 630: 0.525 mm; plant.mass_scale = 1.05: 0.579 mm)
    assert m["rmse_cartesian_mm"] == pytest.approx(cartesian_rmse_mm(traj, e_q), rel=0.01)
    tau = needed_torque(traj)
    moving = r.t > WARNING_CHECK_PERIOD  # after the start transient (robot released at rest)
    # gives 0.103 N m (the PD's lag) against a 1.34 N m peak; bound 0.15 N m (1.5x)
    assert np.abs(r.torque - tau)[moving].max() < 0.15
    # gives 1.042 x max |tau_needed| (the start transient peak at 0.02 s); bound 1.1x
    assert m["max_torque_nm"] < 1.1 * np.abs(tau).max()
    assert r.loop_gap.max() < 2e-6  # gives 1.2e-6 m; bound 2e-6 m (1.7x)
    # The controller ran once per control tick (held between the 2 physics substeps).
    assert r.signals["calls"][-1, 0] == len(r.t)


def attached_result(exc: BaseException) -> SimulationResult:
    """The partial result the engine attaches to an exception (``exc.result``)."""
    result = getattr(exc, "result", None)
    assert isinstance(result, SimulationResult)
    return result


def test_callback_restored_after_run_and_after_exception() -> None:
    def sentinel(m: Any, d: Any) -> None:
        return None

    mujoco.set_mjcb_control(sentinel)
    try:
        simulate(make(duration=0.05), controller=PD())
        assert mujoco.get_mjcb_control() is sentinel
        with pytest.raises(RuntimeError, match="controller failure") as exc:
            simulate(make(duration=0.5), controller=PD(fail_after=100))
        assert mujoco.get_mjcb_control() is sentinel
        partial = attached_result(exc.value)
        assert partial.status == "error" and len(partial.t) == 100
    finally:
        mujoco.set_mjcb_control(None)


def test_deterministic_with_noise_and_seed() -> None:
    s = make(
        **{"plant.position_noise": 1e-4, "plant.velocity_noise": 1e-2, "seed": 7, "duration": 0.5}
    )
    a, b = simulate(s, controller=PD()), simulate(s, controller=PD())
    for k in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    c = simulate(s.with_overrides({"seed": 8}), controller=PD())
    assert not np.array_equal(a.q_meas, c.q_meas)


def test_divergence_detected_on_unstable_gains() -> None:
    r = simulate(make(duration=1.0), controller=PD(kp=-KP, kd=0.0))
    assert r.status == "diverged" and r.message
    # gives the first check (0.05 s, loop gap 9.4 mm against the 1 mm tolerance)
    assert r.stop_time == pytest.approx(WARNING_CHECK_PERIOD)
    assert len(r.t) > 0 and r.t[-1] <= r.stop_time  # outputs kept up to the stop


def test_saturation_reported() -> None:
    limit = 0.5  # N m, below the ~1.2 N m gravity load: the robot sags and falls
    r = simulate(make(duration=0.3, **{"plant.torque_limit": limit}), controller=PD())
    np.testing.assert_array_equal(r.torque, np.clip(r.torque_cmd, -limit, limit))
    # Reference: each tick whose command reaches the limit (within the metric's documented
    # 1e-9 rounding allowance) counts one control period (the torque is held until the next
    # tick; the last tick holds nothing). gives 0.146 s.
    saturated = np.abs(r.torque_cmd[:-1]).max(axis=1) >= limit * (1 - 1e-9)
    expected = float(np.sum(saturated) * 1e-3)
    assert expected > 0.1
    assert r.metrics()["saturation_time_s"] == pytest.approx(expected, abs=1e-12)


def test_encoder_quantization() -> None:
    r = simulate(make(duration=0.2, **{"plant.encoder_ppr": 5000}), controller=PD())
    res = 2 * np.pi / 5000
    np.testing.assert_allclose(r.q_meas / res, np.round(r.q_meas / res), atol=1e-9)
    assert np.abs(r.q_meas - r.q).max() <= res / 2 + 1e-12


def test_payload_changes_plate_mass_and_loads_the_joints() -> None:
    s = make(duration=1.0, **{"plant.payload.schedule": [[0.5, 2.0]]})
    r = simulate(s, controller=PD())
    assert r.payload[r.t < 0.5].max() == 0 and r.payload[r.t >= 0.5].min() == 2.0
    traj, e_q = quasi_static(s, lambda tr: payload_torque(tr, r.payload))
    # 2 kg at the plate: the PD must hold J^T m (X_ddot + g) more, so the error grows.
    after = r.t > 0.6
    measured = np.abs(r.q_d - r.q)[after].mean()
    # gives 4.142e-3 rad, quasi-static 4.154e-3 rad (0.30 % apart; 1.085e-3 rad without the
    # payload); bound 1 % (3x margin): a reference with 1 kg is 37 % off, with the weight's
    # sign flipped 51 %, without the payload's inertia (X_ddot) 4 %
    assert measured == pytest.approx(np.abs(e_q)[after].mean(), rel=0.01)


def test_friction_slows_the_robot() -> None:
    b = 2.0  # N m s/rad
    r = simulate(make(duration=1.0, **{"plant.viscous_friction": b}), controller=PD())
    _, e_q = quasi_static(make(duration=1.0), lambda tr: b * tr.q_dot)
    # gives 0.3830 deg, quasi-static 0.3838 deg (0.2 % apart; 0.149 deg without friction);
    # bound 1 % (5x margin)
    assert r.metrics()["rmse_joint_deg"] == pytest.approx(joint_rmse_deg(e_q), rel=0.01)


def test_pinocchio_feedforward_pd_tracks_appendix6_sub_millimetre() -> None:
    import veloce_mj_controllers  # noqa: F401

    s = sc.load(REPO / "scenarios/pd_ff.toml")
    r = simulate(s)
    m = r.metrics()
    assert r.status == "completed"
    # The feed-forward is Pinocchio's inverse dynamics along q_d (recomputed here on every
    # 10th tick; at a 1 ms control period it is evaluated on the ticks themselves).
    traj = build_trajectory(s, 1e-3)
    rows = np.arange(0, len(traj.t), 10)
    tau = np.asarray(
        pinocchio().inverse_batch(
            traj.q[rows], traj.q_dot[rows], traj.q_ddot[rows], X=traj.X[rows]
        ),
        dtype=float,
    )
    np.testing.assert_allclose(r.signals["tau_ff"][rows], tau, rtol=0.0, atol=1e-9)
    # gives 0.00646 mm; bound 0.01 mm (1.5x): the feed-forward scaled by 0.9 gives 0.045 mm,
    # by 1.05 0.026 mm, of the wrong sign 0.93 mm (PD alone: 0.55 mm)
    assert m["rmse_cartesian_mm"] < 0.01
    # gives 1.34281 N m = max |feed-forward| to 0.01 %; bound 0.1 % (the PD adds 0.0096 N m)
    assert m["max_torque_nm"] == pytest.approx(np.abs(r.signals["tau_ff"]).max(), rel=1e-3)


def test_runaway_stops_as_diverged() -> None:
    r = simulate(make(duration=1.5), controller=PD(kp=1.0, kd=0.1))  # too weak: the robot falls
    assert r.status == "diverged" and "tracking error" in r.message
    # Stopped at the first check where |X - X_d| exceeds max_tracking_error (50 mm): gives
    # 79 mm at 0.15 s, below 50 mm at the check before.
    err = np.linalg.norm(r.X - r.X_d, axis=1)
    limit = 0.05
    assert err[-1] > limit
    assert r.stop_time is not None
    before = np.isclose(r.t, r.stop_time - WARNING_CHECK_PERIOD)
    assert before.sum() == 1 and err[before][0] < limit


def test_control_period_below_physics_step_rejected() -> None:
    from veloce_mj.errors import ScenarioError

    with pytest.raises(ScenarioError, match="multiple of the physics timestep"):
        simulate(make(duration=0.1, **{"simulation.control_period": 2e-4}), controller=PD())


def test_torque_limit_above_the_mjcf_range_is_applied_and_reported() -> None:
    """issue 17 item 3: a limit above the MJCF's 127 N m ctrlrange is what MuJoCo applies
    (the run's model follows the limit) and what the metrics report, saturation included."""
    from veloce_mj.plant.effects import PlantOptions, apply_model_effects
    from veloce_mj.robot.model import VeloceModel

    vm = VeloceModel()
    apply_model_effects(vm.mj, vm.ids, PlantOptions(torque_limit=1e4))
    assert np.all(vm.mj.actuator_ctrlrange[vm.ids.actuators] == [-1e4, 1e4])
    d = vm.make_data()
    d.ctrl[vm.ids.actuators] = 5e3
    mujoco.mj_forward(vm.mj, d)
    np.testing.assert_allclose(d.actuator_force[vm.ids.actuators], 5e3)  # not clamped to 127
    s = sc.load(REPO / "scenarios/pd_ff.toml").with_overrides(
        {"duration": 0.05, "plant.torque_limit": 300.0, "controller.params": {"kp": 1e9, "kd": 1e7}}
    )
    r = simulate(s)
    assert np.abs(r.torque).max() == pytest.approx(300.0)  # saturated at the limit, applied
    assert r.metrics()["saturation_time_s"] > 0


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"output.metrics_window": [20.0, 30.0]}, r"output.metrics_window: \[20, 30\] s lies"),
        ({"output.metrics_window": [2.0, 30.0]}, r"output.metrics_window: \[2, 30\] s reaches"),
        ({"output.plot_window": [-5.0, -1.0]}, r"output.plot_window"),
        ({"simulation.record_every": 100000000}, r"simulation.record_every: 100000000 leaves"),
        ({"output.log_every": 10**9}, r"output.log_every: 1000000000 is more than the run's"),
        ({"duration": 1e5}, r"duration: a 100000 s run .* GiB, more than"),
    ],
    ids=[
        "metrics_window_after_the_run",
        "metrics_window_beyond_the_run",
        "plot_window_before_it",
        "record_every_huge",
        "log_every_beyond_the_rows",
        "duration_beyond_memory",
    ],
)
def test_settings_that_could_only_fail_after_the_run_are_refused_before_it(
    overrides: dict[str, Any], match: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """issue 17 item 4: refused before the stepping loop is even built (the duration check
    before the trajectory too: 1e5 s would not fit in memory)."""
    from veloce_mj.engine import simulation
    from veloce_mj.errors import ScenarioError

    def no_loop(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("the run started")

    monkeypatch.setattr(simulation, "ControlLoop", no_loop)
    s = sc.load(REPO / "scenarios/pd_ff.toml")
    with pytest.raises(ScenarioError, match=match):
        simulate(s.with_overrides(overrides))


def test_payload_toggling_faster_than_the_control_period_is_refused() -> None:
    """issue 17 item 4: toggle_period = 1e-7 s used to hang while building 1e8 events."""
    from veloce_mj.errors import ScenarioError

    s = sc.load(REPO / "scenarios/pd_ff_payload.toml")
    with pytest.raises(ScenarioError, match=r"plant.payload.toggle_period: expected 0"):
        s.with_overrides({"plant.payload.toggle_period": 1e-7})
