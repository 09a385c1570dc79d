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
    """The shortened run length, s: ``duration`` if given, else :data:`QUICK_DURATION`
    with ``quick``, else None (the scenario's own)."""
    if duration is not None:
        return duration
    return QUICK_DURATION if quick else None


def median_spread(values: npt.ArrayLike) -> tuple[float, float, float]:
    """Median, minimum and maximum of ``values``."""
    v = np.asarray(values, dtype=float)
    return float(np.median(v)), float(v.min()), float(v.max())


def is_fault(ratio: float) -> bool:
    """Whether a ratio against bare physics of the same steps is a measurement fault
    (below :data:`FAULT_RATIO`: the measured side contains that physics)."""
    return bool(ratio < FAULT_RATIO)


def count_faults(ratios: Iterable[float]) -> int:
    """How many of ``ratios`` are measurement faults (:func:`is_fault`)."""
    return sum(is_fault(r) for r in ratios)


def engine_chunk(control_period: float, timestep: float) -> int:
    """The engine's chunk: one compiled call per divergence check, in physics steps."""
    from veloce_mj.engine.simulation import WARNING_CHECK_PERIOD

    ticks = max(1, int(round(WARNING_CHECK_PERIOD / control_period)))
    return ticks * int(round(control_period / timestep))


def spread_cell(median: float, lo: float, hi: float, digits: int) -> str:
    """``median [lo-hi]`` with ``digits`` decimals (a ratio and its range)."""
    return f"{median:.{digits}f} [{lo:.{digits}f}-{hi:.{digits}f}]"


def ratio_cell(median: float, lo: float, hi: float, digits: int, fault: bool) -> str:
    """A ratio cell: ``median [lo-hi]``, or ``fault (median [lo-hi])`` when the median is a
    measurement fault (the figure kept for diagnosis, not given as a result)."""
    text = spread_cell(median, lo, hi, digits)
    return f"fault ({text})" if fault else text
