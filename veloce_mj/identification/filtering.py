"""From logged joint states to positions, velocities and accelerations: the stated filter.

Zero-phase low-pass, then differentiation, then decimation (Gautier's "parallel filtering"):

* positions q (n, 4) rad (the measured ones, ``q_meas``, by default) and the applied torques
  (n, 4) N m are filtered by the same 4th-order Butterworth low-pass of cut-off f_c
  (:data:`DEFAULT_CUTOFF_HZ`), run forwards and backwards (``scipy.signal.sosfiltfilt``:
  zero phase, magnitude |H(f)|^2, -6 dB at f_c, 8th-order roll-off): the torque sees the same
  filter as the states, so the filter's small amplitude loss in band cancels in the fit;
* the torque of control tick k acts over [t_k, t_k+1) (zero-order hold): before filtering
  it is centred on its tick, (tau_k-1 + tau_k) / 2, the torque a central difference of the
  velocity around t_k sees (:attr:`SignalOptions.hold`);
* q_dot and q_ddot are central differences (``numpy.gradient``, second order) of the
  filtered q and q_dot;
* the first and last :attr:`SignalOptions.trim` seconds (filter and difference transients)
  are dropped, and the rest is decimated to about :attr:`SignalOptions.rate_hz` (at least 8
  f_c: the filtered signals carry nothing above f_c, so decimation loses nothing and the fit
  gets faster).

The log must be sampled uniformly (the engine records every ``record_every`` control ticks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from veloce_mj.dynamics.base import FloatArray
from veloce_mj.errors import ParameterError

#: Default cut-off of the zero-phase Butterworth low-pass, Hz: the excitation's quintic moves
#: (T = 0.5 s) carry their acceleration below ~10 Hz; quantization noise lies above.
DEFAULT_CUTOFF_HZ = 20.0
#: Butterworth order (each pass; sosfiltfilt doubles it).
FILTER_ORDER = 4


@dataclass(frozen=True)
class SignalOptions:
    """How the logged signals are filtered and differentiated.

    Attributes
    ----------
    cutoff_hz : float
        f_c of the zero-phase Butterworth low-pass, Hz.
    trim : float
        Seconds dropped at each end (filter transients), s.
    rate_hz : float
        Target sample rate after decimation, Hz (at least 8 f_c is kept).
    hold : bool
        Centre each held torque sample on its tick (module docstring).
    """

    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    trim: float = 0.1
    rate_hz: float = 200.0
    hold: bool = True

    def describe(self) -> str:
        """One line stating the filter (for reports)."""
        return (
            f"zero-phase Butterworth low-pass, order {FILTER_ORDER} run forwards and backwards "
            f"(sosfiltfilt), cut-off {self.cutoff_hz:g} Hz, on q and torque"
            f"{' (centred on its tick: zero-order hold)' if self.hold else ''}; q_dot, q_ddot by "
            f"central differences; {self.trim:g} s trimmed at each end; decimated to "
            f">= {max(self.rate_hz, 8 * self.cutoff_hz):g} Hz"
        )


@dataclass(frozen=True)
class ProcessedSignals:
    """Filtered, differentiated and decimated samples (m rows).

    Attributes
    ----------
    t : FloatArray
        (m,) s.
    q, q_dot, q_ddot : FloatArray
        (m, 4) rad, rad/s, rad/s^2.
    torque : FloatArray
        (m, 4) N m.
    fs : float
        Sample rate of the log, Hz.
    stride : int
        Decimation factor.
    """

    t: FloatArray
    q: FloatArray
    q_dot: FloatArray
    q_ddot: FloatArray
    torque: FloatArray
    fs: float
    stride: int


def sample_rate(t: npt.ArrayLike) -> float:
    """The uniform sample rate (Hz) of times t (n,) s.

    Raises
    ------
    ParameterError
        Fewer than 2 samples, or non-uniform sampling.
    """
    tt = np.asarray(t, dtype=float)
    if len(tt) < 2:
        raise ParameterError(f"the log holds {len(tt)} sample(s): too short to identify")
    dt = np.diff(tt)
    step = float(np.median(dt))
    if step <= 0 or np.max(np.abs(dt - step)) > 1e-6 * max(step, 1e-9) + 1e-9:
        raise ParameterError("the log is not sampled uniformly (identify needs every row)")
    return 1.0 / step


def process(
    t: npt.ArrayLike, q: npt.ArrayLike, torque: npt.ArrayLike, options: SignalOptions
) -> ProcessedSignals:
    """Filter, differentiate, trim and decimate logged q (n, 4) rad and torque (n, 4) N m.

    Raises
    ------
    ParameterError
        A sample rate too low for the cut-off, or nothing left after trimming.
    """
    import scipy.signal

    tt = np.asarray(t, dtype=float)
    fs = sample_rate(tt)
    span = float(tt[-1] - tt[0]) if len(tt) > 1 else 0.0
    lowest = 1.0 / span if span > 0 else math.inf  # one cycle over the whole log
    if not lowest <= options.cutoff_hz < 0.4 * fs:
        raise ParameterError(
            f"filter cut-off {options.cutoff_hz:g} Hz must lie in [{lowest:g}, {0.4 * fs:g}) Hz "
            f"for a {span:g} s log sampled at {fs:g} Hz (at least one cycle over the log, "
            f"below 0.4 x its sample rate)"
        )
    sos = scipy.signal.butter(FILTER_ORDER, options.cutoff_hz, fs=fs, output="sos")
    pad = min(3 * int(round(fs / options.cutoff_hz)), len(tt) - 1)
    qf = scipy.signal.sosfiltfilt(sos, np.asarray(q, dtype=float), axis=0, padlen=pad)
    tau = np.asarray(torque, dtype=float)
    if options.hold:  # the torque of tick k acts over [t_k, t_k+1): centre it on t_k
        tau = np.concatenate([tau[:1], 0.5 * (tau[1:] + tau[:-1])])
    tauf = scipy.signal.sosfiltfilt(sos, tau, axis=0, padlen=pad)
    h = 1.0 / fs
    qd = np.gradient(qf, h, axis=0)
    qdd = np.gradient(qd, h, axis=0)
    stride = max(1, int(fs // max(options.rate_hz, 8 * options.cutoff_hz)))
    keep = np.flatnonzero((tt >= tt[0] + options.trim) & (tt <= tt[-1] - options.trim))[::stride]
    if len(keep) < 2:
        raise ParameterError(
            f"the log lasts {tt[-1] - tt[0]:.3g} s: nothing is left after trimming "
            f"{options.trim:g} s at each end"
        )
    return ProcessedSignals(tt[keep], qf[keep], qd[keep], qdd[keep], tauf[keep], fs, stride)
