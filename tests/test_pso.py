"""Global-best PSO (appendix 5): convergence, penalty, determinism, resume, parallel evaluation.

Tolerances were set from 20-40 seeds each: with Table 5.1's defaults (12 particles,
80 iterations) the 3-D sphere ends below 1e-4 for every seed tried;
Rastrigin-2D with 30 particles x 150 iterations finds the global minimum for every seed
tried (cost below 1e-6).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from helpers_core import rastrigin, rosenbrock, sphere

from veloce_mj.design.tuning import pso
from veloce_mj.errors import DivergenceError, ParameterError


def _equal_results(a: pso.PSOResult, b: pso.PSOResult) -> None:
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.best_position, b.best_position)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.velocities, b.velocities)
    np.testing.assert_array_equal(a.personal_best_positions, b.personal_best_positions)
    np.testing.assert_array_equal(a.personal_best_costs, b.personal_best_costs)
    assert a.best_cost == b.best_cost
    assert (a.n_iterations, a.n_evaluations) == (b.n_iterations, b.n_evaluations)


def test_defaults_are_table_5_1():
    c = pso.PSOConfig()
    assert (c.inertia, c.c1, c.c2, c.n_particles, c.n_iterations) == (0.8, 1.6, 1.4, 12, 80)


def test_sphere_with_thesis_defaults():
    seen = []
    r = pso.minimize(
        pso.SerialEvaluator(sphere),
        [(-5.0, 5.0)] * 3,
        seed=1,
        progress=lambda it, best: seen.append((it, best)),
    )
    assert r.best_cost < 1e-4
    assert np.max(np.abs(r.best_position)) < 1e-2
    assert r.n_iterations == 80 and r.n_evaluations == 960
    assert r.history.shape == (80,)
    assert np.all(np.diff(r.history) <= 0.0)  # the global best never worsens
    assert seen == [(i + 1, h) for i, h in enumerate(r.history)]
    assert r.best_cost == r.history[-1] == sphere(r.best_position)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rastrigin_2d_global_minimum(seed):
    cfg = pso.PSOConfig(n_particles=30, n_iterations=150)
    r = pso.minimize(pso.SerialEvaluator(rastrigin), [(-5.12, 5.12)] * 2, config=cfg, seed=seed)
    assert r.best_cost < 1e-4
    assert np.max(np.abs(r.best_position)) < 1e-3


def test_rosenbrock_2d():
    cfg = pso.PSOConfig(n_particles=20, n_iterations=150)
    r = pso.minimize(pso.SerialEvaluator(rosenbrock), [(-2.0, 2.0)] * 2, config=cfg, seed=0)
    assert r.best_cost < 1e-3
    np.testing.assert_allclose(r.best_position, [1.0, 1.0], atol=0.05)


def test_positions_stay_within_bounds():
    bounds = [(0.5, 1.0), (-3.0, -2.0)]  # minimum of the sphere lies outside: on the corner

    def batch(x):
        assert np.all(x >= [0.5, -3.0]) and np.all(x <= [1.0, -2.0])
        return np.sum(x * x, axis=1)

    r = pso.minimize(batch, bounds, config=pso.PSOConfig(n_iterations=40), seed=3)
    np.testing.assert_allclose(r.best_position, [0.5, -2.0], atol=1e-6)


def test_same_seed_same_result_and_generator_seed():
    cfg = pso.PSOConfig(n_iterations=10)
    a = pso.minimize(pso.SerialEvaluator(rastrigin), [(-5, 5)] * 2, config=cfg, seed=42)
    b = pso.minimize(
        pso.SerialEvaluator(rastrigin),
        [(-5, 5)] * 2,
        config=cfg,
        seed=np.random.default_rng(42),
    )
    _equal_results(a, b)


def test_resume_is_bitwise_equal(tmp_path):
    bounds = [(-5.12, 5.12)] * 3
    ev = pso.SerialEvaluator(rastrigin)
    full = pso.minimize(
        ev, bounds, config=pso.PSOConfig(n_iterations=10), seed=7, checkpoint=tmp_path / "full.json"
    )
    ck = tmp_path / "part.json"
    first = pso.minimize(ev, bounds, config=pso.PSOConfig(n_iterations=5), seed=7, checkpoint=ck)
    assert first.n_iterations == 5
    np.testing.assert_array_equal(first.history, full.history[:5])
    _equal_results(pso.load_checkpoint(ck), first)
    seen = []
    rest = pso.resume(ck, ev, n_iterations=10, progress=lambda it, b: seen.append(it))
    assert seen == [6, 7, 8, 9, 10]
    _equal_results(rest, full)
    _equal_results(pso.load_checkpoint(ck), full)
    # the checkpoint is plain JSON with the RNG state
    data = json.loads(ck.read_text())
    assert data["iteration"] == 10 and "rng_state" in data
    # a reached target evaluates nothing
    again = pso.resume(ck, lambda x: pytest.fail("evaluated"), n_iterations=10)
    _equal_results(again, full)


def test_nan_and_diverged_costs_get_a_finite_penalty():
    calls = {"n": 0}

    def cost(x):
        calls["n"] += 1
        if x[0] > 2.0:
            return math.nan
        if x[0] < -2.0:
            raise DivergenceError(1.23, "test divergence")
        if x[1] > 2.0:
            return math.inf
        return float(np.sum(x * x))

    seen = []

    def batch(positions):
        costs = pso.SerialEvaluator(cost)(positions)
        seen.append(costs)
        return costs

    cfg = pso.PSOConfig(n_iterations=30, penalty=1e9)
    r = pso.minimize(batch, [(-5.0, 5.0)] * 2, config=cfg, seed=0)
    assert np.all(np.isfinite(r.personal_best_costs))
    assert np.all(r.personal_best_costs <= 1e9)
    assert any(np.any(~np.isfinite(c)) for c in seen)  # the penalty path was exercised
    assert np.isfinite(r.best_cost) and r.best_cost < 1e-2
    assert calls["n"] == 30 * 12


def test_all_nan_keeps_penalty_as_best():
    cfg = pso.PSOConfig(n_iterations=3, penalty=123.0)
    r = pso.minimize(lambda x: np.full(len(x), np.nan), [(-1, 1)], config=cfg, seed=0)
    assert r.best_cost == 123.0 and np.all(r.history == 123.0)


def test_process_pool_equals_serial():
    cfg = pso.PSOConfig(n_iterations=15)
    bounds = [(-5.12, 5.12)] * 2
    serial = pso.minimize(pso.SerialEvaluator(rastrigin), bounds, config=cfg, seed=5)
    with pso.ProcessPoolEvaluator(rastrigin, max_workers=2) as ev:
        parallel = pso.minimize(ev, bounds, config=cfg, seed=5)
    _equal_results(serial, parallel)


@pytest.mark.parametrize(
    "call",
    [
        lambda: pso.PSOConfig(n_particles=0),
        lambda: pso.PSOConfig(inertia=-1.0),
        lambda: pso.PSOConfig(penalty=math.inf),
        lambda: pso.minimize(sphere, [(1.0, 0.0)]),  # lower >= upper
        lambda: pso.minimize(sphere, [1.0, 2.0]),  # not (dim, 2)
        lambda: pso.minimize(lambda x: np.zeros(3), [(0, 1)], seed=0),  # wrong cost count
    ],
)
def test_bad_input_raises(call):
    with pytest.raises(ParameterError):
        call()


def test_bad_checkpoint_raises(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ParameterError):
        pso.resume(p, pso.SerialEvaluator(sphere))
    with pytest.raises(ParameterError):
        pso.resume(tmp_path / "missing.json", pso.SerialEvaluator(sphere))
