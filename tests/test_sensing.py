"""Sensing as drives do it (veloce_mj.plant.drive, docs/sensing.md): the tracking observer,
the 1/T (period) estimator and the sin/cos encoder's interpolation against closed forms and
limits, interpreted and compiled."""

from __future__ import annotations

import math

import numpy as np
import pytest

from veloce_mj.jit import HAVE_NUMBA, compiled
from veloce_mj.plant import drive
from veloce_mj.plant.effects import PlantOptions

DT = 1e-4
FORMS = [("interpreted", lambda f: f)]
if HAVE_NUMBA:
    FORMS.append(("compiled", compiled))
#: Quadrature encoder of the robot (5000 ppr): resolution 2 pi / 20000 rad.
ENCODER = {"encoder_ppr": 5000, "encoder_quadrature": True}
RES = 2 * math.pi / 20000


def settings(dt: float = DT, **options):
    """The drive's constants for plant ``options`` (PlantOptions fields, SI units)."""
    return drive.drive_settings(PlantOptions(**options), dt=dt, h=dt)


def estimate(form, cfg, q, dt=DT, noise=None, phase=None):
    """Measured (q, q_dot) (n, 4) for the true positions ``q`` (n, 4) rad, one per tick
    (``phase``: the encoder grid's (4,) counts, default aligned)."""
    measure = form(drive.measure)
    st = drive.drive_state(cfg.delay, phase)
    n = len(q)
    noise = np.zeros((n, 8)) if noise is None else noise
    q_meas, q_dot_meas = np.zeros(4), np.zeros(4)
    out_q, out_v = np.zeros((n, 4)), np.zeros((n, 4))
    for k in range(n):
        measure(
            k=k,
            dt=dt,
            noise=noise,
            q=np.ascontiguousarray(q[k]),
            q_dot=np.zeros(4),
            q_meas=q_meas,
            q_dot_meas=q_dot_meas,
            cfg=cfg,
            st=st,
        )
        out_q[k], out_v[k] = q_meas, q_dot_meas
    return out_q, out_v


def ramp(v, n, dt=DT):
    """q_k = v k dt (n, 4) rad."""
    return np.arange(n)[:, None] * dt * np.asarray(v)[None, :]


# -- tracking observer -------------------------------------------------------------------


@pytest.mark.parametrize("dt", [1e-4, 1e-3])
def test_observer_gains_put_a_double_pole_at_the_image_of_the_bandwidth(dt):
    """z^2 - (2 - l1 - l2 dt) z + (1 - l1) = (z - p)^2, p = exp(-2 pi f dt)."""
    f = 150.0
    l1, l2 = drive.observer_gains(f, dt)
    p = math.exp(-2 * math.pi * f * dt)
    assert 2 - l1 - l2 * dt == pytest.approx(2 * p, rel=1e-14)
    assert 1 - l1 == pytest.approx(p * p, rel=1e-14)


