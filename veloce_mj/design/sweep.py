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
then every metric of :meth:`~veloce_mj.simulation.SimulationResult.metrics` (units in the
names) and ``wall_time_s``. A diverged run keeps the metrics of its partial record; a run
that raised is recorded with status ``"error"`` and the message. Floats are written by their
shortest round-trip repr, so a row reads back exactly: the same run gives the same row on any
backend (apart from ``wall_time_s``).

Backends: ``"process"`` (default) is a ``concurrent.futures`` process pool on this machine;
``"ray"`` submits the same run function as Ray tasks (``ray.init()`` locally, or
``address=`` an existing cluster; optional extra ``veloce-mj[ray]``, imported only then). On
a cluster every node needs veloce-mj installed (e.g. a Ray ``runtime_env``). At most
``2 x workers`` runs are in flight at a time.

Summary (``summary.json``, ``summary.png``): counts by status, per variant the mean, min and
max of the main metrics, and each metric against each numeric swept key.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import math
import os
import time
import tomllib
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj.errors import OutputError, ParameterError, ScenarioError, VeloceError
from veloce_mj.scenario import Scenario, load

BACKENDS = ("process", "ray")
CSV_NAME = "runs.csv"
META_COLUMNS = ("run_id", "index", "variant", "sample", "seed")
RESULT_COLUMNS = ("status", "message", "J")
#: Metrics of SimulationResult.metrics() that are not from metrics.tracking_metrics.
RUN_FACTS = ("saturation_time_s", "max_loop_gap_m", "duration_s", "stop_time_s")
SUMMARY_METRICS = (
    "rmse_cartesian_mm",
    "max_error_cartesian_mm",
    "rmse_joint_deg",
    "max_torque_nm",
    "iau_nm_s",
    "J",
)

Progress = Callable[[int, int, dict], None]


