"""The stepping loop (veloce_mj.engine.loop): MuJoCo's split step, the tick clock, memory
safety and the on-disk cache of the compiled code."""

import copy
import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest

import veloce_mj_controllers  # noqa: F401
from veloce_mj.engine import scenario as sc
from veloce_mj.engine.simulation import simulate
from veloce_mj.jit import HAVE_NUMBA

ROOT = Path(__file__).resolve().parent.parent
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
PLANT = {
    "plant.position_noise": 2e-5,
    "plant.velocity_noise": 1e-3,
    "plant.encoder_ppr": 5000,
    "plant.torque_limit": 6.0,
    "plant.payload.schedule": [[0.6, 2.0], [1.2, 0.0]],
    "seed": 3,
}


def run_both(s):
    ref = simulate(s.with_overrides({"simulation.fast_path": False}))
    fast = simulate(s.with_overrides({"simulation.fast_path": True}))
    return ref, fast


@needs_numba
@pytest.mark.parametrize("extra", [{}, PLANT, {"simulation.control_period": 5e-4}])
def test_pd_ff_compiled_equals_interpreted(extra):
    s = sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides({"duration": 1.5, **extra})
    ref, fast = run_both(s)
    assert not ref.compiled and fast.compiled
    assert ref.status == fast.status == "completed"
    for name in ref.ARRAYS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)
    for name in ref.signals:
        np.testing.assert_array_equal(fast.signals[name], ref.signals[name], err_msg=name)
    assert ref.physics_steps == fast.physics_steps == 3000  # 1.5 s of 0.5 ms steps


def _pd(ids):
    def pd(m, d):
        d.ctrl[ids.actuators] = -20.0 * (d.qpos[ids.qpos_q] - 0.1) - 0.5 * d.qvel[ids.dof_q]

    return pd


def test_split_step_equals_mj_step_with_a_callback(vm):
    """Under an Euler-type integrator (``implicitfast`` here), mj_step1 + control + mj_step2
    is mj_step with mjcb_control, bit for bit (the loop's split), with a PD on the actuated
    joints for 400 steps."""
    model = copy.copy(vm.mj)
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    pd = _pd(vm.ids)
    d1, d2 = mujoco.MjData(model), mujoco.MjData(model)
    d1.qpos[:] = d2.qpos[:] = vm.make_data().qpos
    for _ in range(400):
        mujoco.mj_step1(model, d1)
        pd(model, d1)
        mujoco.mj_step2(model, d1)
    mujoco.set_mjcb_control(pd)
    try:
        mujoco.mj_step(model, d2, nstep=400)
    finally:
        mujoco.set_mjcb_control(None)
    np.testing.assert_array_equal(d1.qpos, d2.qpos)
    np.testing.assert_array_equal(d1.qvel, d2.qvel)
    assert d1.time == d2.time
    assert np.abs(d1.qpos[vm.ids.qpos_q] - vm.make_data().qpos[vm.ids.qpos_q]).max() > 1e-3


def test_rk4_loop_step_is_mj_step_with_the_torque_held(vm):
    """The shipped model integrates with RK4, which only the whole mj_step runs: the loop's
    mj_kinematics (the tick's recorded site positions) + control + mj_step is mj_step with
    ``ctrl`` set from the state at the step's start and held over its four stages, bit for
    bit, and so is mj_step1 + control + mj_step (the loop's earlier first call, whose site
    positions mj_kinematics gives bit for bit); it is not mj_step with mjcb_control, which
    RK4 calls at every stage (400 steps, a PD)."""
    assert vm.mj.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    pd = _pd(vm.ids)
    d0, d1, d2, d3 = vm.make_data(), vm.make_data(), vm.make_data(), vm.make_data()
    for _ in range(400):
        mujoco.mj_kinematics(vm.mj, d1)
        mujoco.mj_step1(vm.mj, d0)
        np.testing.assert_array_equal(d1.site_xpos, d0.site_xpos)
        for d in (d0, d1, d2):
            pd(vm.mj, d)
            mujoco.mj_step(vm.mj, d)
    for d in (d0, d1):
        np.testing.assert_array_equal(d.qpos, d2.qpos)
        np.testing.assert_array_equal(d.qvel, d2.qvel)
    mujoco.set_mjcb_control(pd)
    try:
        mujoco.mj_step(vm.mj, d3, nstep=400)
    finally:
        mujoco.set_mjcb_control(None)
    assert np.abs(d3.qpos - d1.qpos).max() > 1e-12  # the stages saw other torques


