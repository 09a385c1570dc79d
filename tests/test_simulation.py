"""Simulation engine: tracking, determinism, callback hygiene, divergence, payload, sensors."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from veloce_mj import scenario as sc
from veloce_mj.controller import ControlContext, Controller
from veloce_mj.simulation import simulate

BASE = {
    "name": "test",
    "controller": {"name": "pd_ff"},
    "trajectory": {"name": "appendix6", "period": 0.5},
    "duration": 1.5,
}


def make(**over) -> sc.Scenario:
    s = sc.validate(BASE)
    return s.with_overrides(over) if over else s


class PD(Controller):
    """Joint PD without feed-forward (the engine tests must not depend on the dynamics)."""

    PARAMETERS = {}

    def __init__(self, kp=600.0, kd=4.0, fail_after=None):
        self.kp, self.kd, self.fail_after, self.calls = kp, kd, fail_after, 0

    def reset(self, context: ControlContext):
        self.ctx, self.calls = context, 0

    def __call__(self, t, q, q_dot):
        self.calls += 1
        if self.fail_after is not None and self.calls > self.fail_after:
            raise RuntimeError("controller failure")
        k = self.ctx.tick(t)
        tr = self.ctx.trajectory
        return self.kp * (tr.q[k] - q) + self.kd * (tr.q_dot[k] - q_dot)

    def signals(self):
        return {"calls": np.array([float(self.calls)])}


def test_pd_tracks_and_records_every_tick():
    r = simulate(make(), controller=PD())
    assert r.status == "completed"
    assert len(r.t) == 1501 and r.t[-1] == pytest.approx(1.5)
    np.testing.assert_allclose(np.diff(r.t), 1e-3, atol=1e-12)
    assert r.physics_steps == 3000
    m = r.metrics()
    assert m["rmse_cartesian_mm"] < 1.0 and m["max_torque_nm"] < 5.0
    assert r.loop_gap.max() < 1e-5
    # The controller ran once per control tick (held between the 2 physics substeps).
    assert r.signals["calls"][-1, 0] == len(r.t)


def test_callback_restored_after_run_and_after_exception():
    sentinel = lambda m, d: None  # noqa: E731
    mujoco.set_mjcb_control(sentinel)
    try:
        simulate(make(duration=0.05), controller=PD())
        assert mujoco.get_mjcb_control() is sentinel
        with pytest.raises(RuntimeError, match="controller failure") as exc:
            simulate(make(duration=0.5), controller=PD(fail_after=100))
        assert mujoco.get_mjcb_control() is sentinel
        assert exc.value.result.status == "error" and len(exc.value.result.t) == 100
    finally:
        mujoco.set_mjcb_control(None)


def test_deterministic_with_noise_and_seed():
    s = make(
        **{"plant.position_noise": 1e-4, "plant.velocity_noise": 1e-2, "seed": 7, "duration": 0.5}
    )
    a, b = simulate(s, controller=PD()), simulate(s, controller=PD())
    for k in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    c = simulate(s.with_overrides({"seed": 8}), controller=PD())
    assert not np.array_equal(a.q_meas, c.q_meas)


def test_divergence_detected_on_unstable_gains():
    r = simulate(make(duration=1.0), controller=PD(kp=-600.0, kd=0.0))
    assert r.status == "diverged"
    assert r.stop_time < 1.0 and r.message
    assert len(r.t) > 0 and r.t[-1] <= r.stop_time  # outputs kept up to the stop


def test_saturation_reported():
    r = simulate(make(duration=0.3, **{"plant.torque_limit": 0.5}), controller=PD())
    assert np.abs(r.torque).max() <= 0.5 + 1e-12
    assert r.metrics()["saturation_time_s"] > 0


def test_encoder_quantization():
    r = simulate(make(duration=0.2, **{"plant.encoder_ppr": 5000}), controller=PD())
    res = 2 * np.pi / 5000
    np.testing.assert_allclose(r.q_meas / res, np.round(r.q_meas / res), atol=1e-9)
    assert np.abs(r.q_meas - r.q).max() <= res / 2 + 1e-12


def test_payload_changes_plate_mass_and_loads_the_joints():
    s = make(duration=1.0, **{"plant.payload.schedule": [[0.5, 2.0]]})
    r = simulate(s, controller=PD())
    assert r.payload[r.t < 0.5].max() == 0 and r.payload[r.t >= 0.5].min() == 2.0
    ref = simulate(make(duration=1.0), controller=PD())
    # 2 kg at the plate: the PD must hold ~ 2 kg * g more, so the error grows after 0.5 s.
    after = r.t > 0.6
    assert np.abs(r.q_d - r.q)[after].mean() > 3 * np.abs(ref.q_d - ref.q)[after].mean()


def test_friction_slows_the_robot():
    r = simulate(make(duration=1.0, **{"plant.viscous_friction": 2.0}), controller=PD())
    ref = simulate(make(duration=1.0), controller=PD())
    assert r.metrics()["rmse_joint_deg"] > 1.5 * ref.metrics()["rmse_joint_deg"]


def test_pinocchio_feedforward_pd_tracks_appendix6_sub_millimetre():
    import veloce_mj_controllers  # noqa: F401

    r = simulate(sc.load("scenarios/pd_ff.toml"))
    m = r.metrics()
    assert r.status == "completed"
    assert m["rmse_cartesian_mm"] < 0.1  # sub-millimetre (engine notes: ~0.04 mm)
    assert m["max_torque_nm"] < 127


def test_runaway_stops_as_diverged():
    r = simulate(make(duration=1.5), controller=PD(kp=1.0, kd=0.1))  # too weak: the robot falls
    assert r.status == "diverged" and "tracking error" in r.message


def test_control_period_below_physics_step_rejected():
    from veloce_mj.errors import ScenarioError

    with pytest.raises(ScenarioError, match="multiple of the physics timestep"):
        simulate(make(duration=0.1, **{"simulation.control_period": 2e-4}), controller=PD())


def test_torque_limit_above_the_mjcf_range_is_applied_and_reported():
    """issue 17 item 3: a limit above the MJCF's 127 N m ctrlrange is what MuJoCo applies
    (the run's model follows the limit) and what the metrics report, saturation included."""
    import mujoco

    from veloce_mj.model import VeloceModel
    from veloce_mj.plant import PlantOptions, apply_model_effects

    vm = VeloceModel()
    apply_model_effects(vm.mj, vm.ids, PlantOptions(torque_limit=1e4))
    assert np.all(vm.mj.actuator_ctrlrange[vm.ids.actuators] == [-1e4, 1e4])
    d = vm.make_data()
    d.ctrl[vm.ids.actuators] = 5e3
    mujoco.mj_forward(vm.mj, d)
    np.testing.assert_allclose(d.actuator_force[vm.ids.actuators], 5e3)  # not clamped to 127
    s = sc.load(Path(__file__).resolve().parent.parent / "scenarios/pd_ff.toml").with_overrides(
        {"duration": 0.05, "plant.torque_limit": 300.0, "controller.params": {"kp": 1e9, "kd": 1e7}}
    )
    r = simulate(s)
    assert np.abs(r.torque).max() == pytest.approx(300.0)  # saturated at the limit, applied
    assert r.metrics()["saturation_time_s"] > 0


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"output.metrics_window": [20.0, 30.0]}, r"output.metrics_window: \[20, 30\] s lies"),
        ({"output.plot_window": [-5.0, -1.0]}, r"output.plot_window"),
        ({"simulation.record_every": 100000000}, r"simulation.record_every: 100000000 leaves"),
        ({"duration": 1e5}, r"duration: 100000 s .* GiB, more than"),
    ],
    ids=[
        "metrics_window_after_the_run",
        "plot_window_before_it",
        "record_every_huge",
        "duration_beyond_memory",
    ],
)
def test_settings_that_could_only_fail_after_the_run_are_refused_before_it(
    overrides, match, monkeypatch
):
    """issue 17 item 4: refused before the stepping loop is even built (the duration check
    before the trajectory too: 1e5 s would not fit in memory)."""
    from veloce_mj import simulation
    from veloce_mj.errors import ScenarioError

    def no_loop(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(simulation, "ControlLoop", no_loop)
    s = sc.load(Path(__file__).resolve().parent.parent / "scenarios/pd_ff.toml")
    with pytest.raises(ScenarioError, match=match):
        simulate(s.with_overrides(overrides))


def test_payload_toggling_faster_than_the_control_period_is_refused():
    """issue 17 item 4: toggle_period = 1e-7 s used to hang while building 1e8 events."""
    from veloce_mj.errors import ScenarioError

    s = sc.load(Path(__file__).resolve().parent.parent / "scenarios/pd_ff_payload.toml")
    with pytest.raises(ScenarioError, match=r"plant.payload.toggle_period: expected 0"):
        s.with_overrides({"plant.payload.toggle_period": 1e-7})
