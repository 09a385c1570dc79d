"""The drive kernels (veloce_mj.plant.drive) against closed forms, interpreted and compiled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from veloce_mj.jit import HAVE_NUMBA, compiled, specialize
from veloce_mj.plant import drive
from veloce_mj.plant.effects import PlantOptions

DT, H = 1e-3, 5e-4
FORMS = [("interpreted", lambda f: f)]
if HAVE_NUMBA:
    FORMS.append(("compiled", compiled))


def settings(**options):
    """The drive's constants for plant ``options`` (PlantOptions fields, SI units)."""
    return drive.drive_settings(PlantOptions(**options), dt=DT, h=H)


def estimate(form, cfg, q_of_k, n, noise=None):
    """Measured (q, q_dot) over n ticks for true positions q_of_k(k) (4,) rad."""
    measure = form(drive.measure)
    st = drive.drive_state(cfg.delay)
    noise = np.zeros((n, 8)) if noise is None else noise
    q_meas, q_dot_meas = np.zeros(4), np.zeros(4)
    out_q, out_v = np.zeros((n, 4)), np.zeros((n, 4))
    for k in range(n):
        measure(
            k=k,
            dt=DT,
            noise=noise,
            q=q_of_k(k),
            q_dot=np.zeros(4),
            q_meas=q_meas,
            q_dot_meas=q_dot_meas,
            cfg=cfg,
            st=st,
        )
        out_q[k], out_v[k] = q_meas, q_dot_meas
    return out_q, out_v


@pytest.mark.parametrize("name,form", FORMS)
def test_difference_estimator_on_a_ramp_is_exact_after_the_first_tick(name, form):
    """q = v t exactly: (q_k - q_k-1) / dt = v to rounding (1e-9 rad/s); v_0 = 0."""
    v = np.array([0.5, -1.0, 2.0, 0.1])
    _, vel = estimate(form, settings(velocity_estimator="difference"), lambda k: v * k * DT, 20)
    assert np.all(vel[0] == 0.0)
    np.testing.assert_allclose(vel[1:], np.tile(v, (19, 1)), atol=1e-9)


@pytest.mark.parametrize("name,form", FORMS)
def test_filtered_estimator_on_a_ramp_follows_the_first_order_closed_form(name, form):
    """The difference of a ramp is a step v from tick 1; its low-pass is v (1 - a^k) for
    k >= 1, a = exp(-2 pi f dt) (1e-9 relative)."""
    v, f = np.array([0.5, -1.0, 2.0, 0.1]), 50.0
    _, vel = estimate(form, settings(velocity_estimator="filtered", velocity_filter_hz=f),
                      lambda k: v * k * DT, 40)  # fmt: skip
    a = math.exp(-2 * math.pi * f * DT)
    k = np.arange(40)[:, None]
    expected = np.where(k == 0, 0.0, v * (1 - a**k))
    np.testing.assert_allclose(vel, expected, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name,form", FORMS)
def test_quadrature_encoder_quantizes_to_a_quarter_pulse(name, form):
    """ppr 5000 with quadrature: positions are whole multiples of 2 pi / 20000 and within
    half a count of the truth; the difference velocity is a multiple of res / dt."""
    res = 2 * math.pi / (4 * 5000)
    rng = np.random.default_rng(0)
    truth = rng.uniform(-1, 1, (30, 4))
    cfg = settings(encoder_ppr=5000, encoder_quadrature=True, velocity_estimator="difference")
    assert cfg.resolution == res
    q, vel = estimate(form, cfg, lambda k: truth[k], 30)
    counts = q / res
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    assert np.abs(q - truth).max() <= res / 2 + 1e-15
    steps = vel[1:] * DT / res
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)


def run_actuate(form, cfg, commands, q_dot=None, n_sub=2):
    """Applied torque at each physics step for the commands (n, 4) of n ticks."""
    actuate, apply, hold = form(drive.actuate), form(drive.apply_torque), form(drive.hold)
    q_dot = np.zeros(4) if q_dot is None else q_dot
    st = drive.drive_state(cfg.delay)
    tau, ctrl = np.zeros(4), np.zeros(4)
    actuators = np.arange(4, dtype=np.int64)
    applied = []
    for k, cmd in enumerate(commands):
        actuate(k=k, tau_cmd=np.asarray(cmd, dtype=float), q_dot=q_dot, tau=tau, cfg=cfg, st=st)
        apply(ctrl, actuators, tau, cfg, st)
        for _ in range(n_sub):
            applied.append(ctrl.copy())
            hold(ctrl, actuators, cfg, st)
    return np.array(applied)