# --------------------------------------------------------------------------- spec


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign.

    Attributes:
        run_id: stable id (hash of variant, overrides and seed).
        index: position in the expanded campaign (0-based).
        variant: variant name.
        sample: random-draw index within its grid point.
        seed: scenario seed.
        overrides: every override of this run (dotted keys), including ``seed``.
        swept: the overrides that vary across the campaign (the CSV columns).
    """

    run_id: str
    index: int
    variant: str
    sample: int
    seed: int
    overrides: dict[str, Any]
    swept: dict[str, Any]


@dataclass(frozen=True)
class CampaignSpec:
    """A parsed campaign spec (see the module docstring).

    Attributes:
        name: campaign name (default output folder ``runs/<name>``).
        base: the base scenario.
        seeds: scenario seeds.
        samples: random draws per grid point.
        sample_seed: seed of the random draws.
        fixed: overrides applied to every run.
        grid: key -> list of values.
        random: key -> {"uniform": [lo, hi]} | {"loguniform": [lo, hi]} | {"choice": [...]}.
        variants: list of (name, overrides).
        path: the spec file.
    """

    name: str
    base: Scenario
    seeds: tuple[int, ...] = (0,)
    samples: int = 1
    sample_seed: int = 0
    fixed: dict[str, Any] = field(default_factory=dict)
    grid: dict[str, list] = field(default_factory=dict)
    random: dict[str, dict] = field(default_factory=dict)
    variants: tuple[tuple[str, dict], ...] = (("base", {}),)
    path: Path | None = None

    def swept_keys(self) -> list[str]:
        """Override keys that vary across runs, in column order."""
        keys = list(self.grid) + [k for k in self.random if k not in self.grid]
        for _, ov in self.variants:
            keys += [k for k in ov if k not in keys]
        return keys

    def runs(self) -> list[RunSpec]:
        """The expanded campaign (variants x grid x samples x seeds), validated."""
        return list(_expand(self))


def _fail(src: str, key: str, msg: str):
    raise ScenarioError(f"{src}: {key}: {msg}")


def _check_random(src: str, key: str, spec) -> dict:
    if not (isinstance(spec, dict) and len(spec) == 1):
        _fail(
            src,
            f"random.{key}",
            "expected one of { uniform = [lo, hi] }, { loguniform = [lo, hi] }, { choice = [...] }",
        )
    ((kind, arg),) = spec.items()
    if kind in ("uniform", "loguniform"):
        ok = (
            isinstance(arg, list)
            and len(arg) == 2
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in arg)
            and arg[0] <= arg[1]
            and (kind == "uniform" or arg[0] > 0)
        )
        if not ok:
            _fail(
                src,
                f"random.{key}.{kind}",
                "expected [lo, hi] with lo <= hi" + (" and lo > 0" if kind == "loguniform" else ""),
            )
        return {kind: [float(arg[0]), float(arg[1])]}
    if kind == "choice":
        if not (isinstance(arg, list) and arg):
            _fail(src, f"random.{key}.choice", "expected a non-empty list")
        return {kind: list(arg)}
    _fail(src, f"random.{key}", f"unknown distribution {kind!r} (uniform, loguniform, choice)")


def parse_spec(
    raw: Mapping[str, Any], src: str = "<spec>", root: Path | None = None
) -> CampaignSpec:
    """Validate a parsed spec mapping; ``root`` is the folder ``campaign.base`` is relative to.

    Raises:
        ScenarioError: unknown key, wrong type, missing base, or an invalid run scenario.
    """
    known = {"campaign", "overrides", "grid", "random", "variants"}
    unknown = sorted(set(raw) - known)
    if unknown:
        _fail(src, unknown[0], f"unknown table (expected: {', '.join(sorted(known))})")
    camp = raw.get("campaign")
    if not isinstance(camp, dict):
        _fail(src, "campaign", "missing table")
    ckeys = {"name", "base", "seeds", "samples", "sample_seed", "description"}
    bad = sorted(set(camp) - ckeys)
    if bad:
        _fail(src, f"campaign.{bad[0]}", f"unknown key (expected: {', '.join(sorted(ckeys))})")
    if not isinstance(camp.get("base"), str):
        _fail(src, "campaign.base", "expected the base scenario's path (string)")
    base_path = Path(camp["base"])
    if not base_path.is_absolute() and root is not None:
        base_path = root / base_path
    base = load(base_path)
    name = camp.get("name", base.name + "_sweep")
    if not isinstance(name, str) or not name:
        _fail(src, "campaign.name", "expected a non-empty string")
    seeds = camp.get("seeds", [base["seed"]])
    if isinstance(seeds, int) and not isinstance(seeds, bool):
        seeds = [seeds]
    if not (
        isinstance(seeds, list)
        and seeds
        and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in seeds)
    ):
        _fail(src, "campaign.seeds", "expected a non-empty list of integers >= 0")
    if len(set(seeds)) != len(seeds):
        _fail(src, "campaign.seeds", "repeated seed")
    samples = camp.get("samples", 1)
    if not (isinstance(samples, int) and not isinstance(samples, bool) and samples >= 1):
        _fail(src, "campaign.samples", "expected an integer >= 1")
    sample_seed = camp.get("sample_seed", 0)
    if not (isinstance(sample_seed, int) and not isinstance(sample_seed, bool)):
        _fail(src, "campaign.sample_seed", "expected an integer")
    fixed = raw.get("overrides", {})
    if not isinstance(fixed, dict):
        _fail(src, "overrides", "expected a table of dotted keys")
    grid = raw.get("grid", {})
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        _fail(src, "grid", "expected key = [values...] (non-empty lists)")
    random = raw.get("random", {})
    if not isinstance(random, dict):
        _fail(src, "random", "expected a table")
    random = {k: _check_random(src, k, v) for k, v in random.items()}
    both = sorted(set(grid) & set(random))
    if both:
        _fail(src, f"random.{both[0]}", "also in [grid]")
    if "seed" in grid or "seed" in random or "seed" in fixed:
        _fail(src, "seed", "use campaign.seeds to set the scenario seed")
    variants_raw = raw.get("variants", [])
    if not isinstance(variants_raw, list):
        _fail(src, "variants", "expected [[variants]] tables")
    variants = []
    for i, v in enumerate(variants_raw):
        if not (isinstance(v, dict) and isinstance(v.get("name"), str)):
            _fail(src, f"variants[{i}].name", "expected a string")
        bad = sorted(set(v) - {"name", "overrides"})
        if bad:
            _fail(src, f"variants[{i}].{bad[0]}", "unknown key (expected name, overrides)")
        ov = v.get("overrides", {})
        if not isinstance(ov, dict):
            _fail(src, f"variants[{i}].overrides", "expected a table of dotted keys")
        variants.append((v["name"], dict(ov)))
    names = [n for n, _ in variants]
    if len(set(names)) != len(names):
        _fail(src, "variants", "repeated variant name")
    spec = CampaignSpec(
        name=name,
        base=base,
        seeds=tuple(seeds),
        samples=samples,
        sample_seed=sample_seed,
        fixed=dict(fixed),
        grid=dict(grid),
        random=random,
        variants=tuple(variants) or (("base", {}),),
        path=Path(src) if src != "<spec>" else None,
    )
    spec.runs()  # validates every run's scenario now
    return spec


def load_spec(path: str | os.PathLike) -> CampaignSpec:
    """Read and validate a campaign spec TOML file (paths relative to its folder)."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: campaign spec not found") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: TOML syntax error: {exc}") from None
    return parse_spec(raw, str(path), path.parent)


