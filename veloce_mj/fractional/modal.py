"""The streaming kernel of the modal ZOH filter: one loop that is the reference and compiled.

One step for ``n_ch`` channels sharing the same ``m`` modes (see :mod:`.discretize`)::

    y[ch]    = Re( sum_i c[i] x[ch, i] ) + d u[ch]
    x[ch, i] = ad[i] x[ch, i] + bd[i] u[ch]

Arrays (all C-contiguous, preallocated by the caller, nothing is allocated per step):
``x`` complex128 (n_ch, m) state, updated in place; ``ad``, ``bd``, ``c`` complex128 (m,);
``d`` float; ``u`` float64 (n_ch,) input; ``y`` float64 (n_ch,) output, written in place.

* :func:`step_loops` is the one kernel (:mod:`veloce_mj.jit`), written as plain loops: a
  controller's law calls it by name (interpreted, or compiled with the law), and so does
  :class:`~veloce_mj.fractional.filter.FractionalFilter`; :data:`step_kernel` is its
  compiled dispatcher (callable from Python), e.g. on a filter's arrays
  (``filter.kernel_args()``).
* :func:`run_loops` filters a whole input sequence (n_steps, n_ch): :func:`step_loops` once
  per sample; :data:`run_kernel` is its compiled dispatcher.

:data:`HAVE_NUMBA` says whether kernels are compiled (``VELOCE_NO_NUMBA=1`` disables numba).
Interpreted and compiled, the kernel gives the same numbers bit for bit (tested).

Why written by hand: scipy has no streaming, multi-channel, allocation-free state-space step
(``dlsim`` and ``lfilter`` work on whole sequences).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from veloce_mj.jit import HAVE_NUMBA, compiled, kernel

if TYPE_CHECKING:  # numba ignores the annotations
    from veloce_mj.fractional.approximation import ComplexArray, FloatArray

__all__ = ["HAVE_NUMBA", "modal_output", "run_kernel", "run_loops", "step_kernel", "step_loops"]


@kernel
def modal_output(x: ComplexArray, c: ComplexArray, ch: int) -> float:
    """The output of one channel from its modal state, without the feed-through.

    Parameters
    ----------
    x : ndarray, complex128, shape (n_ch, m)
        Modal state.
    c : ndarray, complex128, shape (m,)
        Output weights.
    ch : int
        Channel.

    Returns
    -------
    float
        ``Re(sum_i c[i] x[ch, i])``.
    """
    acc = 0.0
    for i in range(x.shape[1]):
        xi = x[ch, i]
        acc += c[i].real * xi.real - c[i].imag * xi.imag
    return acc


@kernel(inline=False)  # arrays only, shared by every FO law: compiled once, called
def step_loops(
    x: ComplexArray,
    ad: ComplexArray,
    bd: ComplexArray,
    c: ComplexArray,
    d: float,
    u: FloatArray,
    y: FloatArray,
) -> None:
    """One filter step: the output at t_n into ``y``, then the state advanced to t_{n+1}.

    Parameters
    ----------
    x : ndarray, complex128, shape (n_ch, m)
        Modal state, advanced in place.
    ad, bd, c : ndarray, complex128, shape (m,)
        ``exp(p_i dt)``, ``(exp(p_i dt) - 1)/p_i`` and the output weights
        (:class:`~veloce_mj.fractional.discretize.ModalZOH`).
    d : float
        Direct feed-through.
    u : ndarray, float64, shape (n_ch,)
        Input at t_n, held over the sample.
    y : ndarray, float64, shape (n_ch,)
        Output at t_n, written in place.
    """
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
    """Filter a sequence: :func:`step_loops` on every row.

    Parameters
    ----------
    x : ndarray, complex128, shape (n_ch, m)
        Modal state, advanced over the whole sequence.
    ad, bd, c : ndarray, complex128, shape (m,)
        As :func:`step_loops`.
    d : float
        As :func:`step_loops`.
    u_seq : ndarray, float64, shape (n_steps, n_ch)
        Inputs, one row per sample.
    y_seq : ndarray, float64, shape (n_steps, n_ch)
        Outputs, written in place.
    """
    for k in range(u_seq.shape[0]):
        step_loops(x, ad, bd, c, d, u_seq[k], y_seq[k])


#: numba-compiled :func:`step_loops` (callable from Python); None without numba.
step_kernel: Callable[..., None] | None = None
#: numba-compiled :func:`run_loops`; None without numba.
run_kernel: Callable[..., None] | None = None
if HAVE_NUMBA:
    step_kernel = compiled(step_loops)
    run_kernel = compiled(run_loops)
