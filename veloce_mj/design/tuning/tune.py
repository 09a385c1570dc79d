"""Controller gain tuning: the ``veloce tune`` search of the parameters minimising J (eq 5.8).

:func:`tune` puts the pieces together:

* the objective, :class:`~veloce_mj.design.tuning.cost.ScenarioCost`: one closed-loop run of
  the scenario per evaluation, scored by :func:`~veloce_mj.design.scoring.run_cost` (J of
  thesis eq 5.8, or a finite penalty for a diverged run);
* the search: ``method="pso"`` is the global-best PSO of thesis appendix 5
  (:mod:`veloce_mj.design.tuning.pso`, Table 5.1 defaults: 12 particles, 80 iterations, inertia
  0.8, c1 1.6, c2 1.4), seeded and resumable from a checkpoint written after each
  iteration. PSO is implemented in this package rather than taken from a library because
  pyswarms, the usual Python PSO package, has been unmaintained since 2021, and the
  short algorithm gives exact control of seeding, batch-parallel evaluation, the
  divergence penalty and checkpoint/resume. ``method="cma"`` offers the maintained
  alternative, CMA-ES from the ``cma`` package (:mod:`veloce_mj.design.tuning.cma_search`,
  optional extra ``veloce-mj[cma]``), behind the same budget (population = particles, one
  generation per iteration), evaluator, checkpoint/resume and outputs;
* the evaluations run in this process (``workers=1``) or on a process pool
  (:class:`~veloce_mj.design.tuning.pso.ProcessPoolEvaluator`), each logged to a CSV
  (:mod:`veloce_mj.design.tuning.evaluation_log`);
* the checkpoint and its ``.meta.json`` sidecar (:mod:`veloce_mj.design.tuning.checkpoint`).

Outputs of :func:`tune` (folder ``out``): ``<name>_tuned.toml`` (the original scenario text,
its ``name`` suffixed ``_tuned``, with the tuned controller parameters written in and a header
comment giving J: :mod:`veloce_mj.design.tuning.tuned_scenario`), ``convergence.png`` (best J per
iteration and every evaluation: :mod:`veloce_mj.design.tuning.plots`), ``evaluations.csv``
(one row per evaluation), ``tune.json`` (summary) and the checkpoint.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from veloce_mj.control import controller as ctl
from veloce_mj.control.tunable import to_search
from veloce_mj.design.scenario_task import register_controllers, simulate_cached
from veloce_mj.design.scoring import (
    ALPHA1,
    ALPHA2,
    DIVERGED_PENALTY,
    run_cost,
    scenario_duration,
)
from veloce_mj.design.tuning import checkpoint as ckpt_files
from veloce_mj.design.tuning import pso
from veloce_mj.design.tuning.cma_search import cma_minimize, cma_resume
from veloce_mj.design.tuning.cost import ScenarioCost, checked_scales
from veloce_mj.design.tuning.evaluation_log import (
    EvaluationLog,
    read_evaluations,
    truncate_evaluations,
)
from veloce_mj.design.tuning.plots import plot_convergence
from veloce_mj.design.tuning.tuned_scenario import tuned_header, tuned_scenario_text
from veloce_mj.engine.scenario import Scenario, load
from veloce_mj.errors import DivergenceError, OutputError, ParameterError

METHODS = ("pso", "cma")

Progress = pso.Progress
#: Bounds as given: ``[(lo, hi), ...]`` per parameter, in the parameters' units.
Bounds = Sequence[Sequence[float]]


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    best : dict[str, float]
        Tuned parameter values {name: value}.
    best_cost : float
        Their J.
    initial_cost : float
        J with the starting values (``initial``).
    initial : dict[str, float]
        The scenario's own values {name: value} (the controller's defaults for a
        parameter the scenario does not set).
    history : list[float]
        Best J after each iteration.
    n_iterations : int
        Iterations done in total.
    n_evaluations : int
        Cost evaluations in total (the initial one not counted).
    scenario_path : Path
        The tuned scenario file.
    plot_path : Path
        The convergence plot.
    checkpoint : Path
        The checkpoint file.
    wall_time_s : float
        Wall time of this call, s.
    method : str
        "pso" or "cma".
    verified_cost : float or None
        J of the written tuned scenario run as it is (``verify=True``), else None.
    """

    best: dict[str, float]
    best_cost: float
    initial_cost: float
    initial: dict[str, float]
    history: list[float]
    n_iterations: int
    n_evaluations: int
    scenario_path: Path
    plot_path: Path
    checkpoint: Path
    wall_time_s: float
    method: str
    verified_cost: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready fields (paths as strings)."""
        d = asdict(self)
        for k in ("scenario_path", "plot_path", "checkpoint"):
            d[k] = str(d[k])
        return d


@dataclass(frozen=True)
class _Problem:
    """What is tuned: the parameters, their bounds and the evaluation settings."""

    params: list[str]
    bounds: list[tuple[float, ...]]
    duration: float | None
    overrides: dict[str, Any]
    scales: tuple[str, ...]

    def search_bounds(self) -> list[tuple[float, float]]:
        """The bounds on the search scales (log10 of a log-scale parameter's)."""
        return [
            (to_search(lo, sc), to_search(hi, sc))
            for (lo, hi), sc in zip(self.bounds, self.scales, strict=True)
        ]


def _starting_values(scenario: Scenario, names: Sequence[str]) -> dict[str, float]:
    """The scenario's values of the tuned parameters (else the controller's defaults).

    Raises
    ------
    ParameterError
        A parameter without a scalar value (only scalars can be tuned).
    """
    register_controllers()
    c = scenario["controller"]
    cls = ctl.REGISTRY.get(c["name"])
    defaults = dict(cls.PARAMETERS) if cls is not None else {}
    out = {}
    for n in names:
        v = c["params"].get(n, defaults.get(n))
        try:
            out[n] = float(v)
        except (TypeError, ValueError):
            raise ParameterError(
                f"controller parameter {n!r} of {c['name']!r} has no scalar "
                f"starting value ({v!r}); only scalar parameters can be "
                "tuned"
            ) from None
    return out


def _scenario_digest(scenario: Scenario) -> str:
    """sha256 (hex) of the scenario file's text: what a resume must be tuning still."""
    return hashlib.sha256((scenario.text or "").encode("utf-8", "surrogatepass")).hexdigest()


def _check_same_scenario(meta: Mapping[str, Any], meta_file: Path, base: Scenario) -> None:
    """Refuse a resume of another scenario's checkpoint (another file, or the same file
    edited since: its text's digest; a sidecar without one is compared by path).

    Raises
    ------
    ParameterError
        The checkpoint was made for another scenario.
    """
    if "scenario_sha256" in meta:
        same = meta["scenario_sha256"] == _scenario_digest(base)
    else:
        same = meta.get("scenario") == str(Path(base.path or "").resolve())
    if not same:
        raise ParameterError(
            f"--resume: the checkpoint was made for another scenario ({meta.get('scenario')}, "
            f"{meta_file}), not {base.path} as it is now: start afresh, or resume that one"
        )


def _resumed_problem(
    meta: Mapping[str, Any],
    meta_file: Path,
    params: Sequence[str] | None,
    bounds: Bounds | None,
    duration: float | None,
    overrides: Mapping[str, Any] | None,
    alpha1: float,
    alpha2: float,
    scales: Sequence[str] | None,
) -> tuple[Sequence[str], Bounds, float | None, Mapping[str, Any], Sequence[str]]:
    """The settings of a resume: those not given come from the sidecar, and those given
    must equal the sidecar's.

    Raises
    ------
    ParameterError
        A setting that differs from the checkpoint's.
    """
    params = meta["params"] if params is None else params
    bounds = [tuple(b) for b in meta["bounds"]] if bounds is None else bounds
    duration = meta["duration"] if duration is None else duration
    overrides = meta.get("overrides", {}) if overrides is None else overrides
    # a sidecar from before a setting existed holds its default
    stored = {"overrides": {}, "scales": ["linear"] * len(params), **meta}
    scales = stored["scales"] if scales is None else scales
    mine = {
        "params": list(params),
        "bounds": [list(map(float, b)) for b in bounds],
        "duration": duration,
        "overrides": dict(overrides),
        "alpha1": alpha1,
        "alpha2": alpha2,
        "scales": list(scales),
    }
    mismatch = [k for k, value in mine.items() if stored.get(k) != value]
    if mismatch:
        raise ParameterError(
            f"--resume: {', '.join(mismatch)} differ from the checkpoint's ({meta_file})"
        )
    return params, bounds, duration, overrides, scales


def declared_problem(scenario: Scenario) -> tuple[list[str], Bounds, list[str]]:
    """(names, bounds, scales) of the tunable parameters the scenario's controller declares
    (``TUNABLE``, :mod:`veloce_mj.control.tunable`).

    Raises
    ------
    ParameterError
        The controller declares none.
    """
    register_controllers()
    name = scenario["controller"]["name"]
    cls = ctl.REGISTRY.get(name)
    declared = dict(cls.TUNABLE) if cls is not None else {}
    if not declared:
        raise ParameterError(
            f"controller {name!r} declares no tunable parameters: give params and bounds"
        )
    return (
        list(declared),
        [(t.lo, t.hi) for t in declared.values()],
        [t.scale for t in declared.values()],
    )


def _problem(
    params: Sequence[str] | None,
    bounds: Bounds | None,
    duration: float | None,
    overrides: Mapping[str, Any] | None,
    scales: Sequence[str] | None,
) -> _Problem:
    """The tuned parameters, their bounds and scales, checked to pair up (a log scale needs
    lo > 0)."""
    if params is None or bounds is None:
        raise ParameterError("params and bounds are required (except on --resume)")
    names = list(params)
    box = [tuple(float(v) for v in b) for b in bounds]
    if len(box) != len(names):
        raise ParameterError(f"{len(names)} parameters ({', '.join(names)}) but {len(box)} bounds")
    scale = checked_scales(scales, len(names))
    for n, (lo, _hi), sc in zip(names, box, scale, strict=True):
        if sc == "log" and not lo > 0:
            raise ParameterError(f"{n}: a log scale needs bounds above 0, got lo = {lo:g}")
    return _Problem(names, box, duration, dict(overrides or {}), scale)


def _checked_cost(
    base: Scenario, problem: _Problem, alpha1: float, alpha2: float, penalty: float
) -> ScenarioCost:
    """The objective, its controller built at the corners and centre of the box first, so
    an unknown name or a rejected value fails before any run."""
    lower, upper = pso.box_bounds(problem.search_bounds())
    cost = ScenarioCost(
        base,
        problem.params,
        duration=problem.duration,
        overrides=problem.overrides,
        alpha1=alpha1,
        alpha2=alpha2,
        penalty=penalty,
        scales=problem.scales,
    )
    for x in (lower, upper, 0.5 * (lower + upper)):
        cost.check(x)
    return cost


def _make_output_folder(out_dir: Path) -> None:
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out_dir}: {exc}") from None


