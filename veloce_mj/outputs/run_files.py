"""The files of a run, written in one place: by ``veloce run``, ``veloce replay`` and the API.

In the output folder: ``metrics.json`` (:func:`run_metrics`, units in the field names, two
spaces of indentation), ``results.npz`` (:func:`results_npz`, every recorded array), the PNG
plots (:func:`~veloce_mj.outputs.plots.save_run_plots`) and ``run.mcap`` (the MCAP log:
finished from the log streamed during the run when there is one, else written from the
result). ``metrics.json`` and ``results.npz`` go through
:func:`veloce_mj.files.write_atomic`: a reader never sees half a file. ``manifest.json``
comes last (:mod:`veloce_mj.outputs.manifest`: every file written, its size and digest).

A result rebuilt from a log (:func:`~veloce_mj.outputs.mcap.result_from_log`) may carry a
scenario without an ``[output]`` table: the metrics then cover the whole run and the plots
use their default window.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult
    from veloce_mj.outputs.mcap import LogStream
    from veloce_mj.outputs.plot_worker import PlotWorker

__all__ = ["plot_settings", "results_npz", "run_metrics", "write_outputs"]


def run_metrics(result: SimulationResult) -> dict[str, Any]:
    """The content of ``metrics.json``.

    Parameters
    ----------
    result : SimulationResult
        A run's result, possibly partial, or one rebuilt from its log.

    Returns
    -------
    dict
        :meth:`~veloce_mj.engine.simulation.SimulationResult.metrics` over the scenario's
        ``output.metrics_window`` (the whole run when the scenario has no ``[output]``
        table), with the result's ``message`` and ``wall_time_s`` added.
    """
    output = result.scenario.data.get("output")
    metrics = result.metrics(output["metrics_window"] if output is not None else None)
    metrics["message"] = result.message
    metrics["wall_time_s"] = result.wall_time_s
    return metrics


def results_npz(result: SimulationResult) -> bytes:
    """The content of ``results.npz``.

    Stored, not deflated: the MCAP log is the compressed archive of a run.

    Parameters
    ----------
    result : SimulationResult
        A run's result.

    Returns
    -------
    bytes
        Every recorded array of ``result`` (``result.ARRAYS``) and its signals (as
        ``signal_<name>``), in :func:`numpy.savez` format.
    """
    import io

    import numpy as np

    arrays = {k: getattr(result, k) for k in result.ARRAYS}
    arrays.update({f"signal_{k}": v for k, v in result.signals.items()})
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    return buffer.getvalue()


def write_outputs(
    result: SimulationResult,
    out_dir: str | Path,
    *,
    plots: bool = True,
    npz: bool = True,
    mcap: bool = True,
    model_path: str | Path | None = None,
    log: LogStream | None = None,
    plot_worker: PlotWorker | None = None,
) -> dict[str, Any]:
    """Write the files of a (possibly partial) run into ``out_dir``.

    In this order: the plots ``plot_worker`` drew from rows it holds (it writes them
    while the files below are written); ``metrics.json``; ``results.npz``; the plots
    handed to ``plot_worker`` otherwise (it draws them from ``results.npz`` while the MCAP
    is finished); ``run.mcap``; then the plots drawn here when there is no worker or it
    failed; the manifest, last. Plots need at least two recorded samples.

    Parameters
    ----------
    result : SimulationResult
        The run's result (from :func:`~veloce_mj.engine.simulation.simulate`, the ``result``
        of its error, or :func:`~veloce_mj.outputs.mcap.result_from_log`).
    out_dir : str or Path
        The output folder (created when missing).
    plots : bool
        Draw the PNG plots.
    npz : bool
        Write ``results.npz`` (needed by ``plot_worker``).
    mcap : bool
        Write ``run.mcap``: by finishing ``log`` when given, else from ``result``.
    model_path : str or Path, optional
        The MJCF file of the run (recorded in the MCAP written from ``result``; default: the
        shipped model).
    log : LogStream, optional
        The log streamed during the run, finished here with the result and the metrics.
    plot_worker : PlotWorker, optional
        The process that draws the plots meanwhile.

    Returns
    -------
    dict
        The metrics written to ``metrics.json`` (:func:`run_metrics`).

    Raises
    ------
    OutputError
        A file cannot be written.
    """
    from veloce_mj.files import write_atomic

    # outputs written from here on are this run's (the folder's mtime resolution: 1 s on
    # some filesystems, hence the margin; a run started within it is the same write)
    since_ns = time.time_ns() - 2_000_000_000

    out = Path(out_dir)
    plots = plots and len(result.t) > 1
    window, title, units = plot_settings(result.scenario) if plots else (None, "", {})
    worker = plot_worker if plots else None

    def hand_over() -> PlotWorker | None:
        """The worker, once it took the plots (None: no worker, or it refused them)."""
        if worker is not None and worker.submit(out / "results.npz", out, window, title, units):
            return worker
        return None

    # held plots need no file: asked for first, the worker's copy joins at once
    early = worker is not None and worker.holding
    pending = hand_over() if early else None  # the worker drawing the plots meanwhile
    metrics = run_metrics(result)
    write_atomic(out / "metrics.json", (json.dumps(metrics, indent=2) + "\n").encode(), "metrics")
    if npz:
        write_atomic(out / "results.npz", results_npz(result), "results")
    if not early and npz:
        pending = hand_over()
    if mcap and log is not None:
        log.finish(result, metrics=metrics)
    elif mcap:
        from veloce_mj.outputs.mcap import write_mcap

        write_mcap(
            result,
            out / "run.mcap",
            metrics=metrics,
            model_path=model_path,
            log_every=result.scenario.data.get("output", {}).get("log_every") or None,
        )
    if plots and (pending is None or pending.wait() is None):  # no worker, or it failed
        from veloce_mj.outputs.plots import save_run_plots

        save_run_plots(result, out, window=window, title=title, units=units)
    from veloce_mj.outputs.manifest import write_manifest

    write_manifest(out, str(metrics.get("status", "")), since_ns)  # last: the outputs are complete
    return metrics


def plot_settings(
    scenario: Scenario | None,
) -> tuple[list[float] | None, str, dict[str, str]]:
    """A run's plot window ([t1, t2] s, or None for the default), title (the scenario's
    name) and controller signals' units (name -> SI unit), for its figures."""
    from veloce_mj.outputs.plots import signal_units

    data = scenario.data if scenario is not None else {}
    controller = data.get("controller", {})
    window = data.get("output", {}).get("plot_window")
    return window, data.get("name") or "", signal_units(controller.get("name"))
