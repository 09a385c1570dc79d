"""veloce_mj.jit's compiled forms: the dispatcher Python calls has numba's Python wrapper,
a callee (a kernel marked ``inline=False`` that another kernel calls) has none, no kernel has
the C-callable wrapper, and the same kernel can be both in one process (each its own
dispatcher, the same numbers)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import scaled_sum, twice_scaled_sum

from veloce_mj.jit import HAVE_NUMBA, compiled, kernel, specialize

pytestmark = pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)")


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


#: Read by the kernels below: bound per call of compiled()/specialize() as a constant.
HALVE = True


@kernel(inline=False)
def halved(x: np.ndarray) -> None:
    for i in range(x.shape[0]):
        x[i] *= 0.5


@kernel
def maybe_halve(x: np.ndarray) -> None:
    if HALVE and x.shape[0] > 0:
        halved(x)
    x[0] += 1.0


@kernel
def step_twice(x: np.ndarray) -> None:
    maybe_halve(x)
    maybe_halve(x)


def test_a_constant_bound_at_the_top_reaches_the_kernels_that_read_it():
    """HALVE=False bound on step_twice is bound in maybe_halve, which it calls: numba drops
    the branch it rules out (the callee ``halved`` is then never compiled); the value names
    the compiled copy, and the interpreted form binds it alike (exact in binary)."""
    on, off = compiled(step_twice, HALVE=True), compiled(step_twice, HALVE=False)
    assert on is not off and compiled(step_twice, HALVE=False) is off  # memoized by value
    assert on.py_func.__qualname__ != off.py_func.__qualname__  # the value is in the digest
    x = np.array([4.0, 8.0])
    off(x)
    assert x.tolist() == [6.0, 8.0]
    inner = off.py_func.__globals__["maybe_halve"]
    assert inner.py_func.__globals__["HALVE"] is False
    # pruned, never compiled (the callee reads no constant: one dispatcher for both values)
    assert inner.py_func.__globals__["halved"].signatures == []
    x = np.array([4.0, 8.0])
    on(x)
    assert x.tolist() == [2.5, 2.0]  # (4/2 + 1)/2 + 1, 8/4
    x = np.array([4.0, 8.0])
    specialize(step_twice, HALVE=False)(x)
    assert x.tolist() == [6.0, 8.0] and HALVE is True  # the module's own value unchanged
    assert maybe_halve.__globals__["HALVE"] is True


def test_a_kernel_reading_no_constant_is_one_dispatcher_for_every_value():
    """A constant is bound only where it is read: a kernel that reads none is compiled once
    for every value (one dispatcher)."""
    a = compiled(twice_scaled_sum, HALVE=True).py_func.__globals__["scaled_sum"]
    b = compiled(twice_scaled_sum, HALVE=False).py_func.__globals__["scaled_sum"]
    assert a is b