@pytest.mark.parametrize(
    "integrator, split",
    [(mujoco.mjtIntegrator.mjINT_RK4, False), (mujoco.mjtIntegrator.mjINT_IMPLICITFAST, True)],
)
def test_the_loop_calls_the_first_call_before_a_step_only_where_the_step_needs_it(
    monkeypatch, integrator, split
):
    """Per control period of two physics steps (1 ms control, 0.5 ms physics), the loop's
    first MuJoCo call (what the tick reads and records) runs once per tick and, under the
    split of an Euler-type integrator, before every mj_step2; under RK4 the second physics
    step is mj_step alone (it computes its own kinematics). Counted on the interpreted
    loop's calls, 11 ticks (10 ms)."""
    from veloce_mj.engine import simulation
    from veloce_mj.plant.interface import MultibodyPlant

    class Model(simulation.VeloceModel):
        def __init__(self, *args: object) -> None:
            super().__init__(*args)
            self.mj.opt.integrator = integrator

    calls = {"first": 0, "step": 0}
    engine = MultibodyPlant.engine

    def counted(self: MultibodyPlant, compiled: bool) -> tuple[object, ...]:
        first, step, m, d = engine(self, compiled)

        def count_first(*a: object) -> None:
            calls["first"] += 1
            first(*a)  # type: ignore[operator]

        def count_step(*a: object) -> None:
            calls["step"] += 1
            step(*a)  # type: ignore[operator]

        return count_first, count_step, m, d

    monkeypatch.setattr(simulation, "VeloceModel", Model)
    monkeypatch.setattr(MultibodyPlant, "engine", counted)
    s = sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides(
        {"duration": 0.01, "simulation.fast_path": False}
    )
    result = simulate(s)
    assert result.status == "completed" and len(result.t) == 11
    assert calls["step"] == 10 * 2
    assert calls["first"] == 11 + (10 if split else 0)


def test_user_callback_suspended_during_a_run_and_restored():
    calls = []
    sentinel = lambda m, d: calls.append(d.time)  # noqa: E731
    mujoco.set_mjcb_control(sentinel)
    try:
        simulate(sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides({"duration": 0.05}))
        assert mujoco.get_mjcb_control() is sentinel
        assert calls == []  # the user's callback never ran inside the run
    finally:
        mujoco.set_mjcb_control(None)


def test_mujoco_reset_is_a_divergence_with_outputs_kept():
    """A plant so light that MuJoCo resets the state (NaN/Inf in qacc): the tick clock and
    data.time disagree, the run stops as diverged, keeps the rows up to the fault."""
    s = sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides(
        {"plant.mass_scale": 1e-3, "duration": 1.0}
    )
    r = simulate(s)
    assert r.status == "diverged"
    assert "reset" in r.message and re.search(r"mjWARN_BAD(QACC|QVEL) x\d", r.message)
    assert 0 < len(r.t) <= 51 and np.all(np.diff(r.t) > 0)
    assert r.stop_time == pytest.approx(0.05)


