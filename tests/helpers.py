"""Helpers shared by several test modules (imported as a module; fixtures live in conftest)."""

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.jit import kernel


def start(args: list[str], cwd: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """``veloce ARGS`` in a fresh process, its stderr gathered line by line as it comes."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", *args], cwd=cwd, stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr or []), daemon=True).start()
    return proc, lines


def signal_cases(situations: list[str], first: signal.Signals = signal.SIGINT) -> list:
    """``(situation, signal)`` parameters: every situation with SIGINT and with SIGTERM.

    Both signals end a command through one handler (``veloce_mj.interrupts``), so the default
    suite keeps one signal per situation, alternating SIGINT and SIGTERM from one situation
    to the next, starting with ``first`` (both stay covered there); the other pair runs in
    the slow step (``-m slow``, CI's own step): CI runs every pair, the 3-minute suite half.
    """
    pairs = (first, signal.SIGTERM if first == signal.SIGINT else signal.SIGINT)
    cases = []
    for i, situation in enumerate(situations):
        first, second = pairs[i % 2], pairs[(i + 1) % 2]
        cases.append(pytest.param(situation, first, id=f"{situation}-{int(first)}"))
        slow = pytest.mark.slow
        cases.append(pytest.param(situation, second, id=f"{situation}-{int(second)}", marks=slow))
    return cases


def wait_for(check: Callable[[], bool], timeout: float = 240.0) -> None:
    """Poll ``check`` every 0.1 s until it holds or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while not check() and time.monotonic() < deadline:
        time.sleep(0.1)


def workspace_poses(n: int, seed: int = 0) -> np.ndarray:
    """Random poses (n, 4) in the issue's workspace box: x, y in +-0.15, z in [-0.7, -0.6],
    s in +-0.02 (m)."""
    rng = np.random.default_rng(seed)
    lo = np.array([-0.15, -0.15, -0.70, -0.02])
    hi = np.array([0.15, 0.15, -0.60, 0.02])
    return lo + (hi - lo) * rng.random((n, 4))


def full_disk(monkeypatch, folder: Path, spare: Callable[[Path], bool] = lambda p: False) -> None:
    """Make every file opened for writing under ``folder`` fail as on a full disk (ENOSPC),
    in this process: ``open``/``io.open`` in a writing mode and ``os.open`` with a writing
    flag, but the output folder's write probe (a disk that fills during the command, not
    before it) and the paths ``spare`` keeps. A child process (the plot worker, ffmpeg)
    is not reached."""
    import builtins
    import errno
    import io
    import os

    real_open, real_os_open = builtins.open, os.open
    root = Path(folder).resolve()
    writing = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_APPEND | os.O_TRUNC

    def refused(file: object) -> bool:
        if not isinstance(file, (str, os.PathLike)):
            return False
        path = Path(os.fsdecode(file)).resolve()
        return path.is_relative_to(root) and path.name != ".veloce_write_test" and not spare(path)

    def fail(file: object) -> OSError:
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), os.fsdecode(file))  # type: ignore[arg-type]

    def open_(file, mode="r", *args, **kwargs):  # type: ignore[no-untyped-def]
        if any(c in mode for c in "wax+") and refused(file):
            raise fail(file)
        return real_open(file, mode, *args, **kwargs)

    def os_open(path, flags, *args, **kwargs):  # type: ignore[no-untyped-def]
        if flags & writing and refused(path):
            raise fail(path)
        return real_os_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(builtins, "open", open_)
    monkeypatch.setattr(io, "open", open_)
    monkeypatch.setattr(os, "open", os_open)


#: A two-run campaign on PD-FF (0.05 s each): a cheap valid ``veloce sweep`` spec.
SMALL_SWEEP = """[campaign]
base = "{base}"
[overrides]
duration = 0.05
[grid]
"controller.params.kp" = [400.0, 500.0]
"""


def small_sweep_spec(folder: Path) -> Path:
    """:data:`SMALL_SWEEP` written to ``folder/spec.toml`` (once)."""
    from veloce_mj.resources import shipped_scenarios

    spec = folder / "spec.toml"
    if not spec.exists():
        spec.write_text(SMALL_SWEEP.format(base=shipped_scenarios()["pd_ff"]))
    return spec


def short_run_log(folder: Path) -> Path:
    """A 0.3 s PD-FF run's MCAP log, written into ``folder`` by ``veloce run``."""
    from veloce_mj.cli import main

    args = ["run", "pd_ff", "--duration", "0.3", "--no-plots", "--quiet", "--out", str(folder)]
    assert main(args) == 0
    return folder / "run.mcap"


def assert_same_results(ref, fast) -> None:
    """Two runs of one scenario, interpreted (``ref``) and compiled (``fast``), give the same
    recorded arrays and signals: to rtol 1e-12 (on this machine they agree bit for bit; the
    tolerance leaves room for a BLAS that rounds the tiny products of ``np.dot`` otherwise
    than the one numba calls)."""
    assert not ref.compiled and fast.compiled
    assert ref.status == fast.status == "completed"
    assert ref.physics_steps == fast.physics_steps
    for name in ref.ARRAYS:
        a, b = getattr(ref, name), getattr(fast, name)
        assert a.shape == b.shape, name
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-15, err_msg=name)
    assert list(fast.signals) == list(ref.signals)
    for name in ref.signals:
        np.testing.assert_allclose(
            fast.signals[name], ref.signals[name], rtol=1e-12, atol=1e-15, err_msg=name
        )


@kernel(inline=False)
def scaled_sum(x: np.ndarray, scale: float) -> float:
    """A callee for the jit tests (tests/test_jit.py, tests/test_split_compile.py)."""
    total = 0.0
    for v in x:
        total += v * scale
    return total


@kernel
def twice_scaled_sum(x: np.ndarray, scale: float) -> float:
    """Its caller."""
    return 2.0 * scaled_sum(x, scale)
