"""A run's plots drawn by a second process, prepared while the simulation runs.

``veloce run`` would otherwise pay matplotlib's fixed cost after the simulation, on the one
core it uses: the import, the figure's axes and a first draw that loads the fonts, before
drawing the figures. A :class:`PlotWorker` starts a Python process running :func:`main` (with
the run's ``sys.path``) when the run starts. The worker builds a
:class:`~veloce_mj.outputs.plots.RunPlotter` (the fixed cost, on the machine's other core while
the run simulates) and waits for one request; the run sends it once ``results.npz`` is written,
and the worker draws while the run finishes its MCAP log. The figures and files are those of
:func:`~veloce_mj.outputs.plots.save_run_plots` (the same code draws them).

One worker: with two, each drawing every other plot, the second start-up competes with the
simulating run for the cores, which halving the drawing after it does not give back (on a
2-core machine the whole run is slower).

Protocol (text lines): one JSON request on the worker's stdin, ``{"results": results.npz,
"out": folder, "window": [t1, t2] | null, "title": str}``; one JSON answer on its stdout,
``{"written": [paths]}`` or ``{"error": message, "output": bool}`` (``output``: the files
could not be written, e.g. a full disk: the run reports it, exit 2). End of input before a
request (the run failed, was interrupted or killed) makes the worker leave, drawing nothing.

Signals: the worker ignores SIGINT (a Ctrl-C at the terminal reaches the whole process
group; the run decides what to keep) and leaves with its parent (end of input).

When a worker cannot be started or fails otherwise (a crash, an answer that cannot be
read), the run draws the plots itself; ``VELOCE_PLOT_WORKER=0`` makes it do so always, and so
does a machine with one core (nothing to overlap).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from veloce_mj.errors import OutputError
from veloce_mj.interrupts import blocked_for_children, unblock

__all__ = ["PlotWorker", "enabled", "main"]


def enabled() -> bool:
    """Whether runs draw their plots in a worker: not with ``VELOCE_PLOT_WORKER=0``, nor on
    a machine with one core."""
    if os.environ.get("VELOCE_PLOT_WORKER", "").strip() == "0":
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not on Linux
        cores = os.cpu_count() or 1
    return cores >= 2


class PlotWorker:
    """The plot worker of one run (module docstring): :meth:`start`, :meth:`submit`,
    :meth:`wait`; :meth:`close` on every path (it stops a worker still waiting)."""

    def __init__(self, process: subprocess.Popen[str], stderr: IO[bytes]) -> None:
        self.process = process
        self._stderr = stderr
        self._submitted = False

    @classmethod
    def start(cls) -> PlotWorker | None:
        """A started worker, or None (not :func:`enabled`, or it cannot be started).

        The worker imports what this process imported: it gets this process's ``sys.path``
        (``-P``: not the current folder before it, which could hold another copy of the
        package or a module shadowing one it needs)."""
        if not enabled():
            return None
        stderr = tempfile.TemporaryFile()  # a file: a chatty worker never blocks on a pipe
        try:
            with blocked_for_children():  # until the worker has set its own (main)
                process = subprocess.Popen(
                    [sys.executable, "-P", "-c", _BOOT, json.dumps(sys.path)],
                    stdin=subprocess.PIPE,
                    stdout=subprocess.PIPE,
                    stderr=stderr,
                    text=True,
                )
        except OSError:
            stderr.close()
            return None
        return cls(process, stderr)

    def submit(
        self,
        results: Path,
        out: Path,
        window: Sequence[float] | None,
        title: str,
        units: Mapping[str, str] | None = None,
    ) -> bool:
        """Ask for the plots of ``results`` (a ``results.npz``) in ``out``; False when the
        worker is gone (the caller draws them itself)."""
        request = {
            "results": str(results),
            "out": str(out),
            "window": None if window is None else [float(w) for w in window],
            "title": title,
            "units": dict(units or {}),
        }
        stdin = self.process.stdin
        try:
            assert stdin is not None  # Popen(stdin=PIPE)
            stdin.write(json.dumps(request) + "\n")
            stdin.close()
        except (OSError, ValueError):  # BrokenPipeError: it died; ValueError: closed
            return False
        self._submitted = True
        return True

    def wait(self) -> list[Path] | None:
        """The written plots, or None when the worker failed (the caller draws them itself).

        Raises
        ------
        OutputError
            The worker could not write a plot (its one-line message).
        """
        if not self._submitted:
            return None
        assert self.process.stdout is not None  # Popen(stdout=PIPE)
        line = self.process.stdout.readline()
        self.process.wait()
        try:
            answer = json.loads(line)
        except json.JSONDecodeError:
            return None
        if "written" in answer:
            return [Path(p) for p in answer["written"]]
        if answer.get("output"):
            raise OutputError(str(answer["error"]))
        return None

    def close(self) -> None:
        """Stop the worker if it still runs and reap it: at once when it was given nothing
        to draw (it may still be preparing), else at the end of its input (SIGKILL after
        5 s)."""
        process = self.process
        if not self._submitted and process.poll() is None:
            process.kill()  # a refused input or plots turned off: no wait for its warm-up
        if process.stdin is not None and not process.stdin.closed:
            try:
                process.stdin.close()
            except OSError:
                pass
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # drawing a request nobody waits for any more
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()
        self._stderr.close()


#: The worker's start: this process's ``sys.path`` (argv[1], JSON), then :func:`main`.
_BOOT = (
    "import json, sys; sys.path[:] = json.loads(sys.argv[1]); "
    "from veloce_mj.outputs.plot_worker import main; sys.exit(main())"
)


class _LoadedRun:
    """The arrays of a ``results.npz`` in the shape :func:`~veloce_mj.outputs.plots.save_run_plots`
    reads (t (n,) s; X, X_d (n, 4) m; q, q_d (n, 4) rad; torque (n, 4) N m; signals)."""

    def __init__(self, path: Path) -> None:
        with np.load(path) as data:
            arrays: dict[str, NDArray[np.float64]] = {k: data[k] for k in data.files}
        self.t, self.X, self.X_d = arrays["t"], arrays["X"], arrays["X_d"]
        self.q, self.q_d, self.torque = arrays["q"], arrays["q_d"], arrays["torque"]
        self.signals = {k[7:]: v for k, v in arrays.items() if k.startswith("signal_")}


def _serve(plotter: Any, request: dict[str, Any]) -> dict[str, Any]:
    """The answer to one request (module docstring)."""
    try:
        run = _LoadedRun(Path(request["results"]))
        written = plotter.save(
            run, request["out"], request["window"], request["title"], request.get("units")
        )
    except OutputError as exc:
        return {"error": str(exc), "output": True}
    except Exception as exc:  # noqa: BLE001 - reported; the run then draws the plots itself
        return {"error": f"{type(exc).__name__}: {exc}", "output": False}
    return {"written": [str(p) for p in written]}


def main() -> int:
    """The worker (``python -m veloce_mj.outputs.plot_worker``): prepare, then answer one request.

    It starts with SIGINT and SIGTERM blocked (:meth:`PlotWorker.start`): a Ctrl-C at the
    terminal during its interpreter's start-up would print CPython's traceback there."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    unblock()
    from veloce_mj.outputs.plots import RunPlotter

    plotter = RunPlotter(warm_up=True)
    line = sys.stdin.readline()
    if not line.strip():  # the run ended without plots
        return 0
    answer = _serve(plotter, json.loads(line))
    sys.stdout.write(json.dumps(answer) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
