"""The plot worker (:mod:`veloce_mj.outputs.plot_worker`): a run's plots drawn in a second process.

Checked: the worker writes the very bytes the run's own process writes (same figures, same
files), ``veloce run`` uses it (no fallback on a healthy machine), a worker that dies or
answers garbage leaves the run drawing its plots itself, a worker's output error is the
run's one-line error, and the worker leaves when its run ends without a request or is killed
(SIGKILL: the worker sees the end of its input).
"""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from veloce_mj.errors import OutputError
from veloce_mj.outputs.plot_worker import PlotWorker, enabled
from veloce_mj.outputs.plots import PlannedPlot

RUN = ["run", "pd_ff", "--duration", "0.6", "--no-mcap", "--quiet"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short PD-FF run with its plots drawn in the run's own process."""
    out = tmp_path_factory.mktemp("inprocess")
    env = {**os.environ, "VELOCE_PLOT_WORKER": "0"}
    subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *RUN, "--out", str(out)], check=True, env=env
    )
    return out


#: The signals' units a run hands its worker (the signals figure is labelled with them).
UNITS = {"tau_pd": "N m", "tau_ff": "N m"}


def pngs(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.glob("*.png"))}


def fake_worker(code: str) -> PlotWorker:
    """A PlotWorker around a stand-in process running ``code``."""
    process = subprocess.Popen(
        [sys.executable, "-c", code],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    return PlotWorker(process, tempfile.TemporaryFile())


def test_worker_writes_the_bytes_the_run_writes(run_dir, tmp_path):
    worker = PlotWorker.start()
    assert worker is not None  # the test machine has two cores
    try:
        assert worker.submit(run_dir / "results.npz", tmp_path, None, "pd_ff", UNITS)
        written = worker.wait()
    finally:
        worker.close()
    assert written is not None and sorted(p.name for p in written) == sorted(pngs(run_dir))
    assert pngs(tmp_path) == pngs(run_dir)  # bit for bit: the same code, the same data
    assert worker.process.returncode == 0


@pytest.mark.parametrize(("setting", "on"), [("0", False), ("1", True), ("", True)])
def test_the_worker_is_on_unless_disabled(monkeypatch, setting, on):
    """VELOCE_PLOT_WORKER=0 draws in the run's process; otherwise the worker (2 cores)."""
    monkeypatch.setenv("VELOCE_PLOT_WORKER", setting)
    on = on and len(os.sched_getaffinity(0)) >= 2  # one core: nothing to overlap
    assert enabled() is on
    worker = PlotWorker.start()
    assert (worker is not None) is on
    if worker is not None:
        worker.close()


def test_veloce_run_draws_in_the_worker(run_dir, tmp_path, monkeypatch):
    """The default run hands its plots to the worker (its answer is used, no fallback)."""
    from veloce_mj.cli import main
    from veloce_mj.outputs import plots

    answers: list[object] = []
    real_wait = PlotWorker.wait

    def wait(self: PlotWorker) -> list[Path] | None:
        answers.append(real_wait(self))
        return answers[-1]  # type: ignore[return-value]

    def no_fallback(*args: object, **kwargs: object) -> None:
        raise AssertionError("plots drawn in the run's process")

    monkeypatch.delenv("VELOCE_PLOT_WORKER", raising=False)
    monkeypatch.setattr(PlotWorker, "wait", wait)
    monkeypatch.setattr(plots, "save_run_plots", no_fallback)
    assert main([*RUN, "--out", str(tmp_path)]) == 0
    assert len(answers) == 1 and answers[0] is not None
    assert pngs(tmp_path) == pngs(run_dir)


@pytest.mark.parametrize(
    "code",
    ["import sys; sys.exit(1)", "import sys; sys.stdin.readline(); print('not json')"],
    ids=["dies", "garbage"],
)
def test_a_failed_worker_leaves_the_plots_to_the_run(run_dir, tmp_path, code):
    """write_outputs with a worker that dies or answers garbage still writes every plot."""
    from veloce_mj.outputs.run_files import write_outputs

    result = _result(run_dir)
    worker = fake_worker(code)
    try:
        write_outputs(result, tmp_path, plots=True, mcap=False, plot_worker=worker)  # type: ignore[arg-type]
    finally:
        worker.close()
    assert pngs(tmp_path) == pngs(run_dir)


def test_an_output_error_of_the_worker_is_the_runs_output_error():
    answer = {"error": "cannot write the plot /x/torques.png: No space left", "output": True}
    worker = fake_worker(f"import sys; sys.stdin.readline(); print({json.dumps(answer)!r})")
    try:
        assert worker.submit(Path("r.npz"), Path("o"), None, "t")
        with pytest.raises(OutputError, match="No space left"):
            worker.wait()
    finally:
        worker.close()


def test_serve_tells_output_errors_from_other_failures(tmp_path, monkeypatch):
    """A plot that cannot be written is an output error (the run's exit 2); anything else
    (here a missing results file) is not (the run then draws the plots itself)."""
    from veloce_mj.outputs import plots
    from veloce_mj.outputs.plot_worker import _serve

    class Plotter:
        def plan(self, *args: object) -> list[plots.PlannedPlot]:
            return [plots.PlannedPlot("p.png", 1, lambda: b"png")]

    def full_disk(pngs: object) -> None:
        raise OutputError("cannot write the plot p.png: No space left on device")

    monkeypatch.setattr(plots, "write_pngs", full_disk)
    out = str(tmp_path / "o")
    request = {"results": str(tmp_path / "none.npz"), "out": out, "window": None, "title": ""}
    missing = _serve(Plotter(), request)
    assert missing["output"] is False and missing["error"].startswith("FileNotFoundError")
    series = {k: np.zeros((2, 4)) for k in ("X", "X_d", "q", "q_d", "torque")}
    np.savez(tmp_path / "r.npz", t=np.zeros(2), **series)
    request["results"] = str(tmp_path / "r.npz")
    full = _serve(Plotter(), request)
    assert full == {"error": "cannot write the plot p.png: No space left on device", "output": True}


def test_a_worker_without_a_request_is_stopped_at_once():
    """A refused input or plots turned off: closing kills the worker, rather than waiting
    for it to finish its warm-up (0.7 s)."""
    worker = PlotWorker.start()
    assert worker is not None
    worker.close()
    assert worker.process.returncode == -signal.SIGKILL


def test_the_worker_imports_what_its_run_imported(tmp_path, monkeypatch, run_dir):
    """Started from a folder holding another ``veloce_mj`` (a second checkout) and a module
    shadowing the standard library's ``json``, the worker still draws with this copy."""
    (tmp_path / "veloce_mj").mkdir()
    (tmp_path / "veloce_mj" / "__init__.py").write_text("raise ImportError('the wrong copy')\n")
    (tmp_path / "json.py").write_text("raise ImportError('a shadowed json')\n")
    monkeypatch.chdir(tmp_path)
    worker = PlotWorker.start()
    assert worker is not None
    try:
        assert worker.submit(run_dir / "results.npz", tmp_path / "out", None, "pd_ff", UNITS)
        assert worker.wait() is not None  # None would mean it failed (the run's fallback)
    finally:
        worker.close()
    assert pngs(tmp_path / "out") == pngs(run_dir)


def test_a_worker_leaves_when_its_run_is_killed(tmp_path):
    """SIGKILL of the run: its worker reads the end of its input and leaves."""
    parent = (
        "import os, signal, time\n"
        "from veloce_mj.outputs.plot_worker import PlotWorker\n"
        "w = PlotWorker.start()\n"
        "print(w.process.pid, flush=True)\n"
        "time.sleep(1.0)\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    out = subprocess.run([sys.executable, "-c", parent], capture_output=True, text=True)
    assert out.returncode == -signal.SIGKILL
    pid = int(out.stdout.split()[0])
    deadline = time.monotonic() + 180.0  # generous: left as soon as the worker is gone
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid)


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, reaped by init, counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"


def _result(run_dir: Path) -> object:
    """A SimulationResult-like object of the run in ``run_dir`` (what write_outputs reads)."""
    from types import SimpleNamespace

    from veloce_mj.engine import scenario as sc
    from veloce_mj.outputs.plot_worker import _LoadedRun
    from veloce_mj.resources import scenario_file

    run = _LoadedRun(run_dir / "results.npz")
    metrics = json.loads((run_dir / "metrics.json").read_text())
    scenario = sc.load(scenario_file("pd_ff")).with_overrides({"duration": 0.6})
    with np.load(run_dir / "results.npz") as data:
        arrays = {k: data[k] for k in data.files if not k.startswith("signal_")}
    return SimpleNamespace(
        **arrays,
        signals=run.signals,
        ARRAYS=tuple(arrays),
        scenario=scenario,
        message=metrics["message"],
        wall_time_s=metrics["wall_time_s"],
        metrics=lambda window: dict(metrics),
    )


@pytest.mark.slow  # seven runs with plots, a Ctrl-C each
@pytest.mark.parametrize("delay", [0.3, 0.6, 1.0, 1.5, 2.0, 2.5, 3.0])
def test_a_ctrl_c_to_the_group_while_the_plot_worker_starts_prints_no_traceback(tmp_path, delay):
    """A Ctrl-C at the terminal (SIGINT to the run's process group, worker included) at a
    sweep of moments over the plot worker's start-up (it printed "Fatal Python error:
    init_import_site" once, about 2.5 s into a run): 130 (or 0, the run done first) and no
    traceback or fatal error from any process of the group."""
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [sys.executable, "-m", "veloce_mj.cli", "run", "pd_ff", "--duration", "3"]
        + ["--no-mcap", "--quiet", "--out", str(out)],
        cwd=tmp_path,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=180)
    assert proc.returncode in (0, 130), (proc.returncode, err)
    assert "Traceback" not in err and "Fatal Python error" not in err, err


