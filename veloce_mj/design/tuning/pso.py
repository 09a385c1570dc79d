"""Global-best particle swarm optimisation (thesis appendix 5, eqs 20-21; Table 5.1).

Update laws, for particle i at iteration t (eq 20, eq 21)::

    v_i <- w v_i + rho_1 c1 (pbest_i - x_i) + rho_2 c2 (gbest - x_i)
    x_i <- x_i + v_i

with Table 5.1's inertia w = 0.8, cognitive factor c1 = 1.6, social factor c2 = 1.4, a swarm
of 12 particles and 80 iterations (all configurable through :class:`PSOConfig`).

Choices where the thesis is silent:

* rho_1, rho_2 ("two random numbers ranging from 0 to 1") are drawn uniformly in [0, 1)
  independently per particle and per dimension (Kennedy & Eberhart's standard form).
* One iteration = evaluate the whole swarm (in parallel, see below), update the personal and
  global bests, record the global best cost, then move every particle (the swarm is
  updated "simultaneously", appendix 5.3). 80 iterations of 12 particles = 960 evaluations.
* Initial positions are uniform within the bounds, initial velocities uniform in
  ``[-v_max, v_max]``.
* Velocity clamp: each component is clipped to ``|v_d| <= v_max,d =
  velocity_clamp * (upper_d - lower_d)`` (default 0.5 of the search range) so that a
  particle cannot cross the whole box in one step.
* Bounds: positions are clipped to ``[lower_d, upper_d]``; a clipped component's velocity is
  set to 0 (an absorbing wall), so the particle does not keep pushing against the bound.
* Non-finite costs (a diverged simulation, NaN, inf, or an exception listed in the
  evaluator's ``catch``) are replaced by ``PSOConfig.penalty`` (default 1e12), a finite value
  above any real cost, so the particle is never a best but the search goes on.

Parallel evaluation: the optimiser only calls ``evaluate_batch(positions) -> costs`` with
all the particles of one iteration, shape ``(n_particles, dim)`` -> ``(n_particles,)``.
:class:`SerialEvaluator` runs a per-particle cost in this process; :class:`ProcessPoolEvaluator`
spreads it over a ``concurrent.futures`` process pool (the cost must be picklable: a
module-level function or an instance of a module-level class). Results keep the particle
order, so both give bitwise the same search for the same seed.

Determinism and resuming: the only randomness is one ``numpy.random.Generator`` (``seed``:
an int, a Generator, or None). After each iteration a JSON checkpoint holds the complete
state (positions, velocities, personal bests, global best, history, evaluation count, the
generator's bit-generator state, the configuration and bounds); :func:`resume` reloads it
and continues exactly where it stopped: 5 iterations + resume to 10 give bitwise the same
history and swarm as 10 iterations in one go. (JSON stores floats by their shortest
round-trip repr, so nothing is lost.)

Why implemented here rather than taken from a library: pyswarms, the usual Python PSO
package, has been unmaintained since 2021; the algorithm is about 40 lines; and owning it
gives exact control of seeding, batch-parallel evaluation, the divergence penalty and
checkpoint/resume, which the tuning of a simulation-in-the-loop cost needs. The maintained
alternative for derivative-free tuning is CMA-ES (the ``cma`` package), which a tuning front
end can offer behind the same ``evaluate_batch`` interface (``cma``'s ask/tell loop
evaluates one population at a time too).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from multiprocessing.context import BaseContext
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from veloce_mj.design.worker_pool import WorkerPool
from veloce_mj.errors import DivergenceError, ParameterError
from veloce_mj.files import write_atomic

CHECKPOINT_VERSION = 1

FloatArray = npt.NDArray[np.float64]
#: ``positions (n_particles, dim) -> costs (n_particles,)``.
EvaluateBatch = Callable[[FloatArray], npt.ArrayLike]
#: ``progress(iteration, best_cost)``, called after each iteration (1-based).
Progress = Callable[[int, float], None]
#: ``cost(position (dim,)) -> float``.
Cost = Callable[[FloatArray], float]
#: What ``seed`` may be: an int, a Generator (used and advanced in place), or None.
Seed = int | np.random.Generator | None


@dataclass(frozen=True)
class PSOConfig:
    """PSO settings; defaults from thesis Table 5.1.

    Attributes
    ----------
    n_particles : int
        Swarm size N (Table 5.1: 12).
    n_iterations : int
        Number of iterations n (Table 5.1: 80).
    inertia : float
        Inertia coefficient w (Table 5.1: 0.8).
    c1 : float
        Cognitive learning factor (Table 5.1: 1.6).
    c2 : float
        Social learning factor (Table 5.1: 1.4).
    velocity_clamp : float
        v_max as a fraction of each dimension's bound width (assumption: 0.5).
    penalty : float
        Cost given to a non-finite evaluation (assumption: 1e12).
    """

    n_particles: int = 12
    n_iterations: int = 80
    inertia: float = 0.8
    c1: float = 1.6
    c2: float = 1.4
    velocity_clamp: float = 0.5
    penalty: float = 1e12

    def __post_init__(self) -> None:
        if int(self.n_particles) != self.n_particles or self.n_particles < 1:
            raise ParameterError(f"n_particles must be a positive integer, got {self.n_particles}")
        if int(self.n_iterations) != self.n_iterations or self.n_iterations < 0:
            raise ParameterError(
                f"n_iterations must be a non-negative integer, got {self.n_iterations}"
            )
        for name in ("inertia", "c1", "c2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ParameterError(f"{name} must be finite and >= 0, got {v}")
        if not (math.isfinite(self.velocity_clamp) and self.velocity_clamp > 0.0):
            raise ParameterError(f"velocity_clamp must be > 0, got {self.velocity_clamp}")
        if not (math.isfinite(self.penalty)):
            raise ParameterError(f"penalty must be finite, got {self.penalty}")


@dataclass(frozen=True)
class PSOResult:
    """Outcome of a PSO run.

    Attributes
    ----------
    best_position : FloatArray
        Global best position, shape (dim,).
    best_cost : float
        Its cost.
    history : FloatArray
        Global best cost after each iteration, shape (n_iterations,).
    n_iterations : int
        Iterations done (including those before a resume).
    n_evaluations : int
        Cost evaluations done (n_particles per iteration).
    positions : FloatArray
        The swarm's positions after the last move, shape (n_particles, dim).
    velocities : FloatArray
        The swarm's velocities, shape (n_particles, dim).
    personal_best_positions : FloatArray
        Shape (n_particles, dim).
    personal_best_costs : FloatArray
        Shape (n_particles,).
    """

    best_position: FloatArray
    best_cost: float
    history: FloatArray
    n_iterations: int
    n_evaluations: int
    positions: FloatArray
    velocities: FloatArray
    personal_best_positions: FloatArray
    personal_best_costs: FloatArray


# --------------------------------------------------------------------------- evaluators


class _SafeCost:
    """Picklable wrapper: the cost of one position as a float, NaN on a caught exception."""

    def __init__(self, cost: Cost, catch: tuple[type[BaseException], ...]):
        self.cost = cost
        self.catch = tuple(catch)

    def __call__(self, x: FloatArray) -> float:
        try:
            return float(self.cost(x))
        except self.catch:
            return math.nan


class SerialEvaluator:
    """Evaluate the particles one after the other in this process.

    Parameters
    ----------
    cost : Cost
        ``cost(position (dim,)) -> float``.
    catch : tuple[type[BaseException], ...], optional
        Exception types counted as a diverged run (cost NaN, then the penalty).
    """

    def __init__(
        self,
        cost: Cost,
        catch: tuple[type[BaseException], ...] = (DivergenceError, FloatingPointError),
    ):
        self._safe = _SafeCost(cost, catch)

    def __call__(self, positions: npt.ArrayLike) -> FloatArray:
        return np.array([self._safe(x) for x in np.asarray(positions, dtype=float)], dtype=float)


class ProcessPoolEvaluator:
    """Evaluate the particles of one iteration in parallel on a process pool.

    The pool (:class:`~veloce_mj.design.worker_pool.WorkerPool`) starts at the first call
    and lives until :meth:`close` (or the end of a ``with`` block), so worker start-up and
    imports are paid once per search.

    Parameters
    ----------
    cost : Cost
        Picklable ``cost(position (dim,)) -> float``.
    max_workers : int or None, optional
        Worker processes (default: ``os.cpu_count()``).
    catch : tuple[type[BaseException], ...], optional
        Exception types counted as a diverged run (cost NaN, then the penalty).
    mp_context : BaseContext or None, optional
        A ``multiprocessing`` context (default: the platform's).
    """

    def __init__(
        self,
        cost: Cost,
        max_workers: int | None = None,
        *,
        catch: tuple[type[BaseException], ...] = (DivergenceError, FloatingPointError),
        mp_context: BaseContext | None = None,
    ):
        self._pool = WorkerPool(max_workers, mp_context)
        self._safe = _SafeCost(cost, catch)

    def __call__(self, positions: npt.ArrayLike) -> FloatArray:
        rows = list(np.asarray(positions, dtype=float))
        return np.array(self._pool.map(self._safe, rows), dtype=float)

    def close(self) -> None:
        """Shut the worker processes down (a later call starts them again)."""
        self._pool.close()

    def __enter__(self) -> ProcessPoolEvaluator:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


# --------------------------------------------------------------------------- state


@dataclass
class _Swarm:
    config: PSOConfig
    lower: FloatArray
    upper: FloatArray
    rng: np.random.Generator
    x: FloatArray
    v: FloatArray
    pbest: FloatArray
    pbest_cost: FloatArray
    gbest: FloatArray
    gbest_cost: float
    iteration: int = 0
    n_evaluations: int = 0
    history: list[float] = field(default_factory=list)

    @property
    def vmax(self) -> FloatArray:
        return self.config.velocity_clamp * (self.upper - self.lower)

    def to_json(self) -> dict[str, Any]:
        return {
            "version": CHECKPOINT_VERSION,
            "config": asdict(self.config),
            "lower": self.lower.tolist(),
            "upper": self.upper.tolist(),
            "rng_state": self.rng.bit_generator.state,
            "positions": self.x.tolist(),
            "velocities": self.v.tolist(),
            "personal_best_positions": self.pbest.tolist(),
            "personal_best_costs": self.pbest_cost.tolist(),
            "best_position": self.gbest.tolist(),
            "best_cost": self.gbest_cost,
            "iteration": self.iteration,
            "n_evaluations": self.n_evaluations,
            "history": list(self.history),
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> _Swarm:
        if d.get("version") != CHECKPOINT_VERSION:
            raise ParameterError(f"unsupported PSO checkpoint version {d.get('version')!r}")
        state = d["rng_state"]
        bit_gen_cls = getattr(np.random, state["bit_generator"], None)
        if bit_gen_cls is None:
            raise ParameterError(f"unknown bit generator {state['bit_generator']!r}")
        bit_gen = bit_gen_cls()
        bit_gen.state = state
        arr = np.asarray
        return cls(
            config=PSOConfig(**d["config"]),
            lower=arr(d["lower"], dtype=float),
            upper=arr(d["upper"], dtype=float),
            rng=np.random.Generator(bit_gen),
            x=arr(d["positions"], dtype=float),
            v=arr(d["velocities"], dtype=float),
            pbest=arr(d["personal_best_positions"], dtype=float),
            pbest_cost=arr(d["personal_best_costs"], dtype=float),
            gbest=arr(d["best_position"], dtype=float),
            gbest_cost=float(d["best_cost"]),
            iteration=int(d["iteration"]),
            n_evaluations=int(d["n_evaluations"]),
            history=[float(h) for h in d["history"]],
        )

    def result(self) -> PSOResult:
        return PSOResult(
            best_position=self.gbest.copy(),
            best_cost=float(self.gbest_cost),
            history=np.array(self.history, dtype=float),
            n_iterations=self.iteration,
            n_evaluations=self.n_evaluations,
            positions=self.x.copy(),
            velocities=self.v.copy(),
            personal_best_positions=self.pbest.copy(),
            personal_best_costs=self.pbest_cost.copy(),
        )


def box_bounds(bounds: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(lower, upper), each of shape (dim,), from ``[(lower, upper), ...]`` of shape (dim, 2).

    Raises
    ------
    ParameterError
        Wrong shape, a non-finite bound, or lower >= upper.
    """
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ParameterError(
            f"bounds must have shape (dim, 2) = [(lower, upper), ...], got {b.shape}"
        )
    lower, upper = b[:, 0].copy(), b[:, 1].copy()
    if not (np.all(np.isfinite(b)) and np.all(lower < upper)):
        raise ParameterError("each bound must be finite with lower < upper")
    return lower, upper


def _rng(seed: Seed) -> np.random.Generator:
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(seed)


def _write_checkpoint(path: Path, swarm: _Swarm) -> None:
    write_atomic(path, json.dumps(swarm.to_json()).encode(), "PSO checkpoint")


def _evaluate(swarm: _Swarm, evaluate_batch: EvaluateBatch) -> FloatArray:
    costs = np.asarray(evaluate_batch(swarm.x.copy()), dtype=float).reshape(-1)
    if costs.shape != (swarm.config.n_particles,):
        raise ParameterError(
            f"evaluate_batch returned {costs.shape[0]} costs for {swarm.config.n_particles} "
            "particles"
        )
    return np.where(np.isfinite(costs), costs, swarm.config.penalty)


def _iterate(swarm: _Swarm, evaluate_batch: EvaluateBatch) -> None:
    """One iteration: evaluate, update the bests, record, move (eqs 20-21)."""
    cfg = swarm.config
    costs = _evaluate(swarm, evaluate_batch)
    swarm.n_evaluations += costs.size
    better = costs < swarm.pbest_cost
    swarm.pbest[better] = swarm.x[better]
    swarm.pbest_cost[better] = costs[better]
    j = int(np.argmin(swarm.pbest_cost))
    if swarm.pbest_cost[j] < swarm.gbest_cost:
        swarm.gbest = swarm.pbest[j].copy()
        swarm.gbest_cost = float(swarm.pbest_cost[j])
    swarm.history.append(swarm.gbest_cost)
    shape = swarm.x.shape
    r1 = swarm.rng.random(shape)
    r2 = swarm.rng.random(shape)
    v = (
        cfg.inertia * swarm.v
        + cfg.c1 * r1 * (swarm.pbest - swarm.x)
        + cfg.c2 * r2 * (swarm.gbest - swarm.x)
    )
    vmax = swarm.vmax
    v = np.clip(v, -vmax, vmax)
    x = swarm.x + v
    clipped = (x < swarm.lower) | (x > swarm.upper)
    swarm.x = np.clip(x, swarm.lower, swarm.upper)
    swarm.v = np.where(clipped, 0.0, v)
    swarm.iteration += 1


def _run(
    swarm: _Swarm,
    evaluate_batch: EvaluateBatch,
    n_iterations: int,
    progress: Progress | None,
    checkpoint: Path | None,
) -> PSOResult:
    while swarm.iteration < n_iterations:
        _iterate(swarm, evaluate_batch)
        if checkpoint is not None:
            _write_checkpoint(checkpoint, swarm)
        if progress is not None:
            progress(swarm.iteration, swarm.gbest_cost)
    return swarm.result()


def minimize(
    evaluate_batch: EvaluateBatch,
    bounds: Sequence[Sequence[float]],
    *,
    config: PSOConfig | None = None,
    seed: Seed = None,
    progress: Progress | None = None,
    checkpoint: str | os.PathLike[str] | None = None,
) -> PSOResult:
    """Minimise a cost over a box with global-best PSO.

    Parameters
    ----------
    evaluate_batch : EvaluateBatch
        ``positions (n_particles, dim) -> costs (n_particles,)``, e.g. a :class:`SerialEvaluator` or
        :class:`ProcessPoolEvaluator`.
    bounds : Sequence[Sequence[float]]
        ``[(lower, upper), ...]`` per dimension, shape (dim, 2).
    config : PSOConfig or None, optional
        PSO settings (default: Table 5.1).
    seed : Seed, optional
        Int, ``numpy.random.Generator`` (used and advanced in place) or None.
    progress : Progress or None, optional
        Called as ``progress(iteration, best_cost)`` after each iteration (1-based iteration count).
    checkpoint : str or os.PathLike[str] or None, optional
        JSON file rewritten (atomically) after each iteration; pass it to :func:`resume` to
        continue.

    Returns
    -------
    PSOResult
        :class:`PSOResult`.
    """
    cfg = config if config is not None else PSOConfig()
    lower, upper = box_bounds(bounds)
    rng = _rng(seed)
    shape = (cfg.n_particles, lower.size)
    x = lower + (upper - lower) * rng.random(shape)
    vmax = cfg.velocity_clamp * (upper - lower)
    v = vmax * (2.0 * rng.random(shape) - 1.0)
    swarm = _Swarm(
        config=cfg,
        lower=lower,
        upper=upper,
        rng=rng,
        x=x,
        v=v,
        pbest=x.copy(),
        pbest_cost=np.full(cfg.n_particles, np.inf),
        gbest=x[0].copy(),
        gbest_cost=math.inf,
    )
    path = Path(checkpoint) if checkpoint is not None else None
    return _run(swarm, evaluate_batch, cfg.n_iterations, progress, path)


def load_checkpoint(checkpoint: str | os.PathLike[str]) -> PSOResult:
    """The state stored in a checkpoint, as a :class:`PSOResult` (nothing is evaluated)."""
    return _load(Path(checkpoint)).result()


def _load(path: Path) -> _Swarm:
    try:
        data = json.loads(path.read_text())
    except OSError as exc:
        raise ParameterError(f"cannot read the PSO checkpoint {path}: {exc}") from exc
    except json.JSONDecodeError as exc:
        raise ParameterError(f"the PSO checkpoint {path} is not valid JSON: {exc}") from exc
    try:
        return _Swarm.from_json(data)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(f"the PSO checkpoint {path} is malformed: {exc}") from exc


def resume(
    checkpoint: str | os.PathLike[str],
    evaluate_batch: EvaluateBatch,
    *,
    n_iterations: int | None = None,
    progress: Progress | None = None,
) -> PSOResult:
    """Continue a search from its checkpoint, which keeps being updated after each iteration.

    Parameters
    ----------
    checkpoint : str or os.PathLike[str]
        The file written by :func:`minimize` (or an earlier :func:`resume`).
    evaluate_batch : EvaluateBatch
        As for :func:`minimize` (it must compute the same cost).
    n_iterations : int or None, optional
        The total number of iterations to reach, counting those already done (default: the
        ``n_iterations`` of the stored configuration). A target already reached returns the stored
        state without evaluating anything.
    progress : Progress or None, optional
        As for :func:`minimize`.
    """
    path = Path(checkpoint)
    swarm = _load(path)
    target = swarm.config.n_iterations if n_iterations is None else int(n_iterations)
    if target < 0:
        raise ParameterError(f"n_iterations must be >= 0, got {n_iterations}")
    return _run(swarm, evaluate_batch, target, progress, path)
