"""Verdicts with a margin (issue 26 item 4): the interval's coverage and the verdict rules.

The coverage model (synthetic paired samples like the hardware plant's RMSE_c over seeds):
seed i draws a plant (the parameter error) that moves both controllers' errors together,
and each controller adds its own scatter, both log-normal:

    log a_i = log r + s z_i + e u_i,    log b_i = s z_i + e v_i,    z, u, v ~ N(0, 1)

so that ``E[a] / E[b] = r`` exactly (the two sides have the same variance of the log) and
the seed-to-seed correlation of log a and log b is ``s^2 / (s^2 + e^2)``. The settings span
the spread of the hardware plant's cells (a few % to ~15 % between seeds, pairs strongly
correlated). Each setting draws :data:`REPS` samples at once (vectorized), so the test's own
Monte-Carlo error of a coverage of 0.95, ``sqrt(0.95 * 0.05 / REPS)``, is well below the
2-point tolerance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from veloce_mj.report import statistics

#: Synthetic samples per setting (Monte-Carlo std of a 0.95 coverage: 0.0015).
REPS = 20000
#: (s, e): seed effect and own scatter, std of the log.
SETTINGS = ((0.02, 0.005), (0.1, 0.03), (0.15, 0.05), (0.05, 0.05))
TOLERANCE = 0.02


def synthetic(
    rng: np.random.Generator, reps: int, n: int, r: float, s: float, e: float
) -> tuple[np.ndarray, np.ndarray]:
    """``reps`` paired samples of ``n`` seeds of the model above."""
    z = rng.standard_normal((reps, n))
    a = np.exp(math.log(r) + s * z + e * rng.standard_normal((reps, n)))
    b = np.exp(s * z + e * rng.standard_normal((reps, n)))
    return a, b


def coverage(n: int, s: float, e: float, r: float = 0.9, seed: int = 0) -> float:
    rng = np.random.default_rng([seed, n])
    a, b = synthetic(rng, REPS, n, r, s, e)
    _, lo, hi = statistics.log_ratio_intervals(a, b)
    return float(np.mean((lo <= r) & (r <= hi)))


def test_monte_carlo_error_is_small() -> None:
    assert math.sqrt(0.95 * 0.05 / REPS) < TOLERANCE / 10


@pytest.mark.parametrize("n", [10, 5])
@pytest.mark.parametrize("s, e", SETTINGS)
def test_interval_coverage(n: int, s: float, e: float) -> None:
    """The 95 % interval covers the true ratio 95 +- 2 % of the time at 10 (and 5) seeds."""
    cov = coverage(n, s, e)
    assert abs(cov - statistics.CONFIDENCE) <= TOLERANCE, (n, s, e, cov)


def test_vectorized_is_the_single_interval() -> None:
    rng = np.random.default_rng(7)
    a, b = synthetic(rng, 5, 10, 0.8, 0.1, 0.03)
    value, lo, hi = statistics.log_ratio_intervals(a, b)
    for i in range(5):
        r = statistics.ratio_interval(list(a[i]), list(b[i]))
        assert r is not None
        assert (r.value, r.lo, r.hi) == pytest.approx((value[i], lo[i], hi[i]), rel=1e-12)


def test_interval_written_out() -> None:
    """The delta-method t interval of log(mean a / mean b), computed by hand."""
    from scipy import stats

    a = np.array([1.0, 1.2, 0.9, 1.1, 1.05])
    b = np.array([1.1, 1.25, 1.0, 1.3, 1.1])
    r = statistics.ratio_interval(list(a), list(b))
    assert r is not None
    ma, mb = a.mean(), b.mean()
    d = a / ma - b / mb
    half = stats.t.ppf(0.975, 4) * math.sqrt(np.sum((d - d.mean()) ** 2) / 4 / 5)
    assert r.value == pytest.approx(ma / mb, rel=1e-12)
    assert math.log(r.lo) == pytest.approx(math.log(ma / mb) - half, rel=1e-12)
    assert math.log(r.hi) == pytest.approx(math.log(ma / mb) + half, rel=1e-12)


@pytest.mark.parametrize(
    "lo, hi, n, seeded, expected",
    [
        (0.80, 0.95, 10, True, "thesis claim holds"),
        (1.03, 1.30, 10, True, "does not hold"),
        (0.985, 1.015, 10, True, "no difference"),
        (0.98, 1.02, 10, True, "no difference"),  # the edges belong to the band
        (0.90, 1.10, 10, True, "undecided at 10 seeds"),  # straddles both edges
        (0.95, 0.99, 10, True, "undecided at 10 seeds"),  # straddles 1 - m
        (1.01, 1.05, 5, True, "undecided at 5 seeds"),  # straddles 1 + m
        (0.97, 0.97, 1, True, "undecided at 1 seed"),  # one draw of a seeded plant
        (0.70, 0.70, 1, False, "thesis claim holds"),  # a plant that draws nothing
        (1.20, 1.20, 1, False, "does not hold"),
        (1.001, 1.001, 10, True, "no difference"),  # the examples
        (0.997, 0.998, 10, True, "no difference"),
        (1.00, 1.00, 1, False, "no difference"),
    ],
)
def test_verdict(lo: float, hi: float, n: int, seeded: bool, expected: str) -> None:
    r = statistics.Ratio(n, 0.5 * (lo + hi), lo, hi)
    assert statistics.verdict(r, seeded) == expected


def test_verdict_margin_and_direction() -> None:
    r = statistics.Ratio(10, 0.96, 0.95, 0.97)
    assert statistics.verdict(r, True) == statistics.HOLDS
    assert statistics.verdict(r, True, margin=0.04) == "undecided at 10 seeds"
    assert statistics.verdict(r, True, margin=0.05) == statistics.NO_DIFFERENCE
    assert statistics.verdict(r, True, margin=0.0) == statistics.HOLDS
    assert statistics.verdict(r, True, direction=">") == statistics.DOES_NOT_HOLD
    up = statistics.Ratio(10, 1.1, 1.05, 1.15)
    assert statistics.verdict(up, True, direction=">") == statistics.HOLDS
    with pytest.raises(ValueError):
        statistics.verdict(r, True, margin=-0.1)


def test_verdict_without_result() -> None:
    assert statistics.verdict(None, True) == "undecided at 0 seeds"
    assert statistics.verdict(None, False, n=3) == "undecided at 3 seeds"


def test_every_verdict_is_one_of_four() -> None:
    """Random intervals: the verdict is always one of the four, and follows the rules."""
    rng = np.random.default_rng(1)
    m = statistics.MARGIN
    for _ in range(2000):
        lo, hi = np.sort(rng.uniform(0.9, 1.1, 2))
        got = statistics.verdict(statistics.Ratio(10, lo, lo, hi), True)
        if hi < 1 - m:
            assert got == statistics.HOLDS
        elif lo > 1 + m:
            assert got == statistics.DOES_NOT_HOLD
        elif lo >= 1 - m and hi <= 1 + m:
            assert got == statistics.NO_DIFFERENCE
        else:
            assert got == "undecided at 10 seeds"
            assert lo < 1 - m <= hi or lo <= 1 + m < hi