def _draw(rng: np.random.Generator, spec: dict):
    ((kind, arg),) = spec.items()
    if kind == "uniform":
        return float(rng.uniform(arg[0], arg[1]))
    if kind == "loguniform":
        return float(math.exp(rng.uniform(math.log(arg[0]), math.log(arg[1]))))
    return arg[int(rng.integers(len(arg)))]


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def run_id_of(variant: str, overrides: Mapping[str, Any]) -> str:
    """Stable run id: 12 hex digits of the SHA-1 of the variant and its overrides."""
    return hashlib.sha1(_canonical([variant, dict(overrides)]).encode()).hexdigest()[:12]


def _expand(spec: CampaignSpec) -> Iterator[RunSpec]:
    rng = np.random.default_rng(spec.sample_seed)
    keys = list(spec.grid)
    points = list(itertools.product(*(spec.grid[k] for k in keys))) if keys else [()]
    swept = spec.swept_keys()
    seen: set[str] = set()
    index = 0
    src = str(spec.path) if spec.path else "<spec>"
    for vname, vover in spec.variants:
        for point in points:
            for sample in range(spec.samples):
                draw = {k: _draw(rng, d) for k, d in spec.random.items()}
                for seed in spec.seeds:
                    ov = {
                        **spec.fixed,
                        **vover,
                        **dict(zip(keys, point, strict=True)),
                        **draw,
                        "seed": int(seed),
                    }
                    rid = run_id_of(vname, ov)
                    if rid in seen:
                        raise ScenarioError(
                            f"{src}: two runs have the same variant, overrides "
                            f"and seed ({vname}, {ov}); remove the duplicate"
                        )
                    seen.add(rid)
                    try:
                        spec.base.with_overrides(ov)
                    except ScenarioError as exc:
                        raise ScenarioError(f"{src}: run {index} ({vname}): {exc}") from None
                    yield RunSpec(
                        run_id=rid,
                        index=index,
                        variant=vname,
                        sample=sample,
                        seed=int(seed),
                        overrides=ov,
                        swept={k: ov.get(k) for k in swept},
                    )
                    index += 1


# --------------------------------------------------------------------------- one run