@pytest.mark.parametrize("name,form", FORMS)
@pytest.mark.parametrize("dt", [1e-4, 1e-3])
def test_tracking_step_response_is_its_transfer_function(name, form, dt):
    """A count step c at tick 1 (locked on 0 at tick 0): l2 z (z - 1) / (z - p)^2 gives
    v_k = c l2 k p^(k - 1), k >= 1 (1e-12 relative)."""
    f, c = 200.0, 50 * RES
    cfg = settings(dt, velocity_estimator="tracking", velocity_observer_hz=f, **ENCODER)
    n = 60
    q = np.zeros((n, 4))
    q[1:] = c * np.array([1.0, -1.0, 2.0, 0.5])
    _, vel = estimate(form, cfg, q, dt)
    l1, l2 = drive.observer_gains(f, dt)
    p = math.exp(-2 * math.pi * f * dt)
    k = np.arange(n)[:, None]
    expected = np.where(k == 0, 0.0, q[-1] * l2 * k * p ** np.maximum(k - 1, 0))
    np.testing.assert_allclose(vel, expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("name,form", FORMS)
def test_tracking_follows_a_ramp_with_no_steady_state_error(name, form):
    """Type 2: without quantization the error decays as (k + 1) p^k; after 0.1 s (about
    125 time constants at 200 Hz) the estimate is the ramp's rate to rounding."""
    v = np.array([0.5, -1.0, 2.0, 0.1])
    cfg = settings(velocity_estimator="tracking", velocity_observer_hz=200.0)  # no encoder
    assert cfg.resolution == 0.0 and cfg.sensors
    _, vel = estimate(form, cfg, ramp(v, 1001))
    np.testing.assert_allclose(vel[-1], v, rtol=1e-9)


@pytest.mark.parametrize("name,form", FORMS)
def test_tracking_on_counts_averages_to_the_true_rate(name, form):
    """On quantized counts the estimate jitters about the rate; its mean over the last
    0.5 s is the rate within 2 counts over the window."""
    v = np.array([0.5, -1.0, 2.0, 0.1])
    cfg = settings(velocity_estimator="tracking", velocity_observer_hz=200.0, **ENCODER)
    n = 10001
    _, vel = estimate(form, cfg, ramp(v, n))
    window = vel[n // 2 :]
    assert np.all(np.abs(window.mean(axis=0) - v) <= 2 * RES / (len(window) * DT))


# -- period (1/T) estimator --------------------------------------------------------------


def period_closed_form(v, n, clock, dt=DT):
    """The 1/T estimate of q = v t, v > 0, from the edges' closed-form times
    t_m = (m + 1/2) res / v (m = 0, 1, ...; count m + 1 entered), for ticks with an edge."""
    tau = (lambda t: math.floor(t * clock) / clock) if clock else (lambda t: t)
    out = np.full(n, np.nan)
    ref_count, ref_time = 0, 0.0
    for k in range(1, n):
        last = math.floor(v * k * dt / RES - 0.5)  # last edge index by tick k
        prev = math.floor(v * (k - 1) * dt / RES - 0.5)
        if last >= 0 and last > prev:
            t = tau((last + 0.5) * RES / v)
            out[k] = (last + 1 - ref_count) * RES / (t - ref_time)
            ref_count, ref_time = last + 1, t
    return out


@pytest.mark.parametrize("name,form", FORMS)
@pytest.mark.parametrize("clock", [0.0, 1e7, 1e6])
def test_period_estimate_at_constant_speed_is_exact_up_to_the_clock(name, form, clock):
    """Fast (several counts per period) and slow (a count every few periods) ramps, both
    signs: at each tick with an edge the estimate is the closed form's (1e-9 relative); with
    no clock (exact edge times) that is the true rate from the second edge period on."""
    v = np.array([2.0, -2.0, 0.5, -0.5])  # 0.64 and 0.16 counts per period at 0.1 ms
    v[:2] *= 20  # fast: 12.7 counts per period
    n = 400
    cfg = settings(velocity_estimator="period", encoder_clock_hz=clock, **ENCODER)
    _, vel = estimate(form, cfg, ramp(v, n))
    for j in range(4):
        expected = period_closed_form(abs(v[j]), n, clock) * np.sign(v[j])
        has_edge = ~np.isnan(expected)
        np.testing.assert_allclose(vel[has_edge, j], expected[has_edge], rtol=1e-9)
        if clock == 0.0:
            later = np.flatnonzero(has_edge)[1:]
            np.testing.assert_allclose(vel[later, j], v[j], rtol=1e-9)
        else:  # within one clock tick over the edges' span
            later = np.flatnonzero(has_edge)[2:]
            span = RES / abs(v[j])
            assert np.all(np.abs(vel[later, j] - v[j]) <= abs(v[j]) / (clock * span - 1) + 1e-9)


@pytest.mark.parametrize("name,form", FORMS)
def test_period_estimate_without_edges_is_bounded_by_one_count_over_the_elapsed_time(name, form):
    """A ramp that stops between two counts: the periods without an edge keep the last
    estimate, bounded by res / (t_k - t_edge): it decays as 1/t to zero."""
    v, n_move, n = 0.5, 200, 3000
    q = np.minimum(np.arange(n) * DT, n_move * DT) * v
    q = np.repeat(q[:, None], 4, axis=1)
    cfg = settings(velocity_estimator="period", **ENCODER)
    _, vel = estimate(form, cfg, q)
    t_edge = (math.floor(v * n_move * DT / RES - 0.5) + 0.5) * RES / v  # the last edge
    k = np.arange(n)
    after = k * DT > t_edge + 2 * DT
    expected = np.minimum(v, RES / (k[after] * DT - t_edge))
    np.testing.assert_allclose(vel[after, 0], expected, rtol=1e-9)
    assert vel[-1, 0] < 2 * RES / ((n - 1) * DT - t_edge)


# -- interpolation -----------------------------------------------------------------------


@pytest.mark.parametrize("name,form", FORMS)
@pytest.mark.parametrize("quadrature,interpolation", [(True, 1), (True, 16), (False, 256)])
def test_interpolation_scales_the_resolution(name, form, quadrature, interpolation):
    """res = 2 pi / (ppr (4 or 1) m); m = 1 is the options' own; positions are whole counts
    within half a count of the truth; difference steps are whole counts per period."""
    options = {"encoder_ppr": 5000, "encoder_quadrature": quadrature}
    cfg = settings(velocity_estimator="difference", encoder_interpolation=interpolation, **options)
    res = 2 * math.pi / (5000 * (4 if quadrature else 1) * interpolation)
    assert cfg.resolution == pytest.approx(res, rel=1e-15)
    if interpolation == 1:
        assert cfg.resolution == PlantOptions(**options).encoder_resolution
    truth = np.random.default_rng(interpolation).uniform(-1, 1, (30, 4))
    q, vel = estimate(form, cfg, truth)
    counts = q / res
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6 * interpolation)
    assert np.abs(q - truth).max() <= res / 2 * (1 + 1e-9)
    steps = vel[1:] * DT / res
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6 * interpolation)


