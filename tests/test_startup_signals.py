"""A SIGINT or SIGTERM at any moment of the ``veloce`` program's start-up ends it cleanly.

From process start on, a signal gives exit 130 (SIGINT) or 143 (SIGTERM) with one line on
stderr, or, when it lands before the program's handlers exist, death by that signal with
no output at all: never a traceback of veloce-mj's code, never exit 1 from it
(:mod:`veloce_mj.launcher`). The signal is sent at a sweep of delays after the process is
started, over the interpreter's start-up, the command line's imports and the feed-forward;
whatever moment a delay lands on under the machine's load, the outcome must be one of these,
so the test holds at any speed.

One outcome belongs to CPython, not to the program: a SIGINT after CPython has installed its
own KeyboardInterrupt handler and before the program's first line (the interpreter's
standard streams and ``site`` import, then the console script's ``import`` of
:mod:`veloce_mj.launcher`: no Python code can take the signal over earlier) ends in
CPython's traceback: "Fatal Python error: init_..." with exit 1 while it initializes,
death by SIGINT after it; and while CPython checks whether the script's path is a zip
archive, it prints the KeyboardInterrupt under "Failed checking if argv[0] is an import path
entry" and goes on: the signal is lost and the command runs to its end (exit 0). The test
accepts exactly these: a KeyboardInterrupt none of whose frames lies in veloce-mj's packages
but in the few lines that run before the handlers exist (the package's ``__init__`` and the
launcher's first lines; the console script's import line aside).
"""

from __future__ import annotations

import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import veloce_mj
import veloce_mj_controllers

EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
MESSAGE = {signal.SIGINT: "veloce: interrupted", signal.SIGTERM: "veloce: terminated"}
#: Delays (s) from the start of the process to the signal: dense where the interpreter and
#: the imports start, sparser over the command's own first work.
DELAYS = [0.0, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.04, 0.05, 0.07, 0.1, 0.15, 0.2, 0.3]


def program() -> list[str]:
    """The ``veloce`` console script beside this interpreter (as a user runs it), else
    ``python -m veloce_mj``."""
    script = Path(sys.executable).with_name("veloce")
    if script.is_file():
        return [str(script)]
    found = shutil.which("veloce")
    return [found] if found else [sys.executable, "-m", "veloce_mj"]


def outcome(sig: signal.Signals, delay: float, out: Path) -> tuple[int, str]:
    proc = subprocess.Popen(
        [*program(), "run", "pd_ff", "--duration", "2", "--no-plots", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    time.sleep(delay)
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise AssertionError(f"still running 120 s after a {sig.name} at {delay} s") from None
    return proc.returncode, err


def is_interpreter_start_up(err: str) -> bool:
    """True for CPython's own KeyboardInterrupt before the program's handlers exist (module
    docstring): whatever CPython's words around it (a fatal start-up error, a swallowed
    zip-import check, "failed to set __main__.__loader__", a plain traceback), its frames
    lie in frozen modules, the standard library or what the installer wrote (the console
    script's import line, an editable install's finder), never in veloce-mj's packages
    beyond the lines that run before the handlers."""
    if "KeyboardInterrupt" not in err:
        return False
    ours = [Path(veloce_mj.__file__).parent, Path(veloce_mj_controllers.__file__).parent]
    before_the_handlers = {
        Path(veloce_mj.__file__),
        Path(veloce_mj.__file__).with_name("launcher.py"),
    }
    files = [ln.strip().split('"')[1] for ln in err.splitlines() if ln.strip().startswith('File "')]
    return not any(
        Path(f).is_relative_to(p) and Path(f) not in before_the_handlers
        for f in files
        for p in ours
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_at_any_moment_of_start_up_ends_cleanly(tmp_path, sig):
    for delay in DELAYS:
        out = tmp_path / f"run_{delay}"
        rc, err = outcome(sig, delay, out)
        case = f"{sig.name} at {delay * 1e3:.0f} ms: exit {rc}, stderr:\n{err}"
        if sig == signal.SIGINT and is_interpreter_start_up(err):
            assert rc in (0, 1, -sig), case
            continue
        assert "Traceback" not in err and "Fatal" not in err, case
        if rc == -sig:  # before the handlers: no output at all
            assert err == "", case
            assert not out.exists() or not any(out.iterdir()), case
        else:
            assert rc == EXIT[sig], case
            assert err.strip().splitlines()[-1] == MESSAGE[sig], case


def test_a_sigint_the_parent_ignores_stays_ignored(tmp_path):
    """As CPython does: a background job of a shell script starts with SIGINT ignored, and a
    Ctrl-C meant for the script's foreground must not end it."""
    proc = subprocess.Popen(
        [*program(), "run", "pd_ff", "--duration", "0.5", "--no-plots", "--out", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    for delay in (0.0, 0.05, 0.3, 0.5):  # interpreter start-up, imports, the run's own work
        time.sleep(delay)
        proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert (tmp_path / "metrics.json").is_file()


def test_a_signal_turned_into_another_error_by_a_library_is_an_interruption(monkeypatch, capsys):
    """A Ctrl-C while a C extension initializes surfaces as ``ImportError: initialization
    failed`` (seen: exit 1, "internal error", at 0.8 s into `veloce run`); with the signal
    recorded, the command ends as interrupted: 130, its one line, no "internal error"."""
    import os
    import signal

    import veloce_mj.cli.run as cli_run
    from veloce_mj.cli import main

    def interrupted_import(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(10)  # the handler raises before this returns
        except KeyboardInterrupt:
            raise ImportError("initialization failed") from None
        raise AssertionError("the signal did not arrive")

    monkeypatch.setattr(cli_run, "run_command", interrupted_import)
    assert main(["run", "pd_ff"]) == 130
    err = capsys.readouterr().err
    assert "internal error" not in err and "interrupted" in err
