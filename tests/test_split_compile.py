"""veloce_mj.engine.split_compile: a kernel compiled by the forked copy is installed here as
numba installs a cached one (this process compiles it no more, its numbers are the same);
whatever fails in the split (a type the kernel does not compile for) costs that kernel
only, is left to the loop's own compile, and never raises."""

from __future__ import annotations

import os
import select

import numpy as np
import pytest
from helpers import scaled_sum, twice_scaled_sum

from veloce_mj.engine.forked import can_fork
from veloce_mj.jit import HAVE_NUMBA, callee, compiled, kernel

pytestmark = [
    pytest.mark.skipif(not HAVE_NUMBA, reason="numba disabled (VELOCE_NO_NUMBA)"),
    pytest.mark.skipif(not can_fork(), reason="the platform does not fork (Linux only)"),
]


@pytest.fixture(autouse=True)
def compiled_afresh():
    """Kernels compiled without numba's disk cache here: with a warm cache
    (``VELOCE_TEST_CACHE_DIR``) the copy would load each kernel rather than compile it, and
    a loaded form is not passed on (the loop's compile loads it from the disk itself)."""
    from veloce_mj import jit

    jit.use_disk_cache(False)
    yield
    jit.use_disk_cache(True)


@kernel(inline=False)
def scaled_first(x: np.ndarray, w: float) -> float:
    return x[0] * w


class _WaitsForTheCopy:
    """A kernel this process takes first and finishes once the copy has taken one (the copy
    signals on ``signal_read`` from its :func:`compiled_overload`)."""

    def __init__(self, signal_read: int) -> None:
        self.signal_read = signal_read

    def compile(self, args: tuple) -> None:
        ready, _, _ = select.select([self.signal_read], [], [], 60.0)
        assert ready, "the copy took no kernel"


def test_a_kernel_the_copy_compiles_is_installed_here_and_not_compiled_again(monkeypatch):
    from numba import typeof, types

    from veloce_mj.engine import split_compile

    d = callee(scaled_sum)
    # float32 samples: types no other test compiles it for (its dispatcher is shared)
    args = (typeof(np.zeros(3, dtype=np.float32)), types.float64)
    assert args not in d.overloads
    misses = sum(d.stats.cache_misses.values())
    signal_read, signal_write = os.pipe()
    real = split_compile.compiled_overload

    def signalling(dispatcher, types_):  # in the copy
        os.write(signal_write, b"x")
        return real(dispatcher, types_)

    monkeypatch.setattr(split_compile, "compiled_overload", signalling)
    try:
        split_compile.compile_split([(_WaitsForTheCopy(signal_read), ()), (d, args)])
    finally:
        os.close(signal_read)
        os.close(signal_write)
    assert args in d.overloads
    assert sum(d.stats.cache_misses.values()) == misses  # installed: not compiled here
    # its caller links the installed form (exact in binary: 2 * (1 + 2) * 0.5)
    assert compiled(twice_scaled_sum)(np.array([1.0, 2.0], dtype=np.float32), 0.5) == 3.0
    assert sum(d.stats.cache_misses.values()) == misses


class _Counted:
    """A kernel that records, in this process, that it was compiled here."""

    def __init__(self, index: int, here: list[int]) -> None:
        self.index, self.here = index, here

    def compile(self, args: tuple) -> None:
        self.here.append(self.index)


def test_every_kernel_is_compiled_once_by_one_of_the_two_processes(monkeypatch):
    from veloce_mj.engine import split_compile

    here: list[int] = []
    installed: list[int] = []
    monkeypatch.setattr(split_compile, "compiled_overload", lambda k, args: b"%d" % k.index)
    monkeypatch.setattr(
        split_compile, "install_overload", lambda k, data: installed.append(k.index)
    )
    split_compile.compile_split([(_Counted(i, here), ()) for i in range(40)])
    assert here[0] == 0  # taken before the copy starts
    assert sorted(here + installed) == list(range(40))


def test_what_fails_in_the_split_costs_that_kernel_only_and_never_raises():
    from numba import typeof, types

    from veloce_mj.engine.split_compile import compile_split

    d = callee(scaled_first)
    bad = (types.unicode_type, types.float64)  # x[0] * w: no such operation on a str
    ok = (typeof(np.zeros(2)), types.float64)
    compile_split([(d, bad), (d, bad), (d, ok)])
    assert list(d.overloads) == [ok]
