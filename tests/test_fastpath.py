"""The compiled control path equals the Python reference path (issue: speed)."""

import mujoco
import numpy as np
import pytest

import controllers  # noqa: F401
from veloce_mj import fastpath
from veloce_mj import scenario as sc
from veloce_mj.simulation import simulate

pytestmark = pytest.mark.skipif(not fastpath.HAVE_NUMBA, reason="numba extra not installed")

PLANT = {"plant.position_noise": 2e-5, "plant.velocity_noise": 1e-3, "plant.encoder_ppr": 5000,
         "plant.torque_limit": 6.0, "plant.payload.schedule": [[0.6, 2.0], [1.2, 0.0]],
         "seed": 3}


def run_both(s):
    ref = simulate(s.with_overrides({"simulation.fast_path": False}))
    fast = simulate(s.with_overrides({"simulation.fast_path": True}))
    return ref, fast


@pytest.mark.parametrize("extra", [{}, PLANT, {"simulation.control_period": 5e-4}])
def test_pd_ff_fast_path_equals_reference(extra):
    s = sc.load("scenarios/pd_ff.toml").with_overrides({"duration": 1.5, **extra})
    ref, fast = run_both(s)
    assert ref.status == fast.status == "completed"
    for name in ref.ARRAYS:
        a, b = getattr(ref, name), getattr(fast, name)
        assert a.shape == b.shape
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-15, err_msg=name)
    for name in ref.signals:
        np.testing.assert_allclose(fast.signals[name], ref.signals[name], rtol=1e-12, atol=1e-15)
    assert ref.physics_steps == fast.physics_steps


def test_callback_restored_after_compiled_run():
    sentinel = lambda m, d: None  # noqa: E731
    mujoco.set_mjcb_control(sentinel)
    try:
        simulate(sc.load("scenarios/pd_ff.toml").with_overrides({"duration": 0.05}))
        assert mujoco.get_mjcb_control() is sentinel
    finally:
        mujoco.set_mjcb_control(None)


def test_time_address_is_found():
    m = mujoco.MjModel.from_xml_string("<mujoco/>")
    d = mujoco.MjData(m)
    d.time = 1.25
    addr = fastpath.time_address(d)
    import ctypes

    assert ctypes.c_double.from_address(addr).value == 1.25