# -- the encoder's phase -----------------------------------------------------------------

PHASE = np.array([0.3, -0.5, 0.0, 0.4999])


@pytest.mark.parametrize("name,form", FORMS)
def test_the_phase_shifts_the_count_grid(name, form):
    """q_meas = (round(q / res + phi) - phi) res (exactly, both forms); within half a count
    of the truth; zero phase is the aligned grid's round(q / res) res (bit for bit)."""
    cfg = settings(velocity_estimator="difference", **ENCODER)
    truth = np.random.default_rng(3).uniform(-1, 1, (200, 4))
    q, _ = estimate(form, cfg, truth, phase=PHASE)
    expected = (np.round(truth / cfg.resolution + PHASE) - PHASE) * cfg.resolution
    np.testing.assert_array_equal(q, expected)
    assert np.abs(q - truth).max() <= RES / 2 * (1 + 1e-9)
    assert not np.array_equal(q[:, 0], estimate(form, cfg, truth)[0][:, 0])
    aligned, _ = estimate(form, cfg, truth, phase=np.zeros(4))
    np.testing.assert_array_equal(aligned, np.round(truth / cfg.resolution) * cfg.resolution)


@pytest.mark.parametrize("name,form", FORMS)
def test_the_period_estimator_reads_the_shifted_grid_at_the_true_rate(name, form):
    """A constant rate through a shifted grid: from the second edge period on, the 1/T
    estimate is the true rate (1e-9 relative), fast and slow, both signs."""
    v = np.array([40.0, -40.0, 0.5, -0.5])
    cfg = settings(velocity_estimator="period", **ENCODER)
    q = ramp(v, 400)
    _, vel = estimate(form, cfg, q, phase=PHASE)
    counts = np.round(q / cfg.resolution + PHASE)
    for j in range(4):
        later = np.flatnonzero(np.diff(counts[:, j]) != 0.0)[1:] + 1  # ticks with an edge
        assert len(later) > 5
        np.testing.assert_allclose(vel[later, j], v[j], rtol=1e-9)


