"""Simulation campaigns: a scenario over a grid or random sample of overrides, streamed to CSV.

A campaign spec is a TOML file (example: ``scenarios/sweeps/payload_sweep.toml``)::

    [campaign]
    name = "payload_sweep"
    base = "../pd_ff.toml"        # base scenario, relative to the spec file
    seeds = [0, 1]                # scenario seeds (noise); every point runs once per seed
    samples = 1                   # random draws per grid point (with [random])
    sample_seed = 0               # seed of the random draws

    [overrides]                   # applied to every run (dotted scenario keys)
    duration = 10.5

    [grid]                        # full factorial over these values
    "plant.payload.mass" = [0.0, 2.5, 5.0, 7.5, 10.0]     # kg
    "plant.mass_scale" = [0.9, 1.0, 1.1]                  # parameter error on masses/inertias

    [random]                      # drawn per run: uniform, log-uniform or a choice
    "plant.position_noise" = { uniform = [0.0, 1e-4] }    # rad
    "plant.velocity_noise" = { loguniform = [1e-4, 1e-2] }
    "controller.params.kd" = { choice = [2.0, 4.0, 8.0] }

    [[variants]]                  # controller variants (optional; default: the base as is)
    name = "pd_ff"
    [[variants]]
    name = "pd_plain"
    overrides = { "controller.params.feedforward" = false }

Runs = variants x grid points x samples x seeds, each a scenario
``base.with_overrides(fixed | variant | grid point | random draw | {"seed": seed})``,
validated before anything runs (a bad key fails the campaign at once, exit 2). Payload masses
must lie in [0, 10] kg (the scenario schema); ``plant.mass_scale`` scales every link mass and
inertia of the plant (not the controller's nominal model), i.e. a parameter error.

Each run has a stable id: a hash of its variant, overrides and seed (``run_id``), so the same
spec always yields the same ids, whatever the order. Results are appended to ``runs.csv`` in
the output folder as runs finish (one row per run, flushed at once; the simulation arrays
stay in the worker), so memory does not grow with the campaign; an interrupted campaign
(Ctrl-C, a crash, a lost node) started again with the same spec and folder skips every run id
already in the CSV. Row columns: ``run_id, index, variant, sample, seed``, one column per
varying override key (JSON for non-scalars), ``status, message, J`` (eq 5.8, as in the tuning),
then every metric of :meth:`~veloce_mj.engine.simulation.SimulationResult.metrics` (units in the
names) and ``wall_time_s``. A diverged run keeps the metrics of its partial record; a run
that raised is recorded with status ``"error"`` and the message. Floats are written by their
shortest round-trip repr, so a row reads back exactly: the same run gives the same row on any
backend (apart from ``wall_time_s``).

Backends (:mod:`veloce_mj.design.campaigns.backends`): ``"process"`` (default) is a
``concurrent.futures`` process pool on this machine;
``"ray"`` submits the same run function as Ray tasks (``ray.init()`` locally, or
``address=`` an existing cluster; optional extra ``veloce-mj[ray]``, imported only then). On
a cluster every node needs veloce-mj installed (e.g. a Ray ``runtime_env``). At most
``2 x workers`` runs are in flight at a time.

Summary (``summary.json``, ``summary.png``): counts by status, per variant the mean, min and
max of the main metrics, and each metric against each numeric swept key.

Modules: the spec (:mod:`veloce_mj.design.campaigns.spec`), one run in a worker
(:mod:`veloce_mj.design.campaigns.task`), the table (:mod:`veloce_mj.design.campaigns.csv_file`),
the backends, the summary (:mod:`veloce_mj.design.campaigns.summary`,
:mod:`veloce_mj.design.campaigns.plots`); this module runs a campaign
(:func:`run_campaign`).
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from veloce_mj.design.campaigns.backends import BACKENDS, import_ray, ray_cluster_cpus
from veloce_mj.design.campaigns.backends import run_process as _run_process
from veloce_mj.design.campaigns.backends import run_ray as _run_ray
from veloce_mj.design.campaigns.csv_file import (
    CSV_NAME,
    CsvSink,
    campaign_columns,
)
from veloce_mj.design.campaigns.spec import CampaignSpec, load_spec
from veloce_mj.design.campaigns.summary import summarize
from veloce_mj.design.campaigns.task import Job, Row
from veloce_mj.errors import OutputError, ParameterError

#: ``progress(done, total, row)`` after each row written.
Progress = Callable[[int, int, Row], None]


@dataclass(frozen=True)
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes
    ----------
    csv_path : Path
        The results table.
    n_runs : int
        Runs in the campaign.
    n_done : int
        Runs done by this call.
    n_skipped : int
        Runs already in the CSV (resumed).
    status_counts : dict[str, int]
        Rows of the whole CSV by status.
    summary_path : Path
        summary.json.
    plot_path : Path or None
        summary.png (None without plots).
    wall_time_s : float
        Wall time of this call, s.
    """

    csv_path: Path
    n_runs: int
    n_done: int
    n_skipped: int
    status_counts: dict[str, int]
    summary_path: Path
    plot_path: Path | None
    wall_time_s: float


