"""Helpers shared by several test modules (imported as a module; fixtures live in conftest)."""

import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np


def start(args: list[str], cwd: Path) -> tuple[subprocess.Popen[str], list[str]]:
    """``veloce ARGS`` in a fresh process, its stderr gathered line by line as it comes."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", *args], cwd=cwd, stderr=subprocess.PIPE, text=True
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr or []), daemon=True).start()
    return proc, lines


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
