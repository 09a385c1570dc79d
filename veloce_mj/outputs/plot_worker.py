"""A run's plots drawn by a second process, prepared while the simulation runs.

``veloce run`` would otherwise pay matplotlib's fixed cost after the simulation, on the one
core it uses: the import, the figure's axes and a first draw that loads the fonts, before
drawing the figures. A :class:`PlotWorker` starts a Python process running :func:`main` (with
the run's ``sys.path``) when the run starts. The worker builds a
:class:`~veloce_mj.outputs.plots.RunPlotter` (the fixed cost, on the machine's other core while
the run simulates) and waits for one request; the run sends it once ``results.npz`` is written,
and the worker draws while the run finishes its MCAP log. The figures and files are those of
:func:`~veloce_mj.outputs.plots.save_run_plots` (the same code draws them).

Early plots: the plots show a window of the run (the thesis' [2, 6] s of a longer run, or
the scenario's ``output.plot_window``), whose samples are final once recorded. When the
window ends before the run does, :class:`EarlyPlots` (a record observer) hands the worker
the recorded rows the moment the window's last one is recorded; the worker draws while the
simulation goes on and keeps the encoded figures in memory, writing them only when the run,
in its write phase, asks for these plots (:meth:`PlotWorker.submit`): a run that fails
afterwards, or is killed, leaves no plot behind, as before.

One worker process is started: with two, each drawing every other plot, the second
start-up competes with the simulating run for the cores, which halving the drawing after it
does not give back (on a 2-core machine the whole run is slower). Once the run waits for
its plots (its core free), the worker shares the drawing with a forked copy of itself,
which starts nothing: the two take the plots from one queue, the largest first, whichever
is free drawing the next (:func:`veloce_mj.engine.shared_queue.share_out`). For early plots
the copy is forked with the request and waits until the run asks for the plots (the run's
next line is on the input), then joins at once, whatever the worker is drawing.

Protocol (text lines): one JSON request on the worker's stdin, ``{"results": results.npz,
"out": folder, "window": [t1, t2] | null, "title": str, "units": {name: unit}}``; one JSON
answer on its stdout, ``{"written": [paths]}`` or ``{"error": message, "output": bool}``
(``output``: the files could not be written, e.g. a full disk: the run reports it, exit 2).
Before it, the run may send ``{"prepare": {"signals": n}}`` (its number of controller
signals: the worker builds the figures' axes while the run simulates). An early request
also has ``"hold": true`` (its ``results`` a temporary file of the
recorded rows, removed once read); the worker draws, then waits for ``{"write": true}``
before it writes and answers. End of input before a request, or before the write of a held
one (the run failed, was interrupted or killed), makes the worker leave, writing nothing.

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
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, NoReturn

import numpy as np
from numpy.typing import NDArray

from veloce_mj.engine.forked import can_fork
from veloce_mj.errors import OutputError
from veloce_mj.interrupts import blocked_for_children, unblock

if TYPE_CHECKING:
    from veloce_mj.outputs.plots import PlannedPlot

__all__ = ["EarlyPlots", "PlotWorker", "enabled", "leave", "main"]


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
        self._held: dict[str, Any] | None = None  # the early request, without its rows
        self._rows: Path | None = None  # the early request's temporary file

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
                    env={**os.environ, **_ONE_THREAD},
                )
        except OSError:
            stderr.close()
            return None
        return cls(process, stderr)

    @property
    def holding(self) -> bool:
        """Whether the worker holds a run's rows (:meth:`hold`): :meth:`submit` then needs
        no ``results.npz``."""
        return self._held is not None and not self._submitted

    def submit(
        self,
        results: Path,
        out: Path,
        window: Sequence[float] | None,
        title: str,
        units: Mapping[str, str] | None = None,
    ) -> bool:
        """Ask for the plots of ``results`` (a ``results.npz``) in ``out``; False when the
        worker is gone (the caller draws them itself).

        After :meth:`hold` with the same ``out``, ``window``, ``title`` and ``units``, the
        worker writes the plots it drew from the held rows (they are the same figures:
        the rows hold the whole window); with other settings it is dismissed (False)."""
        request = _request(out, window, title, units)
        if self._held is not None:
            if request != self._held:
                self._close_input()
                return False
            return self._send({"write": True}, last=True)
        return self._send({"results": str(results), **request}, last=True)

    def hold(
        self,
        rows: Mapping[str, NDArray[np.float64]],
        out: Path,
        window: Sequence[float] | None,
        title: str,
        units: Mapping[str, str] | None = None,
    ) -> bool:
        """Send the run's recorded rows (``results.npz``'s names and shapes, up to the
        plotted window's end) for the worker to draw now and write on :meth:`submit`; False
        when the worker is gone or the rows cannot be handed over (the run then submits
        its results as usual)."""
        if self._held is not None or self._submitted:
            return False
        try:
            handle, name = tempfile.mkstemp(prefix="veloce-plot-rows-", suffix=".npz")
            self._rows = Path(name)
            arrays: dict[str, Any] = dict(rows)  # numpy's stub types **kwds as its flags
            with os.fdopen(handle, "wb") as f:
                np.savez(f, **arrays)
        except OSError:
            return False
        request = _request(out, window, title, units)
        if not self._send({"results": name, "hold": True, **request}, last=False):
            return False
        self._held = request
        return True

    def prepare(self, signals: int) -> None:
        """Tell the worker the run's number of controller signals, so that it builds the
        figures' axes before the data exists (:meth:`RunPlotter.prepare
        <veloce_mj.outputs.plots.RunPlotter.prepare>`); a worker that is gone is found by
        the request."""
        if not self._submitted and self._held is None:
            self._send({"prepare": {"signals": int(signals)}}, last=False)

    def _send(self, message: dict[str, Any], last: bool) -> bool:
        """Write one request line (and end the input when ``last``); False when the worker
        is gone."""
        stdin = self.process.stdin
        try:
            assert stdin is not None  # Popen(stdin=PIPE)
            stdin.write(json.dumps(message) + "\n")
            stdin.flush()
            if last:
                stdin.close()
        except (OSError, ValueError):  # BrokenPipeError: it died; ValueError: closed
            return False
        self._submitted = last
        return True

    def _close_input(self) -> None:
        stdin = self.process.stdin
        if stdin is not None and not stdin.closed:
            try:
                stdin.close()
            except OSError:
                pass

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
        to write (it may still be preparing or drawing), else at the end of its input
        (SIGKILL after 5 s)."""
        process = self.process
        if not self._submitted and process.poll() is None:
            process.kill()  # a refused input, plots turned off or a held request not kept
        self._close_input()
        if self._rows is not None:
            self._rows.unlink(missing_ok=True)  # the worker removes it once read
        try:
            process.wait(timeout=5.0)
        except subprocess.TimeoutExpired:  # drawing a request nobody waits for any more
            process.kill()
            process.wait()
        if process.stdout is not None:
            process.stdout.close()
        self._stderr.close()


class EarlyPlots:
    """A record observer (:class:`~veloce_mj.engine.simulation.RecordObserver`) that hands
    ``worker`` the recorded rows once the plotted window is recorded (module docstring).

    Parameters
    ----------
    worker : PlotWorker
        The run's worker.
    out : Path
        The run's output folder.
    window : sequence of float or None
        The scenario's ``output.plot_window`` [t1, t2] s; None: the thesis window, which a
        run reaching its end plots.
    title : str
        The plots' title prefix.
    units : mapping
        The controller's signals, name -> SI unit.
    """

    def __init__(
        self,
        worker: PlotWorker,
        out: Path,
        window: Sequence[float] | None,
        title: str,
        units: Mapping[str, str],
    ) -> None:
        from veloce_mj.outputs.plots import THESIS_WINDOW

        self.worker, self.out, self.window = worker, out, window
        self.title, self.units = title, units
        self.end = float((window or THESIS_WINDOW)[1])  # s
        self.sent = False

    def on_record(
        self,
        columns: dict[str, NDArray[np.float64]],
        signals: dict[str, NDArray[np.float64]],
        i: int,
    ) -> None:
        """Row ``i`` is recorded: at the first row at or past the window's end, every row
        so far goes to the worker (the rows after it are outside the window)."""
        if self.sent or columns["t"][i] < self.end:
            return
        self.sent = True
        rows = {name: columns[name][: i + 1] for name in _LoadedRun.COLUMNS}
        rows.update({f"signal_{k}": v[: i + 1] for k, v in signals.items()})
        self.worker.hold(rows, self.out, self.window, self.title, self.units)


#: The worker's environment over the run's: its numerical libraries start no thread pool
#: (nothing it draws needs one), so that a forked copy (:func:`_draw`) is a copy of a
#: process with one thread.
_ONE_THREAD = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

#: The worker's start: this process's ``sys.path`` (argv[1], JSON), then :func:`main`.
_BOOT = (
    "import json, sys; sys.path[:] = json.loads(sys.argv[1]); "
    "from veloce_mj.outputs.plot_worker import leave, main; leave(main())"
)


class _LoadedRun:
    """The arrays of a ``results.npz`` in the shape :func:`~veloce_mj.outputs.plots.save_run_plots`
    reads (t (n,) s; X, X_d (n, 4) m; q, q_d (n, 4) rad; torque (n, 4) N m; signals)."""

    #: The recorded columns the plots read.
    COLUMNS = ("t", "X", "X_d", "q", "q_d", "torque")

    def __init__(self, path: Path) -> None:
        with np.load(path) as data:
            arrays: dict[str, NDArray[np.float64]] = {k: data[k] for k in data.files}
        self.t, self.X, self.X_d = arrays["t"], arrays["X"], arrays["X_d"]
        self.q, self.q_d, self.torque = arrays["q"], arrays["q_d"], arrays["torque"]
        self.signals = {k[7:]: v for k, v in arrays.items() if k.startswith("signal_")}


def _request(
    out: Path, window: Sequence[float] | None, title: str, units: Mapping[str, str] | None
) -> dict[str, Any]:
    """A request's fields other than its rows (module docstring)."""
    return {
        "out": str(out),
        "window": None if window is None else [float(w) for w in window],
        "title": title,
        "units": dict(units or {}),
    }


def _serve(
    plotter: Any, request: dict[str, Any], kept: Callable[[], bool] = lambda: True
) -> dict[str, Any] | None:
    """The answer to one request (module docstring); None when ``kept()`` (asked once the
    plots are drawn) says the run does not want them."""
    from veloce_mj.outputs.plots import write_pngs

    try:
        run = _LoadedRun(Path(request["results"]))
        if request.get("hold"):
            Path(request["results"]).unlink(missing_ok=True)
        planned = plotter.plan(run, request["window"], request["title"], request.get("units"))
        pngs = _draw_held(planned) if request.get("hold") else _draw(planned, shared=True)
    except Exception as exc:  # noqa: BLE001 - reported; the run then draws the plots itself
        failure: dict[str, Any] | None = {"error": f"{type(exc).__name__}: {exc}", "output": False}
    else:
        failure = None
    if not kept():
        return None
    if failure is not None:
        return failure
    out = Path(request["out"])
    try:
        out.mkdir(parents=True, exist_ok=True)
        written = write_pngs({out / name: data for name, data in pngs.items()})
    except OutputError as exc:
        return {"error": str(exc), "output": True}
    except Exception as exc:  # noqa: BLE001 - reported; the run then draws the plots itself
        return {"error": f"{type(exc).__name__}: {exc}", "output": False}
    return {"written": [str(p) for p in written]}


def _draw(
    planned: Sequence[PlannedPlot],
    shared: bool,
    copy_waits: Callable[[], object] | None = None,
) -> dict[str, bytes]:
    """The planned plots drawn, name -> PNG bytes in plan order, the largest first; when
    ``shared`` (and the system can fork), by this process and a forked copy taking them
    from one queue (:func:`~veloce_mj.engine.shared_queue.share_out`: whichever is free
    takes the next), the copy starting once ``copy_waits()`` returns. The plots of a copy
    that fails are drawn by this process."""
    from veloce_mj.engine.shared_queue import share_out

    order = sorted(planned, key=lambda plot: -plot.panels)  # stable: plan order

    def draw(k: int) -> bytes:
        return order[k].draw()

    fork = shared and can_fork()
    mine, theirs = share_out(
        len(order), draw, draw, fork=fork, copy_waits=copy_waits, keep_signals=True
    )
    pngs = {order[k].name: png for k, png in (mine | theirs).items()}
    return {plot.name: pngs[plot.name] if plot.name in pngs else plot.draw() for plot in planned}


def _draw_held(planned: Sequence[PlannedPlot]) -> dict[str, bytes]:
    """The plots of a held request, drawn while the run simulates on the other core: this
    process draws them, the largest first, and a forked copy joins once the run has asked
    for them (its next line is on the input: the run's core is then free), taking the next
    plot at once, whatever this process is drawing; name -> PNG bytes in plan order."""
    import select

    return _draw(planned, shared=True, copy_waits=lambda: select.select([sys.stdin], [], []))


def _write_asked() -> bool:
    """Whether the run asks for a held request's plots (its next line; end of input: no)."""
    line = sys.stdin.readline()
    try:
        return bool(line.strip()) and json.loads(line).get("write") is True
    except json.JSONDecodeError:
        return False


def main() -> int:
    """The worker (``python -m veloce_mj.outputs.plot_worker``): prepare, then answer one request.

    It starts with SIGINT and SIGTERM blocked (:meth:`PlotWorker.start`): a Ctrl-C at the
    terminal during its interpreter's start-up would print CPython's traceback there."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    unblock()
    from veloce_mj.outputs.plots import RunPlotter

    plotter = RunPlotter(warm_up=True)
    while True:
        line = sys.stdin.readline()
        if not line.strip():  # the run ended without plots
            return 0
        request = json.loads(line)
        if "prepare" not in request:
            break
        plotter.prepare(int(request["prepare"]["signals"]))
    answer = (
        _serve(plotter, request, _write_asked) if request.get("hold") else _serve(plotter, request)
    )
    if answer is None:  # a held request the run did not keep
        return 0
    sys.stdout.write(json.dumps(answer) + "\n")
    sys.stdout.flush()
    return 0


def leave(code: int) -> NoReturn:
    """End the worker with exit status ``code`` once its output is flushed, without the
    interpreter's teardown of matplotlib's objects (the run waits for its worker to exit,
    and has nothing left to wait for: every file is written and closed)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    leave(main())