def _workers(backend: str, workers: int | None, ray_address: str | None) -> int:
    """Parallel runs: ``workers``, else all cores (or the connected Ray cluster's CPUs)."""
    if workers is not None and workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    if workers is not None:
        return workers
    n = os.cpu_count() or 1
    if backend == "ray" and ray_address is not None:
        n = ray_cluster_cpus(n)
    return n


def _write_campaign_json(path: Path, spec: CampaignSpec, n_runs: int) -> None:
    """``campaign.json``: the spec as run (name, base, seeds, sampling, overrides, variants)."""
    info = {
        "name": spec.name,
        "spec": str(spec.path) if spec.path else None,
        "base": str(spec.base.path),
        "seeds": list(spec.seeds),
        "samples": spec.samples,
        "sample_seed": spec.sample_seed,
        "fixed": spec.fixed,
        "grid": spec.grid,
        "random": spec.random,
        "variants": [list(v) for v in spec.variants],
        "n_runs": n_runs,
    }
    path.write_text(json.dumps(info, indent=2, default=str) + "\n")


def default_folder(spec: CampaignSpec) -> Path:
    """The output folder of a campaign run without ``--out``: ``runs/<campaign name>``."""
    return Path("runs") / spec.name


def run_campaign(
    spec: CampaignSpec | str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    *,
    backend: str = "process",
    workers: int | None = None,
    progress: Progress | None = None,
    ray_address: str | None = None,
    plots: bool = True,
) -> CampaignResult:
    """Run (or resume) a campaign, streaming one CSV row per run as runs finish.

    Parameters
    ----------
    spec : CampaignSpec or str or os.PathLike[str]
        A :class:`CampaignSpec` or the path of its TOML file.
    out : str or os.PathLike[str] or None, optional
        Output folder (default ``runs/<campaign name>``); holds ``runs.csv``,
        ``campaign.json``, ``summary.json``, ``summary.png``.
    backend : str, optional
        "process" (local process pool) or "ray".
    workers : int or None, optional
        Parallel runs (default: all cores; with Ray and an address, the cluster's CPUs);
        ``2 x workers`` tasks are in flight.
    progress : Progress or None, optional
        ``progress(done, total, row)`` after each row written (done counts rows in the
        CSV, resumed ones included).
    ray_address : str or None, optional
        An existing Ray cluster (None: start a local instance).
    plots : bool, optional
        Write summary.png.

    Returns
    -------
    CampaignResult
        Counts, paths and wall time.
    """
    start = time.perf_counter()
    if backend not in BACKENDS:
        raise ParameterError(f"unknown backend {backend!r} (expected {', '.join(BACKENDS)})")
    if backend == "ray":
        import_ray()
    if not isinstance(spec, CampaignSpec):
        spec = load_spec(spec)
    n_workers = _workers(backend, workers, ray_address)
    out_dir = Path(out) if out is not None else default_folder(spec)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out_dir}: {exc}") from None
    runs = spec.runs()
    _write_campaign_json(out_dir / "campaign.json", spec, len(runs))
    sink = CsvSink(out_dir / CSV_NAME, campaign_columns(spec))
    skipped = sum(r.run_id in sink.done for r in runs)
    todo = [
        Job(r, spec.base.with_overrides(r.overrides)) for r in runs if r.run_id not in sink.done
    ]
    done_here = 0

    def on_row(row: Row) -> None:
        nonlocal done_here
        sink.write(row)
        done_here += 1
        if progress is not None:
            progress(skipped + done_here, len(runs), row)

    try:
        if todo:
            if backend == "ray":
                _run_ray(todo, n_workers, on_row, ray_address)
            else:
                _run_process(todo, min(n_workers, len(todo)), on_row)
    finally:
        sink.close()
    summary_path, plot_path, counts = summarize(
        out_dir / CSV_NAME, out_dir, spec.swept_keys(), plots=plots
    )
    return CampaignResult(
        csv_path=out_dir / CSV_NAME,
        n_runs=len(runs),
        n_done=done_here,
        n_skipped=skipped,
        status_counts=counts,
        summary_path=summary_path,
        plot_path=plot_path,
        wall_time_s=time.perf_counter() - start,
    )


__all__ = [
    "CampaignResult",
    "Progress",
    "load_spec",
    "run_campaign",
]