@pytest.mark.parametrize("name,form", FORMS)
@pytest.mark.parametrize("delay", [1, 3])
def test_delay_shifts_the_applied_torque_by_exactly_k_periods(name, form, delay):
    rng = np.random.default_rng(delay)
    cmds = rng.normal(size=(25, 4))
    applied = run_actuate(form, settings(control_delay=delay), cmds)[::2]  # first step of each tick
    np.testing.assert_array_equal(applied[delay:], cmds[:-delay])
    np.testing.assert_array_equal(applied[:delay], np.tile(cmds[0], (delay, 1)))  # steady start


@pytest.mark.parametrize("name,form", FORMS)
def test_torque_loop_step_response_is_the_first_order_closed_form(name, form):
    """A command step u0 -> u1 at tick 1: over physics step n >= n_sub the plant is given the
    lag's mean over the step, u1 + (u0 - u1) b^(n - n_sub) (1 - b) / (2 pi f h),
    b = exp(-2 pi f h) (exact to rounding, 1e-12 N m)."""
    f, n_sub = 300.0, 2
    u0, u1 = np.array([1.0, -2.0, 0.5, 0.0]), np.array([3.0, 1.0, -0.5, 2.0])
    applied = run_actuate(form, settings(actuator_bandwidth_hz=f), [u0] + [u1] * 20, n_sub=n_sub)
    b, rate = math.exp(-2 * math.pi * f * H), 2 * math.pi * f * H
    n = np.arange(len(applied))[:, None]
    mean = u1 + (u0 - u1) * b ** np.maximum(n - n_sub, 0) * (1 - b) / rate
    np.testing.assert_allclose(applied, np.where(n < n_sub, u0, mean), atol=1e-12)