@pytest.fixture(scope="module")
def windowed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """PD-FF with a plot window, [0.1, 0.3] s, that ends before its 0.6 s run does."""
    import tomlkit

    from veloce_mj.resources import scenario_file

    doc = tomlkit.parse(scenario_file("pd_ff").read_text())
    doc.setdefault("output", tomlkit.table())["plot_window"] = [0.1, 0.3]
    path = tmp_path_factory.mktemp("windowed") / "pd_ff_window.toml"
    path.write_text(tomlkit.dumps(doc))
    return path


def test_the_plots_of_a_window_ending_early_are_drawn_during_the_run(
    windowed, tmp_path, monkeypatch
):
    """The worker gets the rows once the window's last one is recorded, before the run
    ends (the simulation's first recorded instant at or past 0.3 s, not its 0.6 s end);
    the files are the bytes the run's own process writes for the whole run."""
    from veloce_mj.cli import main
    from veloce_mj.outputs import plots

    held: list[float] = []
    real_hold = PlotWorker.hold

    def hold(self: PlotWorker, rows: dict[str, np.ndarray], *args: object) -> bool:
        held.append(float(rows["t"][-1]))
        return real_hold(self, rows, *args)  # type: ignore[arg-type]

    def no_fallback(*args: object, **kwargs: object) -> None:
        raise AssertionError("plots drawn in the run's process")

    monkeypatch.delenv("VELOCE_PLOT_WORKER", raising=False)
    monkeypatch.setattr(PlotWorker, "hold", hold)
    monkeypatch.setattr(plots, "save_run_plots", no_fallback)
    args = ["run", str(windowed), "--duration", "0.6", "--no-mcap", "--quiet", "--out"]
    assert main([*args, str(tmp_path / "worker")]) == 0
    assert len(held) == 1 and 0.3 <= held[0] < 0.302, held  # 1 ms control, every tick recorded
    env = {**os.environ, "VELOCE_PLOT_WORKER": "0"}
    subprocess.run(
        [sys.executable, "-m", "veloce_mj.cli", *args, str(tmp_path / "alone")], check=True, env=env
    )
    written = pngs(tmp_path / "worker")
    assert written == pngs(tmp_path / "alone") and len(written) == 6