def _evaluator(
    cost: ScenarioCost, workers: int | None
) -> pso.SerialEvaluator | pso.ProcessPoolEvaluator:
    """This process for ``workers == 1``, else a process pool; a diverged or rejected run
    costs the penalty, it does not stop the search."""
    catch = (DivergenceError, FloatingPointError, ParameterError)
    if workers == 1:
        return pso.SerialEvaluator(cost, catch=catch)
    return pso.ProcessPoolEvaluator(cost, workers, catch=catch)


def _search(
    method: str,
    batch: EvaluationLog,
    bounds: Bounds,
    ckpt: Path,
    *,
    resume: bool,
    config: pso.PSOConfig | None,
    seed: int | None,
    n_iterations: int | None,
    progress: Progress | None,
) -> pso.PSOResult:
    """Run (or resume) the search of ``method`` with the checkpoint ``ckpt``."""
    if method == "pso":
        if resume:
            return pso.resume(ckpt, batch, n_iterations=n_iterations, progress=progress)
        return pso.minimize(
            batch, bounds, config=config, seed=seed, progress=progress, checkpoint=ckpt
        )
    if resume:
        return cma_resume(ckpt, batch, n_iterations=n_iterations, progress=progress)
    return cma_minimize(batch, bounds, config=config, seed=seed, progress=progress, checkpoint=ckpt)


