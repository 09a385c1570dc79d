"""What identification reads from a run's MCAP log: times, joint positions, applied torques.

Through :func:`veloce_mj.outputs.mcap.result_from_log` (``/record``: every recorded row, exact;
else the decimated per-row topics). Used channels: ``t`` (s), ``q_meas`` (the encoder
positions the controller saw, rad; what a real drive logs) or ``q`` (the simulated state,
``positions="true"``), ``torque`` (the applied torque after delay, saturation and the
torque loop, N m), ``payload`` (kg; identification needs it constant) and the logged
scenario (for the plant's true values when the log came from a simulation).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.dynamics.base import FloatArray
from veloce_mj.errors import LogError, ParameterError

#: ``positions`` choices: the measured (encoder) positions or the simulated true state.
POSITION_SOURCES = {"measured": "q_meas", "true": "q"}


@dataclass(frozen=True)
class LoggedRun:
    """The signals of one log.

    Attributes
    ----------
    path : Path
        The log file.
    t : FloatArray
        (n,) s.
    q : FloatArray
        (n, 4) rad.
    torque : FloatArray
        (n, 4) N m.
    payload : float
        The (constant) payload, kg.
    scenario : Any
        The logged scenario's data (a mapping), or None.
    status : str
        The run's status.
    """

    path: Path
    t: FloatArray
    q: FloatArray
    torque: FloatArray
    payload: float
    scenario: Any
    status: str

    @property
    def duration(self) -> float:
        """Logged time span, s."""
        return float(self.t[-1] - self.t[0]) if len(self.t) else 0.0


def _channel(result: Any, name: str, path: Path) -> FloatArray:
    """A (n, 4) channel of the rebuilt result, checked present and finite."""
    arr = np.asarray(getattr(result, name, None), dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 4 or not len(arr):
        raise LogError(
            f"{path}: the log has no '{name}' channel for the 4 joints (needed: t, {name}, torque)"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{path}: channel '{name}' holds non-finite values")
    return arr


def read_run(path: str | Path, positions: str = "measured") -> LoggedRun:
    """The signals identification needs from a run's log.

    Raises
    ------
    LogError
        The file is missing, unreadable, not a run log, or lacks a channel.
    ParameterError
        Non-finite values, or a payload that changes during the run.
    """
    from veloce_mj.outputs.mcap import result_from_log

    if positions not in POSITION_SOURCES:
        raise ParameterError(
            f"positions must be one of {', '.join(POSITION_SOURCES)}, got {positions!r}"
        )
    file = Path(path)
    result = result_from_log(file)
    q = _channel(result, POSITION_SOURCES[positions], file)
    torque = _channel(result, "torque", file)
    t = np.asarray(result.t, dtype=float)
    if len(t) != len(q) or len(t) != len(torque):
        raise LogError(f"{file}: channels t, q, torque differ in length")
    payload = np.asarray(getattr(result, "payload", np.zeros(len(t))), dtype=float)
    if len(payload) and np.ptp(payload) > 0:
        k = int(np.flatnonzero(payload != payload[0])[0])
        raise ParameterError(
            f"{file}: the payload changes at t = {t[k]:.3f} s ({payload[0]:g} -> "
            f"{payload[k]:g} kg): identify needs a run with a constant payload"
        )
    scenario = getattr(result.scenario, "data", None)
    return LoggedRun(
        path=file,
        t=t,
        q=q,
        torque=torque,
        payload=float(payload[0]) if len(payload) else 0.0,
        scenario=scenario,
        status=str(result.status),
    )
