"""Conventions every ``veloce`` command keeps (docs/cli.md): a closed pipe ends quietly."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize(
    "args", [["scenarios", "--json"], ["scenarios"], ["--help"], ["fk", "0.1", "0.2", "0.3", "0.4"]]
)
def test_a_closed_pipe_ends_quietly_with_0(args):
    """The reader leaves before the command writes (``veloce scenarios --json | head -c 0``):
    exit 0 and nothing on stderr, as Unix tools do (it was ``internal error:
    BrokenPipeError``, exit 1)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first write
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 0, err
    assert err == ""


def test_the_closed_pipe_check_can_fail():
    """Without the handling, a write to a closed pipe is an error: the check above sees it."""
    code = "import sys, time; time.sleep(0.3); print('x' * 100000); sys.stdout.flush()"
    proc = subprocess.Popen(
        [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()
    time.sleep(0.01)
    assert proc.wait(timeout=60) != 0 and "BrokenPipeError" in proc.stderr.read().decode()