def _write_tuned(base: Scenario, out_dir: Path, values: Mapping[str, float], header: str) -> Path:
    """Write ``<name>_tuned.toml`` and check that it loads as a scenario."""
    path = out_dir / f"{base.name}_tuned.toml"
    try:
        path.write_text(tuned_scenario_text(base.text, values, header=header))
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc}") from None
    load(path)  # the tuned file must be a valid scenario
    return path


def tune(
    scenario_path: str | os.PathLike[str],
    params: Sequence[str] | None = None,
    bounds: Bounds | None = None,
    config: pso.PSOConfig | None = None,
    seed: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    *,
    out: str | os.PathLike[str] | None = None,
    duration: float | None = None,
    resume: bool = False,
    n_iterations: int | None = None,
    method: str = "pso",
    overrides: Mapping[str, Any] | None = None,
    verify: bool = False,
    alpha1: float = ALPHA1,
    alpha2: float = ALPHA2,
    penalty: float = DIVERGED_PENALTY,
    scales: Sequence[str] | None = None,
) -> TuneResult:
    """Tune controller parameters of a scenario by minimising J (eq 5.8).

    Parameters
    ----------
    scenario_path : str or os.PathLike[str]
        The scenario TOML file.
    params : Sequence[str] or None, optional
        Controller parameter names (e.g. ``["kp", "kd", "gamma1", "gamma2"]``); on resume
        None takes them from the checkpoint's metadata; None with ``bounds`` None (not on
        resume): the parameters the controller declares tunable, with their ranges and
        scales (:func:`declared_problem`).
    bounds : Bounds or None, optional
        ``[(lo, hi), ...]`` per parameter (same units as the parameters); on resume None
        takes them from the checkpoint's metadata.
    config : pso.PSOConfig or None, optional
        PSO settings (default: Table 5.1); for CMA-ES only the budget and penalty.
        Ignored on resume except through ``n_iterations``.
    seed : int or None, optional
        Seed of the search (int) or None.
    checkpoint : str or os.PathLike[str] or None, optional
        Checkpoint file (default ``out/checkpoint.json``, ``.pkl`` for CMA-ES), rewritten
        after each iteration, with a ``.meta.json`` sidecar (scenario, parameters,
        bounds, duration, weights).
    workers : int or None, optional
        Worker processes (None: all cores; 1: evaluate in this process).
    progress : Progress or None, optional
        ``progress(iteration, best_cost)`` after each iteration.
    out : str or os.PathLike[str] or None, optional
        Output folder (default ``runs/<scenario name>_tune``).
    duration : float or None, optional
        Simulated time per evaluation, s (None: the scenario's). The tuned file keeps the
        scenario's own duration.
    resume : bool, optional
        Continue from ``checkpoint`` instead of starting afresh.
    n_iterations : int or None, optional
        On resume, the total number of iterations to reach (default: the checkpoint's
        configuration).
    method : str, optional
        "pso" (thesis appendix 5) or "cma" (CMA-ES, needs ``veloce-mj[cma]``).
    overrides : Mapping[str, Any] or None, optional
        Scenario overrides for the evaluations only (dotted keys), e.g. a coarser
        ``simulation.control_period``; the tuned file keeps the scenario's own settings.
    verify : bool, optional
        After the search, simulate the written tuned scenario as it is (its own duration
        and settings) and report its J as ``verified_cost``.
    alpha1, alpha2 : float, optional
        Eq 5.8 weights.
    penalty : float, optional
        Base of the divergence penalty.
    scales : Sequence[str] or None, optional
        ``"linear"`` or ``"log"`` per parameter: the scale the search moves on (log: on
        log10 of the value, for gains spanning decades); None: linear (on resume: the
        checkpoint's).

    Returns
    -------
    TuneResult
        The tuned values, their J, and the output files.

    Raises
    ------
    ScenarioError
        Bad scenario, unknown controller parameter.
    ParameterError
        Bad bounds or settings, or a resume that does not match its checkpoint.
    """
    start = time.perf_counter()
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r} (expected one of {', '.join(METHODS)})")
    base = load(Path(scenario_path))
    out_dir = Path(out) if out is not None else Path("runs") / f"{base.name}_tune"
    ckpt = (
        Path(checkpoint)
        if checkpoint is not None
        else ckpt_files.default_checkpoint(out_dir, method)
    )
    meta: dict[str, Any] | None = None
    if resume:
        meta = ckpt_files.read_meta(ckpt, method)
        _check_same_scenario(meta, ckpt_files.meta_path(ckpt), base)
        params, bounds, duration, overrides, scales = _resumed_problem(
            meta,
            ckpt_files.meta_path(ckpt),
            params,
            bounds,
            duration,
            overrides,
            alpha1,
            alpha2,
            scales,
        )
    elif params is None and bounds is None:
        params, bounds, declared_scales = declared_problem(base)
        scales = declared_scales if scales is None else scales
    problem = _problem(params, bounds, duration, overrides, scales)
    cost = _checked_cost(base, problem, alpha1, alpha2, penalty)
    initial = _starting_values(cost.scenario, problem.params)
    _make_output_folder(out_dir)
    eval_csv = out_dir / "evaluations.csv"
    if meta is not None and "initial_cost" in meta:
        initial_cost = float(meta["initial_cost"])
    else:
        initial_cost = cost(cost.position(initial))
    if meta is None:
        eval_csv.unlink(missing_ok=True)
        meta = {
            "method": method,
            "scenario": str(Path(base.path or scenario_path).resolve()),
            "scenario_sha256": _scenario_digest(base),
            "params": problem.params,
            "bounds": [list(b) for b in problem.bounds],
            "scales": list(problem.scales),
            "duration": problem.duration,
            "overrides": problem.overrides,
            "alpha1": alpha1,
            "alpha2": alpha2,
            "seed": seed,
            "initial": initial,
            "initial_cost": initial_cost,
        }
        ckpt_files.write_meta(ckpt, meta)
    done = 0
    if resume:
        done = ckpt_files.iterations_done(ckpt, method)
        truncate_evaluations(eval_csv, done)
    evaluator = _evaluator(cost, workers)
    try:
        result = _search(
            method,
            EvaluationLog(evaluator, eval_csv, problem.params, done, cost.values),
            problem.search_bounds(),
            ckpt,
            resume=resume,
            config=config,
            seed=seed,
            n_iterations=n_iterations,
            progress=progress,
        )
    finally:
        if isinstance(evaluator, pso.ProcessPoolEvaluator):
            evaluator.close()  # the worker processes end with the search
    best_values, best_cost = cost.values(result.best_position), float(result.best_cost)
    dur = scenario_duration(cost.scenario)
    header = tuned_header(
        method=method,
        n_evaluations=result.n_evaluations,
        seed=meta.get("seed"),
        source=Path(scenario_path),
        alpha1=alpha1,
        alpha2=alpha2,
        duration=dur,
        overrides=problem.overrides,
        best=best_values,
        best_cost=best_cost,
        initial_cost=initial_cost,
    )
    scen_path = _write_tuned(base, out_dir, best_values, header)
    verified = None
    if verify:
        verified = run_cost(simulate_cached(load(scen_path)), alpha1, alpha2, penalty)
    plot = plot_convergence(
        result.history.tolist(),
        out_dir / "convergence.png",
        evaluations=read_evaluations(eval_csv),
        initial=initial_cost,
        title=f"{base.name}: {method.upper()} on {', '.join(problem.params)}",
    )
    res = TuneResult(
        best=best_values,
        best_cost=best_cost,
        initial_cost=initial_cost,
        initial=initial,
        history=[float(h) for h in result.history],
        n_iterations=result.n_iterations,
        n_evaluations=result.n_evaluations,
        scenario_path=scen_path,
        plot_path=plot,
        checkpoint=ckpt,
        wall_time_s=time.perf_counter() - start,
        method=method,
        verified_cost=verified,
    )
    summary = {
        **res.to_dict(),
        "params": problem.params,
        "bounds": [list(b) for b in problem.bounds],
        "scales": list(problem.scales),
        "duration_s": dur,
        "overrides": problem.overrides,
        "alpha1": alpha1,
        "alpha2": alpha2,
        "seed": meta.get("seed"),
        "improved": best_cost < initial_cost,
    }
    (out_dir / "tune.json").write_text(json.dumps(summary, indent=2) + "\n")
    return res


__all__ = [
    "ScenarioCost",
    "TuneResult",
    "register_controllers",
    "tune",
]
