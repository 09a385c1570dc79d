"""CMA-ES (the ``cma`` package) behind the PSO's interface: same budget, evaluator, checkpoint.

The maintained alternative to :mod:`veloce_mj.design.tuning.pso` for derivative-free tuning
(optional extra ``veloce-mj[cma]``, imported only when used). The search runs in the unit
box (each bound mapped to [0, 1]) from its centre; population = ``PSOConfig.n_particles``
and one generation per iteration, so the evaluation budget equals the PSO's. Sampling draws
from one numpy Generator (:class:`Randn`), pickled with the strategy into the checkpoint
(:func:`veloce_mj.design.tuning.checkpoint.save_cma_state`), so a resumed search is bitwise the
search done in one go.
"""

from __future__ import annotations

import importlib
import math
import os
from dataclasses import asdict
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.design.tuning import pso
from veloce_mj.design.tuning.checkpoint import load_cma_state, save_cma_state
from veloce_mj.errors import ParameterError

FloatArray = npt.NDArray[np.float64]


class Randn:
    """Picklable ``randn(*shape)`` for cma backed by a numpy Generator (exact resume).

    Its pickled name (``veloce_mj.design.tuning.cma_search.Randn``) is part of the
    checkpoint format.

    Parameters
    ----------
    seed : int
        Seed of the Generator.
    """

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> FloatArray:
        return self.rng.standard_normal(shape)


def check_available() -> None:
    """Refuse ``--method cma`` before anything is written when the extra is missing.

    Raises
    ------
    ParameterError
        The ``cma`` package is not installed.
    """
    _cma_module()


def _cma_module() -> ModuleType:
    """The ``cma`` package, imported on first use (an optional extra)."""
    try:
        return importlib.import_module("cma")
    except ImportError:
        raise ParameterError(
            "--method cma needs the optional extra: pip install "
            "'veloce-mj[cma]' (the 'cma' package)"
        ) from None


def _cma_run(
    state: dict[str, Any],
    evaluate_batch: pso.EvaluateBatch,
    target: int,
    progress: pso.Progress | None,
    checkpoint: Path | None,
) -> pso.PSOResult:
    """Generations until ``state["iteration"] == target``, checkpointing after each."""
    es, lower, upper = state["es"], state["lower"], state["upper"]
    penalty = state["penalty"]
    while state["iteration"] < target:
        u = np.asarray(es.ask(), dtype=float)
        x = lower + (upper - lower) * np.clip(u, 0.0, 1.0)
        costs = np.asarray(evaluate_batch(x), dtype=float).reshape(-1)
        costs = np.where(np.isfinite(costs), costs, penalty)
        es.tell(list(u), costs.tolist())
        state["n_evaluations"] += costs.size
        j = int(np.argmin(costs))
        if costs[j] < state["best_cost"]:
            state["best_cost"], state["best_position"] = float(costs[j]), x[j].copy()
        state["history"].append(state["best_cost"])
        state["iteration"] += 1
        state["positions"] = x
        if checkpoint is not None:
            save_cma_state(checkpoint, state)
        if progress is not None:
            progress(state["iteration"], state["best_cost"])
    return _cma_result(state)


def _cma_result(state: dict[str, Any]) -> pso.PSOResult:
    x = np.asarray(state["positions"], dtype=float)
    return pso.PSOResult(
        best_position=np.asarray(state["best_position"], dtype=float).copy(),
        best_cost=float(state["best_cost"]),
        history=np.array(state["history"], dtype=float),
        n_iterations=int(state["iteration"]),
        n_evaluations=int(state["n_evaluations"]),
        positions=x,
        velocities=np.zeros_like(x),
        personal_best_positions=x,
        personal_best_costs=np.full(len(x), np.nan),
    )


def _options(popsize: int, seed_int: int) -> dict[str, Any]:
    """cma options: bounds of the unit box, the population, our sampler, no output, and no
    stopping criterion but the iteration budget."""
    return {
        "bounds": [0.0, 1.0],
        "popsize": popsize,
        "seed": seed_int,
        "randn": Randn(seed_int),
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "maxiter": 10**9,
        "tolfun": 0.0,
        "tolx": 0.0,
        "tolflatfitness": 10**9,
        "tolfunhist": 0.0,
        "tolstagnation": 10**9,
    }


def cma_minimize(
    evaluate_batch: pso.EvaluateBatch,
    bounds: npt.ArrayLike,
    *,
    config: pso.PSOConfig | None = None,
    seed: pso.Seed = None,
    progress: pso.Progress | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
    sigma0: float = 0.3,
) -> pso.PSOResult:
    """CMA-ES (``cma`` package) with the PSO interface: same budget, evaluator and checkpoint.

    The search runs in the unit box (each bound mapped to [0, 1]) from its centre with step
    ``sigma0`` (fraction of the box); population = ``config.n_particles`` and one generation
    per iteration, so the evaluation budget equals the PSO's. The checkpoint is a pickle of
    the CMA-ES state (written after each generation; load only files you wrote). The
    result is a :class:`~veloce_mj.design.tuning.pso.PSOResult` (velocities and personal bests are
    not defined for CMA-ES: zeros and NaN).

    Parameters
    ----------
    evaluate_batch : pso.EvaluateBatch
        ``positions (pop, dim) -> costs (pop,)``.
    bounds : array_like
        ``[(lower, upper), ...]``, shape (dim, 2), in the parameters' units.
    config : pso.PSOConfig or None, optional
        Budget (``n_particles``, ``n_iterations``) and ``penalty``; PSO's inertia/c1/c2
        are not used.
    seed : pso.Seed, optional
        Int, Generator or None.
    progress : pso.Progress or None, optional
        ``progress(iteration, best_cost)``.
    checkpoint : str or os.PathLike[str] or None, optional
        Pickle file rewritten after each generation.
    sigma0 : float, optional
        Initial step size, fraction of each bound's width.
    """
    cma = _cma_module()
    cfg = config if config is not None else pso.PSOConfig()
    lower, upper = pso.box_bounds(bounds)
    if cfg.n_particles < 2:
        raise ParameterError("CMA-ES needs a population of at least 2 (--particles)")
    seed_int = int(np.random.default_rng(seed).integers(1, 2**31 - 1))
    opts = _options(int(cfg.n_particles), seed_int)
    es = cma.CMAEvolutionStrategy(np.full(lower.size, 0.5), float(sigma0), opts)
    state: dict[str, Any] = {
        "method": "cma",
        "config": asdict(cfg),
        "lower": lower,
        "upper": upper,
        "es": es,
        "penalty": cfg.penalty,
        "iteration": 0,
        "n_evaluations": 0,
        "best_cost": math.inf,
        "best_position": lower + 0.5 * (upper - lower),
        "history": [],
        "positions": np.zeros((cfg.n_particles, lower.size)),
    }
    path = Path(checkpoint) if checkpoint is not None else None
    return _cma_run(state, evaluate_batch, cfg.n_iterations, progress, path)


def cma_resume(
    checkpoint: str | os.PathLike[str],
    evaluate_batch: pso.EvaluateBatch,
    *,
    n_iterations: int | None = None,
    progress: pso.Progress | None = None,
) -> pso.PSOResult:
    """Continue a :func:`cma_minimize` search from its checkpoint (same semantics as
    :func:`veloce_mj.design.tuning.pso.resume`: ``n_iterations`` is the total to reach)."""
    _cma_module()
    path = Path(checkpoint)
    state = load_cma_state(path)
    target = state["config"]["n_iterations"] if n_iterations is None else int(n_iterations)
    return _cma_run(state, evaluate_batch, target, progress, path)