def test_the_seed_draws_the_encoder_phase_on_a_stream_of_its_own():
    """``encoder_phase = "random"`` (the hardware preset's): each seed its phases, uniform
    over one count (Kolmogorov-Smirnov over 400 seeds: p > 0.01), the same seed the same,
    the noise samples unchanged by it; ``"aligned"``: zeros."""
    from scipy.stats import kstest

    from veloce_mj.engine import scenario as sc
    from veloce_mj.plant.effects import Sensors

    base = sc.validate(
        {
            "name": "x",
            "controller": {"name": "pd_ff"},
            "trajectory": {"name": "single_move"},
            "plant": {"preset": "hardware", "position_noise": 1e-5},
        }
    )

    def sensors(seed, phase="random"):
        s = base.with_overrides({"seed": seed, "plant.encoder_phase": phase})
        options = PlantOptions.from_scenario(s["plant"], s["seed"])
        return Sensors(options, np.random.default_rng(s["seed"]), 50)

    draws = np.array([sensors(seed).encoder_phase for seed in range(400)])
    assert draws.min() >= -0.5 and draws.max() < 0.5
    assert kstest(draws.ravel(), "uniform", args=(-0.5, 1.0)).pvalue > 0.01
    assert len({tuple(d) for d in draws}) == 400
    np.testing.assert_array_equal(sensors(7).encoder_phase, draws[7])
    np.testing.assert_array_equal(sensors(7).noise, sensors(7, "aligned").noise)
    assert not sensors(7, "aligned").encoder_phase.any()


def test_a_random_phase_without_an_encoder_is_refused():
    from veloce_mj.engine import scenario as sc
    from veloce_mj.errors import ScenarioError

    with pytest.raises(ScenarioError, match="plant.encoder_phase.*needs an encoder"):
        sc.validate(
            {
                "name": "x",
                "controller": {"name": "pd_ff"},
                "trajectory": {"name": "single_move"},
                "plant": {"encoder_phase": "random"},
            }
        )


def test_hardware_runs_of_two_seeds_measure_differently_without_parameter_error():
    """The hardware preset with the parameter error off: the seed still moves the result
    (the encoder's phase), the same seed gives the same bits."""
    from pathlib import Path

    import veloce_mj_controllers  # noqa: F401
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate

    root = Path(__file__).resolve().parent.parent
    s = sc.load(root / "scenarios" / "pd_ff.toml").with_overrides(
        {"duration": 0.3, "plant.preset": "hardware", "plant.parameter_error": 0.0}
    )
    a, b = simulate(s), simulate(s.with_overrides({"seed": 1}))
    assert not np.array_equal(a.torque, b.torque)
    np.testing.assert_array_equal(a.torque, simulate(s).torque)


# -- one source --------------------------------------------------------------------------


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
@pytest.mark.parametrize("estimator", ["tracking", "period"])
@pytest.mark.parametrize("clock", [0.0, 2e7])
def test_compiled_estimators_equal_the_interpreted_bit_for_bit(estimator, clock):
    """A noisy sinusoid with reversals, through both forms: the same bits."""
    n = 2000
    t = np.arange(n)[:, None] * DT
    q = 0.3 * np.sin(2 * math.pi * np.array([3.0, 5.0, 7.0, 11.0]) * t)
    noise = np.random.default_rng(5).normal(0.0, 1.0, (n, 8)) * np.repeat([2e-5, 1e-3], 4)
    cfg = settings(
        velocity_estimator=estimator,
        encoder_clock_hz=clock,
        encoder_interpolation=4,
        position_noise=2e-5,
        **ENCODER,
    )
    ref = estimate(FORMS[0][1], cfg, q, noise=noise)
    fast = estimate(compiled, cfg, q, noise=noise)
    for a, b in zip(ref, fast, strict=True):
        np.testing.assert_array_equal(a, b)


