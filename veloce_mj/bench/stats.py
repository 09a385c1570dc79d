"""Figures shared by the benchmark tables (:mod:`veloce_mj.bench.runner`,
:mod:`veloce_mj.bench.process`): medians with their range, measurement faults, run lengths,
the engine's chunk, table cells."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

#: Run length of every benched scenario with ``quick``, s.
QUICK_DURATION = 1.0
#: A ratio (closed loop or run / bare physics of the same steps) below this is a
#: measurement fault: the closed loop contains that physics.
FAULT_RATIO = 0.95


def run_length(quick: bool, duration: float | None) -> float | None:
    """The shortened run length of the benched scenarios.

    Parameters
    ----------
    quick : bool
        The suite's shortened variant.
    duration : float or None
        A run length asked for, s (wins over ``quick``).

    Returns
    -------
    float or None
        ``duration`` if given, else :data:`QUICK_DURATION` with ``quick``, else None (each
        scenario's own length), s.
    """
    if duration is not None:
        return duration
    return QUICK_DURATION if quick else None


def median_spread(values: npt.ArrayLike) -> tuple[float, float, float]:
    """Median, minimum and maximum of ``values``.

    Parameters
    ----------
    values : array_like
        The figures (at least one).

    Returns
    -------
    tuple of float
        (median, min, max).
    """
    v = np.asarray(values, dtype=float)
    return float(np.median(v)), float(v.min()), float(v.max())


def is_fault(ratio: float) -> bool:
    """Whether a ratio against bare physics of the same steps is a measurement fault.

    Parameters
    ----------
    ratio : float
        Measured side over bare physics of the same steps.

    Returns
    -------
    bool
        Below :data:`FAULT_RATIO`: impossible, since the measured side contains that physics.
    """
    return bool(ratio < FAULT_RATIO)


def count_faults(ratios: Iterable[float]) -> int:
    """How many of ``ratios`` are measurement faults.

    Parameters
    ----------
    ratios : iterable of float
        Ratios against bare physics of the same steps.

    Returns
    -------
    int
        The number for which :func:`is_fault` holds.
    """
    return sum(is_fault(r) for r in ratios)


def engine_chunk(control_period: float, timestep: float) -> int:
    """The engine's chunk: the physics steps of one compiled call (one divergence check).

    Parameters
    ----------
    control_period : float
        The scenario's control period, s.
    timestep : float
        Its physics step, s.

    Returns
    -------
    int
        Physics steps per chunk.
    """
    from veloce_mj.engine.simulation import WARNING_CHECK_PERIOD

    ticks = max(1, int(round(WARNING_CHECK_PERIOD / control_period)))
    return ticks * int(round(control_period / timestep))


def spread_cell(median: float, lo: float, hi: float, digits: int) -> str:
    """A figure and its range as a table cell.

    Parameters
    ----------
    median, lo, hi : float
        The median and the range.
    digits : int
        Decimals of each.

    Returns
    -------
    str
        ``median [lo-hi]``.
    """
    return f"{median:.{digits}f} [{lo:.{digits}f}-{hi:.{digits}f}]"


def ratio_cell(median: float, lo: float, hi: float, digits: int, fault: bool) -> str:
    """A ratio and its range as a table cell, flagged when it is a measurement fault.

    Parameters
    ----------
    median, lo, hi : float
        The median ratio and its range.
    digits : int
        Decimals of each.
    fault : bool
        The median is a measurement fault (:func:`is_fault`).

    Returns
    -------
    str
        ``median [lo-hi]``, or ``fault (median [lo-hi])``: the figure kept for diagnosis,
        not given as a result.
    """
    text = spread_cell(median, lo, hi, digits)
    return f"fault ({text})" if fault else text
