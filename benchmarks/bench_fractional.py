"""Per-step cost of the streaming fractional filter: 8 channels x 15 sections.

Run as a script (``python benchmarks/bench_fractional.py``) or call :func:`bench_filter_step`
(for ``veloce bench``). The filter is the beta = 0.8 Charef integrator on [1e-4, 1e4] rad/s with
y = 1 dB (15 poles) at dt = 1e-4 s (the sampling rule needs dt <= pi/1e4), applied to 8
channels (4 joints x 2 adaptive parameters). Timed: ``FractionalFilter.step(u)`` (the Python
method, input check included) with the numba fast path and with the pure-numpy path, and the
bare compiled kernel as a controller's own njit code would call it.
"""

from __future__ import annotations

import time

import numpy as np

from veloce_mj.fractional import FractionalFilter, charef_integrator
from veloce_mj.fractional import modal as kernels

CHANNELS = 8
SECTIONS = 15
TARGET_US = 5.0


def _best_per_call(fn, n_calls: int, repeats: int) -> float:
    """Best over ``repeats`` of the mean time of ``n_calls`` calls, in microseconds."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / n_calls)
    return best * 1e6


def bench_filter_step(n_calls: int = 20000, repeats: int = 5) -> dict:
    """Measure the per-step cost of 8 channels x 15 sections.

    Parameters
    ----------
    n_calls
        steps per timing.
    repeats
        timings per path (the best is kept).

    Returns
    -------
    dict
        Keys ``channels``, ``sections``, ``target_us``, ``have_numba`` and per-step costs in
        microseconds: ``numpy_us`` (pure-numpy ``step``), ``numba_us`` (``step`` with the numba
        kernel) and ``numba_kernel_us`` (the bare compiled kernel), the last two None without
        numba.
    """
    approx = charef_integrator(0.8, 1.0, 1e-4, 1e4)
    if approx.n_sections != SECTIONS:  # pragma: no cover - guards the design above
        raise RuntimeError(f"benchmark filter has {approx.n_sections} sections, not {SECTIONS}")
    u = np.linspace(-1.0, 1.0, CHANNELS)
    out = {
        "channels": CHANNELS,
        "sections": SECTIONS,
        "target_us": TARGET_US,
        "have_numba": kernels.HAVE_NUMBA,
        "numba_us": None,
        "numba_kernel_us": None,
    }

    filt = FractionalFilter(approx, 1e-4, CHANNELS, backend="numpy")
    for _ in range(100):
        filt.step(u)
    out["numpy_us"] = _best_per_call(lambda: filt.step(u), n_calls, repeats)

    if kernels.HAVE_NUMBA:
        filt = FractionalFilter(approx, 1e-4, CHANNELS, backend="numba")
        for _ in range(100):  # compile and warm up
            filt.step(u)
        out["numba_us"] = _best_per_call(lambda: filt.step(u), n_calls, repeats)
        x, ad, bd, c, d = filt.kernel_args()
        y = np.zeros(CHANNELS)
        step = kernels.step_kernel
        out["numba_kernel_us"] = _best_per_call(
            lambda: step(x, ad, bd, c, d, u, y), n_calls, repeats
        )
    return out


def main() -> int:
    r = bench_filter_step()
    print(
        f"fractional filter step, {r['channels']} channels x {r['sections']} sections "
        f"(target < {r['target_us']:g} us with the fast path)"
    )
    print(f"  pure numpy      : {r['numpy_us']:.2f} us/step")
    if r["have_numba"]:
        print(f"  numba (step)    : {r['numba_us']:.2f} us/step")
        print(f"  numba (kernel)  : {r['numba_kernel_us']:.2f} us/call")
    else:
        print("  numba           : not importable, or disabled by VELOCE_NO_NUMBA")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
