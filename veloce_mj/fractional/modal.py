"""Streaming kernels of the modal ZOH filter: one loop that is the reference and compiled.

One step for ``n_ch`` channels sharing the same ``m`` modes (see :mod:`.discretize`)::

    y[ch]    = Re( sum_i c[i] x[ch, i] ) + d u[ch]
    x[ch, i] = ad[i] x[ch, i] + bd[i] u[ch]

Arrays (all C-contiguous, preallocated by the caller, nothing is allocated per step by the
numba kernels): ``x`` complex128 (n_ch, m) state, updated in place; ``ad``, ``bd``, ``c``
complex128 (m,); ``d`` float; ``u`` float64 (n_ch,) input; ``y`` float64 (n_ch,) output,
written in place.

* :func:`step_loops` is the reference written as plain loops, a kernel
  (:mod:`veloce_mj.jit`): a controller's law calls it by name, interpreted or compiled
  with the law; :data:`step_kernel` is its compiled dispatcher (callable from Python), e.g.
  on the arrays of a :class:`~veloce_mj.fractional.filter.FractionalFilter`
  (``filter.kernel_args()``).
* :func:`step_numpy` does the same with whole-array numpy operations and preallocated work
  buffers (the default without numba).
* :func:`run_loops` / :func:`run_numpy` filter a whole input sequence (n_steps, n_ch).

:data:`HAVE_NUMBA` says whether kernels are compiled (``VELOCE_NO_NUMBA=1`` disables numba).
All paths give the same results to rounding (tested).

Why written by hand: scipy has no streaming, multi-channel, allocation-free state-space step
(``dlsim`` and ``lfilter`` work on whole sequences; :func:`run_numpy` does use ``lfilter``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from veloce_mj.jit import HAVE_NUMBA, compiled, kernel

if TYPE_CHECKING:  # numba ignores the annotations
    from veloce_mj.fractional.approximation import ComplexArray, FloatArray

__all__ = [
    "HAVE_NUMBA",
    "modal_output",
    "run_kernel",
    "run_loops",
    "run_numpy",
    "step_kernel",
    "step_loops",
    "step_numpy",
]


@kernel
def modal_output(x: ComplexArray, c: ComplexArray, ch: int) -> float:
    """``Re(sum_i c[i] x[ch, i])``: the output of channel ``ch`` from its modal state."""
    acc = 0.0
    for i in range(x.shape[1]):
        xi = x[ch, i]
        acc += c[i].real * xi.real - c[i].imag * xi.imag
    return acc


@kernel
def step_loops(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u: FloatArray,
    y: FloatArray,
) -> None:
    """One filter step written as loops (numba-compilable reference, see module docstring)."""
    n_ch, m = x.shape
    for ch in range(n_ch):
        uc = u[ch]
        y[ch] = modal_output(x, c, ch) + d * uc
        for i in range(m):
            x[ch, i] = ad[i] * x[ch, i] + bd[i] * uc


@kernel
def run_loops(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u_seq: FloatArray,
    y_seq: FloatArray,
) -> None:
    """Filter a sequence: ``u_seq``, ``y_seq`` float64 (n_steps, n_ch); state ``x`` advances."""
    n_steps = u_seq.shape[0]
    n_ch, m = x.shape
    for k in range(n_steps):
        for ch in range(n_ch):
            uc = u_seq[k, ch]
            y_seq[k, ch] = modal_output(x, c, ch) + d * uc
            for i in range(m):
                x[ch, i] = ad[i] * x[ch, i] + bd[i] * uc


def step_numpy(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u: FloatArray,
    y: FloatArray,
    work: ComplexArray,
    acc: ComplexArray,
) -> None:
    """One filter step with numpy operations on preallocated buffers.

    Args:
        x, ad, bd, c, d, u, y: as in the module docstring.
        work: complex128 (n_ch, m) scratch buffer.
        acc: complex128 (n_ch,) scratch buffer.
    """
    np.dot(x, c, out=acc)
    np.multiply(u, d, out=y)
    np.add(y, acc.real, out=y)
    np.multiply(x, ad, out=x)
    np.multiply(u[:, None], bd, out=work)
    np.add(x, work, out=x)


def run_numpy(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u_seq: FloatArray,
    y_seq: FloatArray,
) -> None:
    """Filter a sequence with :func:`scipy.signal.lfilter`, one call per mode (all channels).

    Each mode is the first-order recursion ``x[n+1] = ad x[n] + bd u[n]``, i.e. the filter
    ``bd z^-1 / (1 - ad z^-1)`` with initial condition from the current state.
    """
    from scipy.signal import lfilter  # here: scipy.signal costs ~25 MB to import

    n_steps = u_seq.shape[0]
    if n_steps == 0:
        return
    acc = np.zeros(u_seq.shape, dtype=complex)
    for i in range(ad.size):
        # states x[n] for n = 0..n_steps: x[0] given, then the recursion
        zi = (ad[i] * x[:, i])[None, :]
        xs_next, _ = lfilter([bd[i]], [1.0, -ad[i]], u_seq.astype(complex), axis=0, zi=zi)
        xs = np.empty_like(xs_next)
        xs[0] = x[:, i]
        xs[1:] = xs_next[:-1]
        acc += c[i] * xs
        x[:, i] = xs_next[-1]
    np.add(acc.real, d * u_seq, out=y_seq)


#: numba-compiled :func:`step_loops` (callable from Python); None without numba.
step_kernel: Callable[..., None] | None = None
#: numba-compiled :func:`run_loops`; None without numba.
run_kernel: Callable[..., None] | None = None
if HAVE_NUMBA:
    step_kernel = compiled(step_loops)
    run_kernel = compiled(run_loops)
