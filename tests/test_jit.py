"""veloce_mj.jit's compiled forms: the dispatcher Python calls has numba's Python wrapper,
a callee (a kernel marked ``inline=False`` that another kernel calls) has none, no kernel has
the C-callable wrapper, and the same kernel can be both in one process (each its own
dispatcher, the same numbers)."""

from __future__ import annotations

import numpy as np
import pytest

from veloce_mj.jit import HAVE_NUMBA, compiled, kernel

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")


@kernel(inline=False)
def scaled_sum(x: np.ndarray, scale: float) -> float:
    total = 0.0
    for v in x:
        total += v * scale
    return total


@kernel
def twice_scaled_sum(x: np.ndarray, scale: float) -> float:
    return 2.0 * scaled_sum(x, scale)


def test_a_callee_has_no_python_wrapper_and_python_still_calls_its_own_form():
    x = np.array([1.0, -2.5, 4.0])
    caller = compiled(twice_scaled_sum)
    assert caller(x, 3.0) == 2.0 * (1.0 - 2.5 + 4.0) * 3.0  # exact in binary
    callee = caller.py_func.__globals__["scaled_sum"]  # the form the caller was compiled with
    assert callee.targetoptions["no_cpython_wrapper"] is True  # never called from Python
    direct = compiled(scaled_sum)
    assert direct is not callee and direct(x, 3.0) == (1.0 - 2.5 + 4.0) * 3.0
    for dispatcher in (caller, callee, direct):
        assert dispatcher.targetoptions["no_cfunc_wrapper"] is True
    assert caller.targetoptions["no_cpython_wrapper"] is False
