"""The log's time base and rate: log time of a simulation time, and which rows are logged.

Log time (and every message timestamp) is simulation time in nanoseconds from
:data:`EPOCH_NS` = 0: ``log_time = EPOCH_NS + round(t * 1e9)``. The per-row topics carry
every ``log_every``-th recorded row (:func:`resolve_log_every`: the caller's value, else the
scenario's ``output.log_every``, else about :data:`DEFAULT_LOG_RATE_HZ` of simulated time);
``/record`` carries every row in blocks of :data:`RECORD_BLOCK_S` of simulated time.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from veloce_mj.errors import ParameterError

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult

#: Log time of simulation time t = 0, ns (log_time = EPOCH_NS + round(t * 1e9)).
EPOCH_NS = 0
#: Default rate of the per-row topics, Hz of simulated time.
DEFAULT_LOG_RATE_HZ = 50.0
#: Simulated time covered by one ``/record`` message, s.
RECORD_BLOCK_S = 0.1


def log_times_ns(t: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Log times of simulation times.

    Parameters
    ----------
    t : array_like, shape (n,) or scalar
        Simulation times, s.

    Returns
    -------
    ndarray of int64, same shape as ``t``
        Log times, ns from :data:`EPOCH_NS`.
    """
    return EPOCH_NS + np.rint(np.asarray(t, dtype=float) * 1e9).astype(np.int64)


def auto_log_every(record_period: float, rate_hz: float = DEFAULT_LOG_RATE_HZ) -> int:
    """Decimation giving about ``rate_hz`` logged rows per simulated second.

    Parameters
    ----------
    record_period : float
        Simulated time between two recorded rows, s (<= 0: unknown, every row is logged).
    rate_hz : float
        Wanted rate of logged rows, Hz of simulated time.
    """
    if not record_period > 0:
        return 1
    return max(1, int(round(1.0 / (rate_hz * record_period))))


def record_period(result: SimulationResult) -> float:
    """Simulated time between two recorded rows of ``result``, s.

    The control period times the scenario's ``simulation.record_every`` (1 if absent), or
    the first time step of ``result.t`` for a result without a control period.
    """
    try:
        every = int(result.scenario["simulation"]["record_every"])
    except (KeyError, TypeError):
        every = 1
    if result.control_period > 0:
        return result.control_period * every
    t = np.asarray(result.t)
    return float(t[1] - t[0]) if len(t) > 1 else 0.0


def resolve_log_every(result: SimulationResult, log_every: int | None) -> int:
    """The decimation of the per-row topics.

    Parameters
    ----------
    result : SimulationResult
        The run (its scenario's ``output.log_every`` and record period are used).
    log_every : int or None
        The caller's decimation: used if > 0; None or 0: the scenario's
        ``output.log_every`` if > 0, else :func:`auto_log_every`.

    Raises
    ------
    ParameterError
        ``log_every`` is negative or not an integer.
    """
    return log_every_of(result.scenario, record_period(result), log_every)


def log_every_of(scenario: Scenario, record_period_s: float, log_every: int | None) -> int:
    """The decimation of the per-row topics of a run of ``scenario`` (see
    :func:`resolve_log_every`), before the run: ``record_period_s`` is its record period, s.

    Raises
    ------
    ParameterError
        ``log_every`` is negative or not an integer.
    """
    if log_every is None:
        try:
            log_every = int(scenario["output"]["log_every"]) or None
        except (KeyError, TypeError):
            log_every = None
    if log_every is None or log_every == 0:
        return auto_log_every(record_period_s)
    if int(log_every) != log_every or log_every < 0:
        raise ParameterError(f"log_every must be a positive integer, got {log_every!r}")
    return int(log_every)


def record_block_rows(record_period_s: float) -> int:
    """Rows per ``/record`` block: :data:`RECORD_BLOCK_S` of simulated time (100 rows when
    the record period, s, is unknown)."""
    if record_period_s > 0:
        return max(1, int(round(RECORD_BLOCK_S / record_period_s)))
    return 100