# -- the seed ----------------------------------------------------------------------------


def test_the_seed_draws_sensor_noise_apart_from_the_parameter_draw():
    """With measurement noise on (the hardware preset has none: there the seed draws the
    parameter error and the encoder's phase), each seed draws its own noise, the same seed
    the same noise, and the noise does not depend on the parameter error (its own stream)."""
    from veloce_mj.engine import scenario as sc
    from veloce_mj.plant.effects import Sensors, parameter_factors

    base = sc.validate(
        {
            "name": "x",
            "controller": {"name": "pd_ff"},
            "trajectory": {"name": "single_move"},
            "plant": {"preset": "hardware", "position_noise": 1e-5},
        }
    )

    def draw(seed, **plant):
        s = base.with_overrides({"seed": seed, **{f"plant.{k}": v for k, v in plant.items()}})
        options = PlantOptions.from_scenario(s["plant"], s["seed"])
        return Sensors(options, np.random.default_rng(s["seed"]), 100).noise, options

    n0, o0 = draw(0)
    n1, o1 = draw(1)
    assert np.abs(n0[:, :4]).max() > 0 and not np.array_equal(n0, n1)
    np.testing.assert_array_equal(n0, draw(0)[0])
    np.testing.assert_array_equal(n0, draw(0, parameter_error=0.0)[0])
    assert parameter_factors(o0) != parameter_factors(o1)
    quiet, _ = draw(1, position_noise=0.0)
    assert not quiet.any()  # the preset alone: no sensor noise, whatever the seed


@pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")
@pytest.mark.parametrize(
    "plant",
    [
        {"velocity_estimator": "tracking", "velocity_observer_hz": 300.0},
        {"velocity_estimator": "period", "encoder_clock_hz": 1e7, "encoder_interpolation": 8},
    ],
)
def test_a_run_with_the_new_estimators_is_the_same_compiled_and_interpreted(plant):
    """PD-FF on the hardware preset with the estimator replaced, 0.2 s at 0.1 ms: the
    compiled loop records the interpreted one's bits."""
    from pathlib import Path

    import veloce_mj_controllers  # noqa: F401
    from veloce_mj.engine import scenario as sc
    from veloce_mj.engine.simulation import simulate

    root = Path(__file__).resolve().parent.parent
    over = {f"plant.{k}": v for k, v in plant.items()}
    s = sc.load(root / "scenarios" / "pd_ff.toml").with_overrides(
        {
            "duration": 0.2,
            "plant.preset": "hardware",
            "plant.position_noise": 1e-5,
            "simulation.control_period": 1e-4,
            "simulation.timestep": 1e-4,
            **over,
        }
    )
    ref = simulate(s.with_overrides({"simulation.fast_path": False}))
    fast = simulate(s.with_overrides({"simulation.fast_path": True}))
    assert not ref.compiled and fast.compiled
    assert ref.status == fast.status == "completed"
    for name in ref.ARRAYS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


def test_the_sensing_page_holds_the_benchmark_tables():
    """docs/sensing.md prints the stored benchmark's tables
    (``python benchmarks/velocity_estimators.py --tables``)."""
    import importlib.util
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    spec = importlib.util.spec_from_file_location(
        "velocity_estimators", root / "benchmarks" / "velocity_estimators.py"
    )
    assert spec is not None and spec.loader is not None
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    page = (root / "docs" / "sensing.md").read_text()
    for table in bench.tables(json.loads(bench.OUT.read_text())).split("\n\n"):
        assert table.strip() in page