def _rows(run_dir: Path) -> dict[str, np.ndarray]:
    with np.load(run_dir / "results.npz") as data:
        return {k: data[k] for k in data.files}


def test_held_plots_are_written_when_the_run_asks_for_them(run_dir, tmp_path):
    """hold, then submit with the same settings: the worker writes the plots it drew from
    the held rows (here every row: the whole run is plotted), bit for bit the run's own;
    the rows' temporary file is gone."""
    worker = PlotWorker.start()
    assert worker is not None
    try:
        assert worker.hold(_rows(run_dir), tmp_path, None, "pd_ff", UNITS)
        assert worker.submit(run_dir / "unused.npz", tmp_path, None, "pd_ff", UNITS)
        written = worker.wait()
    finally:
        worker.close()
    assert written is not None and pngs(tmp_path) == pngs(run_dir)
    assert worker._rows is not None and not worker._rows.exists()


@pytest.mark.parametrize("kept", ["never asked", "other settings"])
def test_held_plots_the_run_does_not_ask_for_are_never_written(run_dir, tmp_path, kept):
    """A run that fails or is stopped after handing over its window (its input ends
    without a submit), or asks for plots of other settings (submit is refused, the run
    draws them itself): the worker draws, then leaves on its own having written nothing;
    the rows' temporary file is removed."""
    worker = PlotWorker.start()
    assert worker is not None
    try:
        assert worker.hold(_rows(run_dir), tmp_path, None, "pd_ff", UNITS)
        if kept == "other settings":
            assert not worker.submit(run_dir / "results.npz", tmp_path, None, "other", UNITS)
            assert worker.wait() is None
        else:
            worker._close_input()  # what the end of the run does to its pipe
        assert worker.process.wait(timeout=120) == 0  # drawn, then left: not killed
    finally:
        worker.close()
    assert not list(tmp_path.iterdir())
    assert worker._rows is not None and not worker._rows.exists()