def test_a_diverging_run_writes_no_mujoco_log_into_the_current_folder(tmp_path, monkeypatch):
    """MuJoCo appends its warnings to MUJOCO_LOG.TXT in the current folder (a run from a
    user's folder left one there): during a run the file is off, the run's message names
    the warnings, and MuJoCo's log settings are what they were before and after."""
    monkeypatch.chdir(tmp_path)
    before = mujoco.MjLogConfig.get()
    s = sc.load(ROOT / "scenarios/pd_ff.toml").with_overrides(
        {"plant.mass_scale": 1e-3, "duration": 0.1}
    )
    r = simulate(s)
    assert r.status == "diverged" and re.search(r"mjWARN_BAD(QACC|QVEL) x\d", r.message)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    after = mujoco.MjLogConfig.get()
    assert (after.logto_file, after.logto_console, after.logfile) == (
        before.logto_file,
        before.logto_console,
        before.logfile,
    )
    assert after.logto_file  # MuJoCo's default: the test is not vacuous


def _subprocess(code: str, env: dict) -> dict:
    out = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


RUN_ALL_LAWS = """
    import json, time
    import veloce_mj_controllers
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    t0 = time.perf_counter()
    out = {}
    for name, extra in [("pd_ff", {}), ("mrac_pd_fo", {}), ("l1_ff_fo_adaptation", {}),
                        ("l1_ff_fo_filter", {}),
                        ("l1_ff_io", {"controller.params.filter_num": [2500.0],
                                      "controller.params.filter_den": [1.0, 70.0, 2500.0]})]:
        s = sc.load(f"scenarios/{name}.toml").with_overrides({"duration": 0.05, **extra})
        r = simulate(s)
        assert r.compiled and r.status == "completed", (name, r.status, r.message)
        out[name] = float(r.torque[-1, 0])
    from veloce_mj import jit  # every loop the runs compiled (one per law and constants)
    hits = sum(sum(f.stats.cache_hits.values()) for f in jit._COMPILED.values()
               if f.py_func.__qualname__.startswith("run_ticks"))
    print(json.dumps({"torques": out, "seconds": time.perf_counter() - t0, "hits": hits}))
"""


@pytest.mark.slow
@needs_numba
def test_compiled_path_under_bounds_checking_and_cached_across_processes(tmp_path):
    """Every compiled law variant runs under numba's bounds checking (an out-of-bounds index
    raises instead of reading memory that is not ours), with the same results; a second
    process loads the compiled loops from the on-disk cache instead of compiling."""
    env = {**os.environ, "VELOCE_CACHE_DIR": str(tmp_path / "plain")}
    env.pop("NUMBA_CACHE_DIR", None)
    first = _subprocess(RUN_ALL_LAWS, env)
    second = _subprocess(RUN_ALL_LAWS, env)
    assert first["hits"] == 0 and second["hits"] >= 3
    assert second["seconds"] < first["seconds"]
    checked = _subprocess(
        RUN_ALL_LAWS,
        {**env, "NUMBA_BOUNDSCHECK": "1", "VELOCE_CACHE_DIR": str(tmp_path / "checked")},
    )
    assert checked["torques"] == first["torques"]


