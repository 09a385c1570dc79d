"""The plants a scenario runs on and the hardware effects, end to end (veloce_mj.plant.interface,
veloce_mj.plant.drive, veloce_mj.plant.effects): each against a closed form or the other path."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.errors import ScenarioError
from veloce_mj.jit import HAVE_NUMBA
from veloce_mj.plant.effects import (
    MOVING_BODIES,
    PlantOptions,
    apply_model_effects,
    parameter_factors,
)
from veloce_mj.resources import scenario_file

BASE = {"name": "t", "controller": {"name": "pd_ff", "params": {"kp": 600.0, "kd": 4.0}}}
BASE["trajectory"] = {"name": "appendix6"}


def scenario(plant=None, duration=0.3, **top):
    raw = {**BASE, "duration": duration, "plant": plant or {}}
    raw.update(top)
    return sc.validate(raw, "t.toml")


@pytest.mark.parametrize(
    "plant,key",
    [
        ({"preset": "lab"}, "plant.preset"),
        ({"model": "rigid"}, "plant.model"),
        ({"control_delay": 1.5}, "plant.control_delay"),
        ({"control_delay": -1}, "plant.control_delay"),
        ({"actuator_bandwidth_hz": -10.0}, "plant.actuator_bandwidth_hz"),
        ({"parameter_error": -0.1}, "plant.parameter_error"),
        (
            {"velocity_estimator": "filtered", "velocity_filter_hz": 100.0},
            "plant.velocity_estimator",
        ),
        ({"encoder_ppr": 5000, "velocity_estimator": "filtered"}, "plant.velocity_filter_hz"),
        ({"encoder_quadrature": True}, "plant.encoder_quadrature"),
        ({"model": "analytical", "passive_damping": 0.01}, "plant.passive_damping"),
        ({"model": "reduced", "screw_friction": 1.0}, "plant.screw_friction"),
        # at the 1 ms control period: the Nyquist frequency 500 Hz, a 0.3 s run = 300 periods
        (
            {"velocity_estimator": "filtered", "encoder_ppr": 5000, "velocity_filter_hz": 500.0},
            "plant.velocity_filter_hz",
        ),
        (
            {"velocity_estimator": "tracking", "encoder_ppr": 5000, "velocity_observer_hz": 6e5},
            "plant.velocity_observer_hz",
        ),
        ({"control_delay": 300}, "plant.control_delay"),
        ({"encoder_ppr": 10**20}, "plant.encoder_ppr"),  # beyond exact float64 counts
    ],
)
def test_bad_plant_input_names_file_and_key(plant, key):
    import re

    with pytest.raises(ScenarioError, match="^" + re.escape(f"t.toml: {key}:")):
        scenario(plant)


def test_cli_rejects_a_bad_plant_key_before_simulating(tmp_path):
    import subprocess
    import sys

    f = tmp_path / "bad.toml"
    f.write_text(
        'name = "b"\n[controller]\nname = "pd_ff"\n[trajectory]\nname = "appendix6"\n'
        "[plant]\ncontrol_delay = 0.5\n"
    )
    out = subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", "run", str(f), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "plant.control_delay" in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "o" / "metrics.json").exists()


def test_hardware_preset_fills_only_what_the_file_does_not_give():
    s = scenario({"preset": "hardware", "dry_friction": 0.0})
    p = s["plant"]
    for key, value in sc.HARDWARE_PRESET.items():
        assert p[key] == (0.0 if key == "dry_friction" else value), key
    # an override after loading still sees the preset (the raw mapping is kept)
    o = s.with_overrides({"plant.control_delay": 3})["plant"]
    assert o["control_delay"] == 3 and o["encoder_ppr"] == 5000 and o["dry_friction"] == 0.0
    # the ODE plants take the preset without the multibody-only keys
    a = scenario({"preset": "hardware", "model": "analytical"})["plant"]
    assert a["passive_damping"] == 0.0 and a["control_delay"] == 1


def test_parameter_error_is_seeded_and_acts_on_every_moving_body(vm):
    a = parameter_factors(PlantOptions(parameter_error=0.1, seed=4))
    b = parameter_factors(PlantOptions(parameter_error=0.1, seed=4))
    c = parameter_factors(PlantOptions(parameter_error=0.1, seed=5))
    assert a == b and a != c and set(a) == set(MOVING_BODIES)
    f = np.array(list(a.values()))
    assert np.all(f >= 0.7) and np.all(f <= 1.3) and f.std() > 0.02  # 0.1 std, clipped at 3
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(vm.path))
    mass0, inertia0 = m.body_mass.copy(), m.body_inertia.copy()
    apply_model_effects(m, vm.ids, PlantOptions(parameter_error=0.1, seed=4))
    for body, (fm, fi) in a.items():
        i = m.body(body).id
        assert m.body_mass[i] == pytest.approx(mass0[i] * fm, rel=1e-15)
        np.testing.assert_allclose(m.body_inertia[i], inertia0[i] * fi, rtol=1e-15)
    assert m.body_mass[m.body("base").id] == mass0[m.body("base").id]


def test_passive_damping_goes_on_the_rod_joints_and_the_screw_hinge_only(vm):
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(vm.path))
    apply_model_effects(m, vm.ids, PlantOptions(passive_damping=0.01))
    damped = {m.joint(j).name for j in range(m.njnt) if m.dof_damping[m.joint(j).dofadr[0]] > 0}
    rods = {f"rod{i}{k}_{a}" for i in range(1, 5) for k in "ab" for a in "uv"}
    assert damped == rods | {"alpha"}


def test_control_delay_shifts_the_applied_torque_by_whole_periods():
    """torque[k] = sat(torque_cmd[k - 2]) for k >= 2, exactly (a two-period delay)."""
    r = simulate(scenario({"control_delay": 2}))
    assert r.status == "completed"
    np.testing.assert_array_equal(r.torque[2:], np.clip(r.torque_cmd[:-2], -127, 127))


def test_torque_loop_lag_is_seen_in_the_applied_torque():
    """With a 100 Hz torque loop the applied torque lags the command: one step of the
    first-order lag, b = exp(-2 pi f h) per physics step, links consecutive ticks exactly."""
    import math

    r = simulate(scenario({"actuator_bandwidth_hz": 100.0}))
    b = math.exp(-2 * math.pi * 100.0 * 5e-4)
    cmd = np.clip(r.torque_cmd, -127, 127)
    # two physics steps per tick, the command of tick k held: tau' = b^2 tau + (1 - b^2) u
    np.testing.assert_allclose(
        r.torque[1:], b * b * r.torque[:-1] + (1 - b * b) * cmd[:-1], atol=1e-9
    )


EFFECTS = {
    "preset": "hardware",
    "position_noise": 1e-5,
    "velocity_noise": 1e-3,
    "payload": {"mass": 1.0, "start": 0.1, "toggle_period": 0.1},
}


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
@pytest.mark.parametrize(
    # the analytical plant's variant is its own compilation (stick-slip and cogging in the
    # ODE step, 18 s): a long test; its steps are checked bit for bit in the default suite
    # (tests/test_ode_plant.py, tests/test_friction.py)
    "model",
    ["multibody", pytest.param("analytical", marks=pytest.mark.slow)],
)
def test_compiled_path_equals_the_reference_with_every_effect_on(model):
    plant = {**EFFECTS, "model": model, "cogging_torque": 0.05, "cogging_periods": 12}
    if model == "multibody":
        plant["screw_friction"] = 1.0
    fast = simulate(scenario(plant))
    slow = simulate(scenario(plant, simulation={"fast_path": False}))
    assert fast.compiled and not slow.compiled
    for name in ("q", "q_dot", "q_meas", "torque", "torque_cmd", "X"):
        np.testing.assert_array_equal(getattr(fast, name), getattr(slow, name), err_msg=name)


@pytest.mark.parametrize(
    "name", ["pd_ff", "mrac_pd_io", "mrac_pd_fo", "l1_ff_io", "l1_ff_fo_filter"]
)
def test_each_thesis_controller_family_runs_on_the_hardware_plant(name):
    """The hardware preset completes 1 s of each thesis case; its error is larger than on
    the ideal plant (the effects act) and bounded (10 mm; MRAC-PD against its reference
    model q_m, as the thesis measures it). (Slotine-Li's shipped gains do not survive the
    one-period delay: it diverges, exit 3.)"""
    base = sc.load(scenario_file(name)).with_overrides({"duration": 1.0})
    key = "rmse_cartesian_vs_qm_mm" if name.startswith("mrac") else "rmse_cartesian_mm"
    ideal = simulate(base).metrics()[key]
    hw = simulate(base.with_overrides({"plant.preset": "hardware"}))
    assert hw.status == "completed", hw.message
    rmse = hw.metrics()[key]
    assert 3 * ideal < rmse < 10.0, (ideal, rmse)


@pytest.mark.parametrize(
    "model,ff",
    # the reduced plant runs interpreted (Pinocchio in every RK4 stage): a long test
    [("analytical", "analytical"), pytest.param("reduced", "pinocchio", marks=pytest.mark.slow)],
)
def test_feedforward_from_the_plant_model_leaves_only_the_hold_error(model, ff):
    """PD-FF on an ODE plant with the feed-forward of the same model: what is left is the
    zero-order hold of the feed-forward, O(control period): the error scales with the
    period (ratio 5.00 +- 0.15 from 0.5 to 0.1 ms), which a model mismatch would break
    (it leaves a floor: the analytical plant with Pinocchio's feed-forward gives ~1)."""
    errs = []
    for dt in (5e-4, 1e-4):
        s = scenario(
            {"model": model},
            duration=0.25,
            trajectory={"name": "single_move", "period": 0.5},
            simulation={"control_period": dt, "timestep": dt},
        ).with_overrides({"controller.feedforward_model": ff})
        r = simulate(s)
        assert r.status == "completed"
        errs.append(np.abs(r.X - r.X_d).max())
    assert errs[0] / errs[1] == pytest.approx(5.0, abs=0.15), errs


@functools.cache
def one_scenario_per_law() -> dict[str, Path]:
    """The first shipped scenario (by name) of every distinct control law: the scenarios of
    one law differ in its parameters and in plant settings that the ODE plants' tests cover
    on their own (the payload, for instance, starts after these runs end)."""
    from veloce_mj.resources import shipped_scenarios

    laws: dict[str, Path] = {}
    for path in shipped_scenarios().values():
        laws.setdefault(sc.load(path)["controller"]["name"], path)
    return laws


#: The laws whose analytical-plant run is a long test (each its own compilation of several
#: seconds): the default suite runs PD-FF there (the plant's side of the loop is the same
#: code for every law), and every law on the reduced plant; computed torque on the
#: analytical plant (its own model) is checked against the closed form of its error
#: dynamics in tests/test_computed_torque.py.
LONG_ANALYTICAL = {
    "l1_ff",
    "mrac_pd",
    "slotine_li",
    "computed_torque",
    "sliding_mode",
    "super_twisting",
    "fopid",
}


@pytest.mark.parametrize(
    "model, law",
    [
        pytest.param(
            model,
            law,
            marks=[pytest.mark.slow] if model == "analytical" and law in LONG_ANALYTICAL else [],
            id=f"{model}-{law}",
        )
        for model in ("analytical", "reduced")
        for law in sorted(one_scenario_per_law())
    ],
)
def test_ode_plants_run_every_shipped_law(model, law):
    """Every shipped law runs on the ODE plants, loop-free, and tracks within the model
    difference of the multibody run (|RMSE - RMSE_multibody| < 0.5 RMSE_mb + 0.1 mm: the
    analytical model neglects the rods' rotational inertia). One test per law, so that the
    laws' compilations spread over the workers."""
    duration = 0.6 if model == "analytical" else 0.1
    path = one_scenario_per_law()[law]
    s = sc.load(path).with_overrides({"duration": duration})
    r = simulate(s.with_overrides({"plant.model": model}))
    assert r.status == "completed", (path, r.message)
    assert np.all(r.loop_gap == 0.0)
    rmse, ref = r.metrics()["rmse_cartesian_mm"], simulate(s).metrics()["rmse_cartesian_mm"]
    assert abs(rmse - ref) < 0.5 * ref + 0.1, (path, rmse, ref)