def metric_columns() -> list[str]:
    """The metric columns of the CSV, in order (tracking metrics, then run facts)."""
    from veloce_mj.metrics import tracking_metrics

    z = np.zeros((2, 4))
    keys = list(tracking_metrics(np.array([0.0, 1.0]), z, z, z, z, z))
    return keys + list(RUN_FACTS)


@dataclass(frozen=True)
class _Job:
    run: RunSpec
    scenario: Scenario


def execute(job: _Job) -> dict[str, Any]:
    """Run one campaign run (in a worker) and return its CSV row as a dict.

    Never raises for a failing run (status ``"error"`` with the message), except
    KeyboardInterrupt.
    """
    from veloce_mj.design.tuning import run_cost, simulate_cached

    run = job.run
    row: dict[str, Any] = {
        "run_id": run.run_id,
        "index": run.index,
        "variant": run.variant,
        "sample": run.sample,
        "seed": run.seed,
    }
    row.update(run.swept)
    start = time.perf_counter()
    try:
        result = simulate_cached(job.scenario)
        if result.status == "interrupted":
            raise KeyboardInterrupt
        row["J"] = run_cost(result)
        if len(result.t) > 1:
            try:
                row.update(result.metrics(job.scenario["output"]["metrics_window"]))
            except VeloceError:  # a partial record may not reach the metrics window
                if result.status == "completed":
                    raise
                row.update(result.metrics(None))
        row["status"], row["message"] = result.status, result.message
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # one failing run must not stop the campaign: record it
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc}"
    row["wall_time_s"] = time.perf_counter() - start
    return row


# --------------------------------------------------------------------------- CSV


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, int | str):
        return str(v)
    if isinstance(v, np.floating | np.integer):
        return repr(v.item())
    return _canonical(v)


class CsvSink:
    """Append-only CSV of run rows, flushed after each row; resumes an existing file.

    Args:
        path: the CSV file.
        columns: the header. An existing file must have the same header; a torn last line
            (a crash mid-write) is dropped.
    """

    def __init__(self, path: Path, columns: Sequence[str]):
        self.path, self.columns = path, list(columns)
        self.done: set[str] = set()
        if path.exists() and path.stat().st_size > 0:
            self._recover()
            self._f = path.open("a", newline="")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._f = path.open("w", newline="")
            csv.writer(self._f).writerow(self.columns)
            self._f.flush()
        self._w = csv.writer(self._f)

    def _recover(self) -> None:
        data = self.path.read_bytes()
        if not data.endswith(b"\n"):  # torn last row
            data = data[: data.rfind(b"\n") + 1]
            self.path.write_bytes(data)
        with self.path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header != self.columns:
                raise OutputError(
                    f"{self.path} has other columns than this campaign (a different spec?); "
                    "use another output folder or remove it"
                )
            for row in reader:
                if row:
                    self.done.add(row[0])

    def write(self, row: Mapping[str, Any]) -> None:
        self._w.writerow([_cell(row.get(c)) for c in self.columns])
        self._f.flush()
        self.done.add(str(row["run_id"]))

    def close(self) -> None:
        self._f.close()


def read_rows(path: str | os.PathLike) -> list[dict[str, str]]:
    """The rows of a campaign CSV as dicts of strings."""
    with Path(path).open(newline="") as f:
        return list(csv.DictReader(f))


# --------------------------------------------------------------------------- backends


def _run_process(jobs: Sequence[_Job], workers: int, on_row) -> None:
    window = 2 * workers
    it = iter(jobs)
    with ProcessPoolExecutor(workers) as pool:
        pending = set()
        try:
            for job in itertools.islice(it, window):
                pending.add(pool.submit(execute, job))
            while pending:
                finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in finished:
                    on_row(fut.result())
                for job in itertools.islice(it, len(finished)):
                    pending.add(pool.submit(execute, job))
        except BaseException:
            for fut in pending:
                fut.cancel()
            pool.shutdown(wait=False, cancel_futures=True)
            raise


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ParameterError(
            "--backend ray needs the optional extra: pip install 'veloce-mj[ray]'"
        ) from None
    return ray


