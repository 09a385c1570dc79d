"""Fault injection: SIGINT and SIGTERM at seeded random points of run, tune and sweep (worker
start-up and compilation included) end in 130 / 143 with the outputs kept and no process
left behind (issue 17). The report's own interruption is tested in its test module. Each
case runs one of the two signals in the default suite and the other in the slow step
(``helpers.signal_cases``)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import signal_cases, start, wait_for

from veloce_mj.resources import scenario_file

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def stop(proc: subprocess.Popen[str], sig: signal.Signals, lines: list[str]) -> int:
    proc.send_signal(sig)
    try:
        return proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError("still running 60 s after the signal:\n" + "".join(lines)) from None


def parent_output(lines: list[str]) -> str:
    """stderr without a worker's BrokenPipeError traceback: a worker still being started when
    the pool is stopped dies writing to its closed pipe (its own stderr is the terminal's);
    the command's own output must hold no traceback."""
    text = "".join(lines)
    blocks = text.split("Traceback (most recent call last):")
    kept = [blocks[0]] + [b for b in blocks[1:] if "BrokenPipeError" not in b]
    return "Traceback (most recent call last):".join(kept)


def no_process_left(marker: Path, timeout: float = 60.0) -> None:
    """No process naming ``marker`` remains: a worker still finishing its exit when the
    command returned is given until ``timeout`` (a machine at load 10 is slow to reap), a
    process left behind stays and fails."""

    def left() -> str:
        found = subprocess.run(["pgrep", "-f", str(marker)], capture_output=True, text=True)
        return found.stdout.strip()

    wait_for(lambda: left() == "", timeout)
    assert left() == "", left()


SPEC = """[campaign]
base = "{base}"
seeds = [0, 1]
[overrides]
duration = 0.5
[grid]
"controller.params.kp" = [400.0, 500.0, 600.0, 700.0]
"""


@pytest.mark.parametrize("when, sig", signal_cases(["startup", "running"]))
def test_signal_during_sweep(tmp_path, sig, when):
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC.format(base=scenario_file("pd_ff")))
    out = tmp_path / f"sweep_{sig.name}_{when}"
    proc, lines = start(["sweep", str(spec), "--workers", "2", "--out", str(out)], tmp_path)
    if when == "running":
        wait_for(
            lambda: (
                (out / "runs.csv").exists() and len((out / "runs.csv").read_text().splitlines()) > 2
            )
        )
    time.sleep(random.Random(f"{sig}{when}").uniform(0.0, 0.8))
    rc = stop(proc, sig, lines)
    if rc == 0:  # finished before the signal landed: nothing to check but completeness
        assert len((out / "runs.csv").read_text().splitlines()) == 9
    else:
        assert rc == EXIT[sig], "".join(lines)
        assert "Traceback" not in parent_output(lines)
        if when == "running":
            assert len((out / "runs.csv").read_text().splitlines()) > 2  # rows kept
    no_process_left(out)


@pytest.mark.parametrize("where, sig", signal_cases(["tune"], first=signal.SIGTERM))
def test_signal_during_tune(tmp_path, where, sig):
    out = tmp_path / f"tune_{sig.name}"
    args = ["tune", "mrac_pd_io", "--params", "kp,kd", "--bounds", "100:1000,1:40"]
    args += ["--particles", "4", "--iterations", "30", "--workers", "2", "--duration", "0.5"]
    proc, lines = start([*args, "--out", str(out)], tmp_path)
    wait_for(lambda: (out / "checkpoint.json").exists())  # one iteration done
    time.sleep(random.Random(str(sig)).uniform(0.0, 1.0))
    assert stop(proc, sig, lines) == EXIT[sig], "".join(lines)
    import json

    assert json.loads((out / "checkpoint.json").read_text())  # kept, whole
    no_process_left(out)


@pytest.mark.parametrize(
    "phase, sig", signal_cases(["feed-forward", "compile", "simulate"], first=signal.SIGTERM)
)
def test_signal_during_run(tmp_path, sig, phase):
    """Before the loop nothing was recorded (nothing written, no empty folder); from the
    compiled call on, the rows so far are written."""
    out = tmp_path / f"run_{sig.name}_{phase}"
    proc, lines = start(
        ["run", "pd_ff", "--duration", "20", "--no-plots", "--out", str(out)], tmp_path
    )
    wait_for(lambda: any(f": {phase}" in ln for ln in lines))
    assert stop(proc, sig, lines) == EXIT[sig], "".join(lines)
    assert "Traceback" not in "".join(lines)
    if (out / "metrics.json").exists():
        assert (out / "results.npz").exists()
    else:
        assert not out.exists() or not any(out.iterdir())
    if phase == "simulate":
        assert (out / "metrics.json").exists()
    no_process_left(out)


@pytest.mark.parametrize("where, sig", signal_cases(["report"]))
def test_signal_during_report(tmp_path, where, sig):
    """The report's process pool, interrupted once runs have finished: 130 / 143 promptly,
    no worker left."""
    out = tmp_path / f"report_{sig.name}"
    args = ["report", "--duration", "0.3", "--no-case-plots", "--out", str(out)]
    proc, lines = start(args, tmp_path)
    wait_for(lambda: sum("[" in ln for ln in lines) >= 2 or proc.poll() is not None, 120)
    assert proc.poll() is None, "".join(lines)  # two runs reported done, still running
    time.sleep(random.Random(f"report{sig}").uniform(0.0, 0.5))
    rc = stop(proc, sig, lines)
    assert rc in (0, EXIT[sig]), "".join(lines)  # 0: it finished before the signal landed
    assert "Traceback" not in "".join(lines)
    no_process_left(out)


@pytest.mark.parametrize("where, sig", signal_cases(["group"], first=signal.SIGTERM))
def test_signal_to_the_process_group_of_a_run_with_plots(tmp_path, where, sig):
    """A Ctrl-C at the terminal reaches the run and its plot worker (one process group): the
    run ends 130 / 143 with the partial run's plots drawn, and no process of the group is
    left."""
    out = tmp_path / f"run_plots_{sig.name}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", "run", "pd_ff", "--duration", "20"]
        + ["--no-mcap", "--out", str(out)],
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own group, as a terminal's foreground job
    )
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr or []), daemon=True).start()
    wait_for(lambda: any(": simulate" in ln for ln in lines))
    time.sleep(0.5)
    os.killpg(proc.pid, sig)
    try:
        rc = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise AssertionError("still running 60 s after the signal:\n" + "".join(lines)) from None
    assert rc == EXIT[sig], "".join(lines)
    assert "Traceback" not in "".join(lines)
    if sig == signal.SIGINT:  # the worker ignores SIGINT: it drew the partial run's plots
        assert (out / "torques.png").exists() and (out / "path_3d.png").exists()

    def session() -> str:
        found = subprocess.run(["pgrep", "-s", str(proc.pid)], capture_output=True, text=True)
        return found.stdout.strip()

    wait_for(lambda: session() == "", 60.0)  # the plot worker may still be exiting
    assert session() == "", session()