def test_a_shared_drawing_gives_the_bytes_of_one_process(run_dir):
    """_draw with a forked copy taking plots from the same queue: the same PNG bytes in the
    same order as one process drawing all of them. Made to share: this process's first plot
    (the largest) waits until the copy has drawn one; so the copy drew some, this process
    the largest."""
    from veloce_mj.outputs.plot_worker import _draw, _LoadedRun
    from veloce_mj.outputs.plots import RunPlotter

    run = _LoadedRun(run_dir / "results.npz")
    alone = _draw(RunPlotter().plan(run, None, "pd_ff", UNITS), shared=False)
    planned = RunPlotter().plan(run, None, "pd_ff", UNITS)
    largest = max(planned, key=lambda plot: plot.panels)
    here = os.getpid()
    drawn_read, drawn_write = os.pipe()

    def spied(plot: PlannedPlot) -> PlannedPlot:
        def draw() -> bytes:
            if plot is largest and os.getpid() == here:
                ready, _, _ = select.select([drawn_read], [], [], 60.0)
                assert ready, "the copy drew no plot"
            png = plot.draw()
            if os.getpid() != here:
                os.write(drawn_write, plot.name.encode() + b"\n")
            return png

        return plot._replace(draw=draw)

    try:
        shared = _draw([spied(plot) for plot in planned], shared=True)
    finally:
        os.close(drawn_write)
        with os.fdopen(drawn_read) as names:
            by_copy = names.read().split()
    assert by_copy and largest.name not in by_copy and len(set(by_copy)) == len(by_copy)
    assert list(shared) == list(alone) == [p.name for p in planned] and shared == alone


@pytest.mark.parametrize("failure", ["raises", "exits"])
def test_the_plots_of_a_failed_copy_are_drawn_by_the_worker(failure):
    """A forked copy that raises or exits without its plots: the worker draws them."""
    from veloce_mj.outputs.plot_worker import _draw
    from veloce_mj.outputs.plots import PlannedPlot

    worker = os.getpid()

    def draw(name: str) -> object:
        def png() -> bytes:
            if os.getpid() != worker:  # in the copy
                if failure == "raises":
                    raise RuntimeError("a copy's failure")
                os._exit(0)  # gone without a word
            return name.encode()

        return png

    planned = [PlannedPlot(f"{i}.png", i + 1, draw(f"{i}")) for i in range(4)]  # type: ignore[arg-type]
    assert _draw(planned, shared=True) == {f"{i}.png": f"{i}".encode() for i in range(4)}