@pytest.mark.parametrize("name,form", FORMS)
@pytest.mark.parametrize("n_sub", [1, 2, 4])
def test_torque_loop_impulse_is_the_continuous_loops_at_any_step(name, form, n_sub):
    """What the plant is given over the physics steps integrates to the continuous lag's
    torque impulse exactly, whatever the step: a command step u0 -> u1 at t1 = dt gives
    int_0^T tau dt = u0 T + (u1 - u0) [(T - t1) - (1 - exp(-w (T - t1))) / w], w = 2 pi f
    (1e-12 relative), the same at h, h/2, h/4 for one control period dt."""
    f, ticks, dt = 200.0, 12, 2 * H
    h = dt / n_sub
    u0, u1 = np.array([1.0, -2.0, 0.5, 0.0]), np.array([3.0, 1.0, -0.5, 2.0])
    cfg = drive.drive_settings(PlantOptions(actuator_bandwidth_hz=f), dt=dt, h=h)
    applied = run_actuate(form, cfg, [u0] + [u1] * (ticks - 1), n_sub=n_sub)
    w, span = 2 * math.pi * f, ticks * dt - dt
    exact = u0 * ticks * dt + (u1 - u0) * (span + math.expm1(-w * span) / w)
    np.testing.assert_allclose(applied.sum(axis=0) * h, exact, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name,form", FORMS)
def test_saturation_and_speed_clamp_act_on_the_delayed_command(name, form):
    cmds = np.array([[200.0, -200.0, 5.0, 5.0]] * 4)
    q_dot = np.array([0.0, 0.0, 100.0, -100.0])
    cfg = settings(control_delay=1, torque_limit=127.0, speed_limit=50.0)
    applied = run_actuate(form, cfg, cmds, q_dot=q_dot)
    np.testing.assert_array_equal(applied[-1], [127.0, -127.0, 0.0, 5.0])


# The drive's compile-time constants (drive.drive_constants): bound by the compiled loop in the
# kernels that read them; each states what the settings decide, so binding them changes no
# number, and a False one drops its branch.
DRIVE_CASES = {
    "ideal": {},
    "encoder, filtered estimator": dict(
        encoder_ppr=5000, velocity_estimator="filtered", velocity_filter_hz=200.0
    ),
    "noise, torque loop, delay": dict(
        position_noise=1e-5, velocity_noise=1e-3, actuator_bandwidth_hz=300.0, control_delay=1
    ),
}


def test_drive_constants_state_what_the_settings_decide():
    """Exact: the ideal plant has neither sensors nor a torque loop, each effect turns its
    constant on."""
    assert drive.drive_constants(settings()) == {"DRIVE_SENSORS": False, "DRIVE_LAG": False}
    assert drive.drive_constants(settings(encoder_ppr=5000))["DRIVE_SENSORS"] is True
    assert drive.drive_constants(settings(velocity_noise=1e-3))["DRIVE_SENSORS"] is True
    assert drive.drive_constants(settings(velocity_estimator="difference"))["DRIVE_SENSORS"] is True
    assert drive.drive_constants(settings(actuator_bandwidth_hz=300.0)) == {
        "DRIVE_SENSORS": False,
        "DRIVE_LAG": True,
    }


def bound_forms(constants):
    """The kernels with ``constants`` bound, interpreted (specialize) and compiled."""
    forms = [("interpreted, bound", lambda f: specialize(f, **constants))]
    if HAVE_NUMBA:
        forms.append(("compiled, bound", lambda f: compiled(f, **constants)))
    return forms


@pytest.mark.parametrize("case", DRIVE_CASES)
def test_kernels_with_the_drive_constants_bound_compute_the_reference_bit_for_bit(case):
    """Tolerance 0 (np.array_equal): the sensor model's readings and the applied torque of
    every physics step, with the drive's constants bound, against the unbound reference."""
    cfg = settings(**DRIVE_CASES[case])
    rng = np.random.default_rng(3)
    noise = rng.normal(0.0, 1e-4, (40, 8))
    path = lambda k: 0.3 * np.sin(0.05 * k + np.arange(4))  # noqa: E731 - a path of k
    commands = rng.normal(0.0, 2.0, (20, 4))
    q_ref, v_ref = estimate(lambda f: f, cfg, path, 40, noise)
    applied_ref = run_actuate(lambda f: f, cfg, commands)
    for name, form in bound_forms(drive.drive_constants(cfg)):
        q, v = estimate(form, cfg, path, 40, noise)
        assert np.array_equal(q, q_ref), name
        assert np.array_equal(v, v_ref), name
        assert np.array_equal(run_actuate(form, cfg, commands), applied_ref), name


def test_a_false_drive_constant_drops_its_branch():
    """Exact: bound False, the sensor model copies the true state although the settings have
    noise, and the drive applies the command without its torque loop (a constant that did not
    reach the kernels would leave the noise and the lag in)."""
    cfg = settings(position_noise=1e-5, actuator_bandwidth_hz=300.0)
    noise = np.full((5, 8), 1e-3)
    path = lambda k: np.full(4, 0.1 * k)  # noqa: E731 - a path of k
    commands = np.array([[1.0, -1.0, 2.0, 0.5], [3.0, 1.0, -2.0, 0.0], [3.0, 1.0, -2.0, 0.0]])
    true_q, unlagged = np.array([path(k) for k in range(5)]), np.repeat(commands, 2, axis=0)
    # unbound, the settings' noise and lag are in (the step lags: the loop starts settled)
    assert not np.array_equal(estimate(lambda f: f, cfg, path, 5, noise)[0], true_q)
    assert not np.array_equal(run_actuate(lambda f: f, cfg, commands), unlagged)
    for name, form in bound_forms({"DRIVE_SENSORS": False, "DRIVE_LAG": False}):
        q, v = estimate(form, cfg, path, 5, noise)
        assert np.array_equal(q, true_q), name
        assert np.array_equal(v, np.zeros((5, 4))), name
        assert np.array_equal(run_actuate(form, cfg, commands), unlagged), name


def test_the_loop_binds_the_drive_constants_of_its_plant(monkeypatch: pytest.MonkeyPatch):
    """Exact: a run's loop binds its drive's constants with its law's (the ideal plant's
    kernels compile without sensor and torque-loop branches, the hardware preset's with)."""
    from veloce_mj.engine import loop
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate
    from veloce_mj.resources import scenario_file

    seen: dict[bool, dict[str, object]] = {}  # by the drive's sensors setting

    def advance(self, k_start, k_stop):  # type: ignore[no-untyped-def]
        seen[self.dcfg.sensors] = dict(self._constants)
        raise KeyboardInterrupt  # nothing to compile or run here

    monkeypatch.setattr(loop.ControlLoop, "advance", advance)
    for preset in ("ideal", "hardware"):
        s = sc.load(scenario_file("pd_ff")).with_overrides(
            {"duration": 0.01, "plant.preset": preset}
        )
        simulate(s)
    assert seen[False] == {"DRIVE_SENSORS": False, "DRIVE_LAG": False}
    assert seen[True]["DRIVE_SENSORS"] is True
    assert seen[True]["DRIVE_LAG"] is True
