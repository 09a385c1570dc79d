"""Independent oracles of the modal ZOH filter (:mod:`veloce_mj.fractional.modal`), in numpy.

The package has one kernel, :func:`~veloce_mj.fractional.modal.step_loops`, written as loops.
The tests compare it with the same recursion written two other ways:

* :func:`step_numpy`: one step with whole-array numpy operations (BLAS for the output sum);
* :func:`run_numpy`: a whole sequence with :func:`scipy.signal.lfilter`, one call per mode.

They round differently from the loops (a different summation order), so the comparisons
are to rounding, not bit for bit.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.signal import lfilter

ComplexArray = NDArray[np.complex128]
FloatArray = NDArray[np.float64]


def step_numpy(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u: FloatArray,
    y: FloatArray,
) -> None:
    """One step ``y = Re(x c) + d u``, ``x <- x ad + u bd`` (arguments as ``step_loops``)."""
    np.add((x @ c).real, d * u, out=y)
    x[...] = x * ad + u[:, None] * bd


def run_numpy(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u_seq: FloatArray,
    y_seq: FloatArray,
) -> None:
    """Filter a sequence (n_steps, n_ch) with :func:`scipy.signal.lfilter`, one call per mode.

    Each mode is the first-order recursion ``x[n+1] = ad x[n] + bd u[n]``, i.e. the filter
    ``bd z^-1 / (1 - ad z^-1)`` with its initial condition from the current state ``x``,
    which advances to the end of the sequence.
    """
    n_steps = u_seq.shape[0]
    if n_steps == 0:
        return
    acc = np.zeros(u_seq.shape, dtype=complex)
    for i in range(ad.size):
        zi = (ad[i] * x[:, i])[None, :]
        xs_next, _ = lfilter([bd[i]], [1.0, -ad[i]], u_seq.astype(complex), axis=0, zi=zi)
        xs = np.empty_like(xs_next)
        xs[0] = x[:, i]
        xs[1:] = xs_next[:-1]
        acc += c[i] * xs
        x[:, i] = xs_next[-1]
    np.add(acc.real, d * u_seq, out=y_seq)