def _run_ray(jobs: Sequence[_Job], workers: int, on_row, address: str | None) -> None:
    ray = _import_ray()
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {
            "include_dashboard": False,
            "log_to_driver": False,
            "configure_logging": False,
        }
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(address=address, **kwargs)
        started = True
    pending: list = []
    try:
        task = ray.remote(num_cpus=1, max_retries=2)(execute)
        it = iter(jobs)
        pending = [task.remote(j) for j in itertools.islice(it, 2 * workers)]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                on_row(ray.get(ref))
            pending += [task.remote(j) for j in itertools.islice(it, len(ready))]
    except BaseException:
        for ref in pending:
            ray.cancel(ref, force=True)
        raise
    finally:
        if started:
            ray.shutdown()


# --------------------------------------------------------------------------- campaign


@dataclass(frozen=True)
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes:
        csv_path: the results table.
        n_runs: runs in the campaign.
        n_done: runs done by this call.
        n_skipped: runs already in the CSV (resumed).
        status_counts: rows of the whole CSV by status.
        summary_path: summary.json; plot_path: summary.png (None without numeric sweeps).
        wall_time_s: wall time of this call, s.
    """

    csv_path: Path
    n_runs: int
    n_done: int
    n_skipped: int
    status_counts: dict[str, int]
    summary_path: Path
    plot_path: Path | None
    wall_time_s: float


def run_campaign(
    spec: CampaignSpec | str | os.PathLike,
    out: str | os.PathLike | None = None,
    *,
    backend: str = "process",
    workers: int | None = None,
    progress: Progress | None = None,
    ray_address: str | None = None,
    plots: bool = True,
) -> CampaignResult:
    """Run (or resume) a campaign, streaming one CSV row per run as runs finish.

    Args:
        spec: a :class:`CampaignSpec` or the path of its TOML file.
        out: output folder (default ``runs/<campaign name>``); holds ``runs.csv``,
            ``campaign.json``, ``summary.json``, ``summary.png``.
        backend: "process" (local process pool) or "ray".
        workers: parallel runs (default: all cores; with Ray and an address: 2 x the
            number of tasks in flight is ``2 x workers``, default the cluster's CPUs).
        progress: ``progress(done, total, row)`` after each row written (done counts rows
            in the CSV, resumed ones included).
        ray_address: an existing Ray cluster (None: start a local instance).
        plots: write summary.png.

    Returns:
        :class:`CampaignResult`.
    """
    start = time.perf_counter()
    if backend not in BACKENDS:
        raise ParameterError(f"unknown backend {backend!r} (expected {', '.join(BACKENDS)})")
    if backend == "ray":
        _import_ray()
    if not isinstance(spec, CampaignSpec):
        spec = load_spec(spec)
    if workers is not None and workers < 1:
        raise ParameterError(f"workers must be >= 1, got {workers}")
    if workers is None:
        workers = os.cpu_count() or 1
        if backend == "ray" and ray_address is not None:
            ray = _import_ray()
            if ray.is_initialized():
                workers = int(ray.cluster_resources().get("CPU", workers))
    out_dir = Path(out) if out is not None else Path("runs") / spec.name
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out_dir}: {exc}") from None
    runs = spec.runs()
    columns = [*META_COLUMNS, *spec.swept_keys(), *RESULT_COLUMNS, *metric_columns(), "wall_time_s"]
    columns = list(dict.fromkeys(columns))
    (out_dir / "campaign.json").write_text(
        json.dumps(
            {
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
                "n_runs": len(runs),
            },
            indent=2,
            default=str,
        )
        + "\n"
    )
    sink = CsvSink(out_dir / CSV_NAME, columns)
    skipped = sum(r.run_id in sink.done for r in runs)
    todo = [
        _Job(r, spec.base.with_overrides(r.overrides)) for r in runs if r.run_id not in sink.done
    ]
    done_here = 0

    def on_row(row):
        nonlocal done_here
        sink.write(row)
        done_here += 1
        if progress is not None:
            progress(skipped + done_here, len(runs), row)

    try:
        if todo:
            if backend == "ray":
                _run_ray(todo, workers, on_row, ray_address)
            else:
                _run_process(todo, min(workers, len(todo)), on_row)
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


# --------------------------------------------------------------------------- summary


def _float(s: str) -> float:
    try:
        return float(s)
    except (TypeError, ValueError):
        return math.nan


def summarize(
    csv_path: str | os.PathLike,
    out_dir: str | os.PathLike,
    swept: Sequence[str] = (),
    plots: bool = True,
) -> tuple[Path, Path | None, dict]:
    """Write summary.json (and summary.png) from a campaign CSV.

    Returns:
        (summary.json path, summary.png path or None, status counts).
    """
    rows = read_rows(csv_path)
    out_dir = Path(out_dir)
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    variants = sorted({r["variant"] for r in rows})
    per_variant: dict[str, dict] = {}
    for v in variants:
        sel = [r for r in rows if r["variant"] == v and r["status"] == "completed"]
        stats = {}
        for m in SUMMARY_METRICS:
            vals = np.array([_float(r.get(m, "")) for r in sel])
            vals = vals[np.isfinite(vals)]
            if vals.size:
                stats[m] = {
                    "mean": float(vals.mean()),
                    "min": float(vals.min()),
                    "max": float(vals.max()),
                }
        per_variant[v] = {
            "runs": sum(r["variant"] == v for r in rows),
            "completed": len(sel),
            "metrics": stats,
        }
    summary = {"runs": len(rows), "status": counts, "variants": per_variant}
    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2) + "\n")
    numeric = [
        k
        for k in swept
        if rows
        and all(math.isfinite(_float(r.get(k, ""))) for r in rows)
        and len({r.get(k) for r in rows}) > 1
    ]
    plot_path = None
    if plots and rows:
        plot_path = _plot_summary(rows, numeric, variants, out_dir / "summary.png")
    return summary_path, plot_path, counts


def _plot_summary(rows, numeric, variants, path: Path) -> Path:
    from veloce_mj.plots import pyplot

    plt = pyplot()
    metrics = [
        m
        for m in ("rmse_cartesian_mm", "max_torque_nm", "J")
        if any(math.isfinite(_float(r.get(m, ""))) for r in rows)
    ]
    if not metrics:
        metrics = ["J"]
    cols = numeric[:4] or ["variant"]
    fig, axes = plt.subplots(
        len(metrics), len(cols), figsize=(4.2 * len(cols), 2.8 * len(metrics)), squeeze=False
    )
    for i, m in enumerate(metrics):
        for j, key in enumerate(cols):
            ax = axes[i][j]
            for c, v in enumerate(variants):
                sel = [r for r in rows if r["variant"] == v and r["status"] == "completed"]
                y = [_float(r.get(m, "")) for r in sel]
                x = (
                    [_float(r[key]) for r in sel]
                    if key != "variant"
                    else [c + 0.1 * ((k % 5) - 2) for k in range(len(sel))]
                )
                ax.plot(x, y, "o", ms=4, alpha=0.7, color=f"C{c % 10}", label=v)
                bad = [r for r in rows if r["variant"] == v and r["status"] != "completed"]
                if bad and key != "variant":
                    ax.plot(
                        [_float(r[key]) for r in bad],
                        [np.nanmax(y) if y else 0.0] * len(bad),
                        "x",
                        color="C3",
                        label=f"{v} (not completed)",
                    )
            if key == "variant":
                ax.set_xticks(range(len(variants)), variants)
            ax.set_xlabel(key)
            ax.set_ylabel(m)
            ax.grid(True, alpha=0.3)
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
