"""Statistics over seeds: a cell's spread, a ratio's bootstrap interval and the verdict.

* :func:`describe`: mean, sample standard deviation (``ddof = 1``; 0 for one value), min and
  max of one index over the seeds that completed.
* :func:`ratio_interval`: the ratio of the means of two paired samples (the same seeds, so
  the same parameter-error draws, on both sides) with its 95 % percentile bootstrap interval
  (:func:`scipy.stats.bootstrap`, ``paired=True``, resampling seeds, a seeded generator so
  that a report is reproducible).
* :func:`verdict`: "thesis claim holds" when the whole interval is on the claim's side of 1,
  "does not hold" when it is wholly on the other side, else "undecided at N seeds"; a single
  draw of a seed-dependent plant decides nothing.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Confidence level of the ratio intervals.
CONFIDENCE = 0.95
#: Bootstrap resamples per interval.
N_RESAMPLES = 9999
#: Seed of the bootstrap's generator (a report is reproducible).
BOOTSTRAP_SEED = 20260101
HOLDS = "thesis claim holds"
DOES_NOT_HOLD = "does not hold"


def undecided(n: int) -> str:
    """The verdict of an interval that contains 1: ``undecided at N seed(s)``."""
    return f"undecided at {n} seed{'s' if n != 1 else ''}"


@dataclass(frozen=True)
class Stats:
    """One index over the seeds: count, mean, sample std (ddof = 1), min, max."""

    n: int
    mean: float
    std: float
    min: float
    max: float


def describe(values: Sequence[float]) -> Stats | None:
    """The spread of ``values`` (None when empty); std with ``ddof = 1``, 0 for one value."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return None
    std = float(np.std(a, ddof=1)) if a.size > 1 else 0.0
    return Stats(int(a.size), float(np.mean(a)), std, float(np.min(a)), float(np.max(a)))


def _ratio_of_means(a: FloatArray, b: FloatArray, axis: int = -1) -> FloatArray:
    return np.asarray(np.mean(a, axis=axis) / np.mean(b, axis=axis), dtype=float)


@dataclass(frozen=True)
class Ratio:
    """A ratio of means with its bootstrap interval (``lo == hi == value`` for one pair)."""

    n: int
    value: float
    lo: float
    hi: float


def ratio_interval(
    a: Sequence[float],
    b: Sequence[float],
    *,
    confidence: float = CONFIDENCE,
    n_resamples: int = N_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> Ratio | None:
    """``mean(a) / mean(b)`` of paired samples with its percentile bootstrap interval.

    Parameters
    ----------
    a, b : sequences of float, same length n
        One value per seed on each side (seed i of ``a`` pairs with seed i of ``b``).
    confidence : float
        Confidence level of the interval.
    n_resamples : int
        Bootstrap resamples (of the n seeds, with replacement, pairs kept together).
    seed : int
        Seed of the resampling generator.

    Returns
    -------
    Ratio or None
        None when there is no pair or ``mean(b)`` is 0; for one pair the interval is the
        point itself.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples of different lengths: {x.size} and {y.size}")
    if x.size == 0 or np.mean(y) == 0:
        return None
    value = float(np.mean(x) / np.mean(y))
    if x.size == 1 or (np.ptp(x) == 0 and np.ptp(y) == 0):
        return Ratio(int(x.size), value, value, value)
    from scipy import stats

    with warnings.catch_warnings():  # a resample of identical seeds: a degenerate draw
        warnings.simplefilter("ignore", RuntimeWarning)
        res = stats.bootstrap(
            (x, y),
            _ratio_of_means,
            paired=True,
            vectorized=True,
            confidence_level=confidence,
            n_resamples=n_resamples,
            method="percentile",
            rng=np.random.default_rng(seed),
        )
    ci = res.confidence_interval
    return Ratio(int(x.size), value, float(ci.low), float(ci.high))


def verdict(ratio: Ratio | None, seed_dependent: bool) -> str:
    """The verdict on a claim "A beats B", i.e. ``A / B < 1``.

    Parameters
    ----------
    ratio : Ratio or None
        The ratio of means and its interval (None: no completed pair).
    seed_dependent : bool
        The runs depend on the seed: one pair is a single draw and decides nothing.

    Returns
    -------
    str
        :data:`HOLDS` (interval below 1), :data:`DOES_NOT_HOLD` (above 1),
        :func:`undecided` (contains 1, or a single draw of a seeded plant), or
        ``"no result"``.
    """
    if ratio is None or not (math.isfinite(ratio.lo) and math.isfinite(ratio.hi)):
        return "no result"
    if seed_dependent and ratio.n < 2:
        return undecided(ratio.n)
    if ratio.hi < 1.0:
        return HOLDS
    if ratio.lo > 1.0:
        return DOES_NOT_HOLD
    return undecided(ratio.n)
