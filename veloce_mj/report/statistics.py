"""Statistics over seeds: a cell's spread, a ratio's interval and the verdict with a margin.

* :func:`describe`: mean, sample standard deviation (``ddof = 1``; 0 for one value), min and
  max of one index over the seeds that completed.
* :func:`mean_interval`: the mean of one index over the seeds with its 95 % studentized
  interval (``mean +- t s / sqrt(n)``).
* :func:`ratio_interval`: the ratio of the means of two paired samples (the same seeds, so
  the same parameter-error draws, on both sides), ``R = mean(a) / mean(b)``, with a 95 %
  studentized interval on its logarithm (:data:`METHOD`): with ``d_i = a_i / mean(a) -
  b_i / mean(b)`` (the delta-method linearization of ``log R`` at seed i; pairs kept), the
  standard error ``se = std(d, ddof=1) / sqrt(n)`` and Student's quantile ``t`` of ``n - 1``
  degrees of freedom, the interval is ``[R exp(-t se), R exp(t se)]``. Deterministic (no
  resampling), and its coverage is tested on synthetic paired samples
  (``tests/test_verdicts.py``: log-normal errors with a seed effect shared by both sides).
* :func:`verdict`: the verdict on a claim about ``R``, with a margin ``m`` (default
  :data:`MARGIN`) that says how far from 1 a ratio must be to count as a difference.

The verdict rules (``[lo, hi]`` the interval, ``m`` the margin, N the number of paired
seeds). For the claim "``R < 1``" (every claim of the report, "A beats B"):

* :data:`HOLDS` ("thesis claim holds"): ``hi < 1 - m``, the whole interval is below the
  lower margin edge;
* :data:`DOES_NOT_HOLD` ("does not hold"): ``lo > 1 + m``, the whole interval is above the
  upper margin edge;
* :data:`NO_DIFFERENCE` ("no difference"): ``1 - m <= lo`` and ``hi <= 1 + m``, the whole
  interval is inside the margin band;
* :func:`undecided` ("undecided at N seeds") otherwise: the interval straddles a margin
  edge (``lo < 1 - m <= hi`` or ``lo <= 1 + m < hi``), so more seeds could still move it to
  either side of that edge. A seed-dependent plant with fewer than two pairs (a single draw)
  and a ratio that could not be formed (no pair, or ``mean(b) = 0``) are undecided too.

For the claim "``R > 1``" the first two are swapped (holds when ``lo > 1 + m``, does not
hold when ``hi < 1 - m``); the other two are the same. On a plant that draws nothing from
the seed the interval is the point itself, so a ratio within the margin of 1 is "no
difference" rather than a verdict by its last digits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

#: Confidence level of the ratio intervals.
CONFIDENCE = 0.95
#: Default margin of the verdicts: ratios within ``1 +- MARGIN`` count as no difference.
MARGIN = 0.02
#: How the ratio intervals are computed (quoted in the report).
METHOD = "studentized t interval on the log of the ratio of means (delta method, pairs kept)"
HOLDS = "thesis claim holds"
DOES_NOT_HOLD = "does not hold"
NO_DIFFERENCE = "no difference"
#: The claimed direction of a ratio: below 1 ("A beats B") or above 1.
Direction = Literal["<", ">"]


def undecided(n: int) -> str:
    """The verdict of an interval that straddles a margin edge: ``undecided at N seed(s)``."""
    return f"undecided at {n} seed{'s' if n != 1 else ''}"


def is_undecided(text: str) -> bool:
    """Whether a verdict is :func:`undecided` (at any number of seeds)."""
    return text.startswith("undecided at ")


def verdict_kind(text: str) -> str:
    """A verdict without its seed count (``undecided``, or the verdict itself), to compare
    verdicts reached on different numbers of seeds."""
    return "undecided" if is_undecided(text) else text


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


@dataclass(frozen=True)
class Interval:
    """A mean with its interval (``lo == hi == mean`` for one value)."""

    n: int
    mean: float
    lo: float
    hi: float


def mean_interval(values: Sequence[float], confidence: float = CONFIDENCE) -> Interval | None:
    """The mean of ``values`` with its studentized interval, ``mean +- t s / sqrt(n)``
    (``s`` the sample std, ``t`` Student's quantile of ``n - 1`` degrees of freedom); None
    when empty, the point itself for one value."""
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return None
    mean = float(np.mean(a))
    if a.size == 1:
        return Interval(1, mean, mean, mean)
    from scipy import stats

    half = float(stats.t.ppf(0.5 + confidence / 2, a.size - 1)) * float(np.std(a, ddof=1))
    half /= math.sqrt(a.size)
    return Interval(int(a.size), mean, mean - half, mean + half)


@dataclass(frozen=True)
class Ratio:
    """A ratio of means with its interval (``lo == hi == value`` for one pair)."""

    n: int
    value: float
    lo: float
    hi: float


def log_ratio_intervals(
    a: FloatArray, b: FloatArray, confidence: float = CONFIDENCE
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Ratios of means and their intervals of many paired samples at once (:data:`METHOD`).

    Parameters
    ----------
    a, b : (..., n) arrays
        Paired samples along the last axis (n >= 2), positive means.
    confidence : float
        Confidence level.

    Returns
    -------
    tuple of arrays, shape (...)
        ``mean(a) / mean(b)``, the interval's lower and upper ends.
    """
    n = a.shape[-1]
    from scipy import stats

    ma, mb = np.mean(a, axis=-1), np.mean(b, axis=-1)
    d = a / ma[..., None] - b / mb[..., None]
    se = np.std(d, axis=-1, ddof=1) / math.sqrt(n)
    t = float(stats.t.ppf(0.5 + confidence / 2, n - 1))
    value = ma / mb
    return value, value * np.exp(-t * se), value * np.exp(t * se)


def ratio_interval(
    a: Sequence[float], b: Sequence[float], *, confidence: float = CONFIDENCE
) -> Ratio | None:
    """``mean(a) / mean(b)`` of paired samples with its interval (:data:`METHOD`).

    Parameters
    ----------
    a, b : sequences of float, same length n
        One value per seed on each side (seed i of ``a`` pairs with seed i of ``b``).
    confidence : float
        Confidence level of the interval.

    Returns
    -------
    Ratio or None
        None when there is no pair or ``mean(b)`` is 0; for one pair, identical seeds or a
        zero ``mean(a)`` the interval is the point itself.

    Raises
    ------
    ValueError
        Samples of different lengths.
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape:
        raise ValueError(f"paired samples of different lengths: {x.size} and {y.size}")
    if x.size == 0 or np.mean(y) == 0:
        return None
    value = float(np.mean(x) / np.mean(y))
    if x.size == 1 or value <= 0 or (np.ptp(x) == 0 and np.ptp(y) == 0):
        return Ratio(int(x.size), value, value, value)
    _, lo, hi = log_ratio_intervals(x, y, confidence)
    return Ratio(int(x.size), value, float(lo), float(hi))


def verdict(
    ratio: Ratio | None,
    seed_dependent: bool,
    *,
    margin: float = MARGIN,
    direction: Direction = "<",
    n: int | None = None,
) -> str:
    """The verdict on a claim about a ratio (the rules: the module docstring).

    Parameters
    ----------
    ratio : Ratio or None
        The ratio of means and its interval (None: no ratio could be formed).
    seed_dependent : bool
        The runs depend on the seed: one pair is a single draw and decides nothing.
    margin : float
        Ratios within ``[1 - margin, 1 + margin]`` count as no difference (>= 0).
    direction : {"<", ">"}
        The claim: the ratio is below 1 ("A beats B") or above 1.
    n : int, optional
        Seed count quoted when there is no ratio (default 0).

    Returns
    -------
    str
        :data:`HOLDS`, :data:`DOES_NOT_HOLD`, :data:`NO_DIFFERENCE` or :func:`undecided`.

    Raises
    ------
    ValueError
        A negative or non-finite margin.
    """
    if not (math.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin must be a finite number >= 0, got {margin}")
    if ratio is None or not (math.isfinite(ratio.lo) and math.isfinite(ratio.hi)):
        return undecided(ratio.n if ratio is not None else (n or 0))
    if seed_dependent and ratio.n < 2:
        return undecided(ratio.n)
    below, above = ratio.hi < 1.0 - margin, ratio.lo > 1.0 + margin
    if below or above:
        return HOLDS if below == (direction == "<") else DOES_NOT_HOLD
    if 1.0 - margin <= ratio.lo and ratio.hi <= 1.0 + margin:
        return NO_DIFFERENCE
    return undecided(ratio.n)