@needs_numba
@pytest.mark.slow  # a compilation of its own in a fresh process (NUMBA_BOUNDSCHECK)
def test_bounds_checking_catches_an_out_of_bounds_law(tmp_path):
    """The guard used above does catch a law that indexes past its arrays."""
    code = """
        import json
        import numpy as np
        from veloce_mj.engine import scenario as sc
        from veloce_mj.control.controller import Controller, register
        from veloce_mj.control.layout import Layout, vector
        from veloce_mj.engine.simulation import simulate

        @register("oob_probe")
        class Probe(Controller):
            layout = Layout(params=(vector("gain", "N m/rad"),))
            def setup(self, context):
                return {"gain": 1.0}
            @staticmethod
            def law(k, t, q, q_dot, tau, p, s, tab, sig):
                for j in range(4):
                    tau[j] = p.gain[j + 1] * 0.0
        s = sc.validate({"name": "probe", "controller": {"name": "oob_probe"},
                         "trajectory": {"name": "appendix6"}, "duration": 0.01})
        try:
            simulate(s)
            print(json.dumps({"raised": False}))
        except IndexError:
            print(json.dumps({"raised": True}))
    """
    env = {**os.environ, "NUMBA_BOUNDSCHECK": "1", "VELOCE_CACHE_DIR": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    assert _subprocess(code, env)["raised"]


SPLIT_COMPILE = """
    import json
    from numba.core import event
    import veloce_mj_controllers
    from veloce_mj import jit
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.plant.drive import actuate, measure
    from veloce_mj.engine.loop import record
    from veloce_mj_controllers.l1_ff import l1_core_step
    from veloce_mj_controllers.mrac_pd import mrac_pd_step
    compiled = []
    class Seen(event.Listener):
        def on_start(self, ev): pass
        def on_end(self, ev): compiled.append(ev.data["dispatcher"].py_func.__qualname__)
    event.register("numba:compile", Seen())
    def dispatchers(f):  # every dispatcher of kernel f (one per set of bound constants)
        mark = f.__name__ + "_callee"
        return [d for d in jit._COMPILED.values()
                if getattr(getattr(d, "py_func", None), "__qualname__", "").startswith(mark)]
    def overloads(kernels):
        return {f.__name__: sum(len(d.overloads) for d in dispatchers(f)) for f in kernels}
    out = {}
    for name, own in (("mrac_pd_io", mrac_pd_step), ("l1_ff_io", l1_core_step)):
        compiled.clear()
        kernels = (own, measure, record, actuate)
        before = overloads(kernels)
        s = sc.load(f"scenarios/{name}.toml").with_overrides({"duration": 0.05})
        r = simulate(s)
        assert r.compiled and r.status == "completed", r.message
        after = overloads(kernels)
        out[name] = {
            "compiled_here": [q.split("_callee")[0] for q in compiled if "_callee" in q],
            "loops": sum(q.startswith("run_ticks") for q in compiled),
            "installed": {k: after[k] - before[k] for k in after},
            "cached": {f.__name__: all(jit.compiled_before(d) for d in dispatchers(f))
                       for f in kernels},
            "torque": float(r.torque[-1, 0]),
        }
    print(json.dumps(out))
"""


@pytest.mark.slow  # two cold compiles in a fresh process, and the two runs again here
@needs_numba
def test_a_cold_loop_shares_its_kernels_with_a_forked_copy(tmp_path):
    """A cold start of MRAC-PD and of L1-FF (each declares its law's step, ``law_kernels``)
    compiles the law's step here, taken first, while a forked copy takes the next kernels
    (the sensor model, the record, the actuation) from the queue. This process installs the
    copy's compiled forms: no kernel is compiled twice (numba's compile events of this
    process), the loop's compile compiles none of them again, the disk cache holds every
    one, and each run gives the torque of a run compiled in one process."""
    if not __import__("veloce_mj.engine.forked", fromlist=["x"]).can_fork():
        pytest.skip("the platform does not fork (Linux only)")
    env = {**os.environ, "VELOCE_CACHE_DIR": str(tmp_path / "cold"), "VELOCE_SPLIT_COMPILE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)
    cold = _subprocess(SPLIT_COMPILE, env)
    kernels = ("measure", "record", "actuate")
    for own, got in zip(("mrac_pd_step", "l1_core_step"), cold.values(), strict=True):
        here = got["compiled_here"]
        assert got["loops"] == 1 and own in here and len(set(here)) == len(here), got
        assert got["installed"][own] == 1 and all(got["cached"].values()), got
    mrac = cold["mrac_pd_io"]  # the first run: every shared kernel compiled for it
    assert mrac["installed"] == dict.fromkeys(("mrac_pd_step", *kernels), 1)
    assert set(kernels) - set(mrac["compiled_here"]), mrac  # the copy took some of them
    for name, got in cold.items():
        ref = simulate(sc.load(ROOT / f"scenarios/{name}.toml").with_overrides({"duration": 0.05}))
        assert got["torque"] == float(ref.torque[-1, 0]), name
