"""veloce_mj.engine.forked: an array (or a picklable value) computed in a forked copy of the
process. The copy's array is the one returned (it carries the copy's pid), a failing copy
leaves the work to the caller (with the caller's exception) or to a fallback, the copy runs
at the niceness asked, no copy outlives cancel() or its parent."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from veloce_mj.engine.forked import ForkedArray, ForkedValue, can_fork

pytestmark = pytest.mark.skipif(not can_fork(), reason="the platform does not fork (Linux only)")


def pid_array() -> np.ndarray:
    return np.array([float(os.getpid()), 2.5, -1e-300])


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as f:  # a zombie of another parent counts as gone
        return f.read().split()[2] == "Z"


def test_the_array_is_computed_by_the_copy_and_sent_whole():
    job = ForkedArray(pid_array)
    assert job.forked
    child = job._pid
    got = job.result()
    assert got[0] == child != os.getpid()  # computed there, not here
    np.testing.assert_array_equal(got[1:], [2.5, -1e-300])  # every bit through the pipe
    big = ForkedArray(lambda: np.arange(200_000, dtype=np.float64).reshape(-1, 4)).result()
    np.testing.assert_array_equal(big, np.arange(200_000, dtype=np.float64).reshape(-1, 4))


def test_a_copy_that_fails_leaves_the_work_to_the_caller():
    here = os.getpid()

    def only_here() -> np.ndarray:
        if os.getpid() != here:
            raise RuntimeError("fails in the copy")
        return pid_array()

    assert ForkedArray(only_here).result()[0] == here


def test_an_error_is_raised_in_the_caller_with_its_message():
    def broken() -> np.ndarray:
        raise ValueError("singular configuration at t = 1.2 s")

    with pytest.raises(ValueError, match="singular configuration"):
        ForkedArray(broken).result()


def test_without_fork_it_computes_in_result():
    job = ForkedArray(pid_array, fork=False)
    assert not job.forked
    assert job.result()[0] == os.getpid()


def test_cancel_kills_and_reaps_the_copy():
    job = ForkedArray(lambda: (time.sleep(60), pid_array())[1])
    child = job._pid
    job.cancel()
    assert not job.forked and gone(child)
    with pytest.raises(ChildProcessError):
        os.waitpid(child, os.WNOHANG)  # reaped: no zombie left


def test_the_copy_dies_with_its_parent(tmp_path):
    """A parent killed (SIGKILL: no cancel, no exit handler) takes its copy with it."""
    script = (
        "import os, sys, time\n"
        "from veloce_mj.engine.forked import ForkedArray\n"
        "job = ForkedArray(lambda: (time.sleep(60), None)[1])\n"
        "print(job._pid, flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    child = int(proc.stdout.readline())
    proc.kill()
    proc.wait()
    deadline = time.monotonic() + 10.0
    while not gone(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert gone(child)


def test_a_value_comes_back_pickled_at_the_niceness_asked_or_the_fallback_is_used():
    here = os.getpid()
    base = os.nice(0)
    pid, nice, payload = ForkedValue(lambda: (os.getpid(), os.nice(0), {"k": b"\x00" * 9})).result()
    assert pid != here and nice == base and payload == {"k": b"\x00" * 9}
    assert ForkedValue(lambda: os.nice(0), nice=7).result() == min(base + 7, 19)
    assert os.nice(0) == base  # the caller's own niceness is untouched

    def only_here() -> str:
        if os.getpid() != here:
            raise RuntimeError("fails in the copy")
        return "computed here"

    assert ForkedValue(only_here, fallback=lambda: "fallback").result() == "fallback"
    assert ForkedValue(only_here).result() == "computed here"
    assert ForkedValue(only_here, fork=False, fallback=list).result() == []
