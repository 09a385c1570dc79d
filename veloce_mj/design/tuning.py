"""Controller gain tuning: the cost of a scenario with given gains and the ``veloce tune`` search.

Cost (thesis eq 5.8)::

    J = int_0^T (alpha1 |e(t)| + alpha2 |Gamma(t)|) dt,   alpha1 = 1, alpha2 = 0.02

computed by :func:`veloce_mj.metrics.pso_cost` over the whole simulated run: ``e = q_d - q``
are the four actuated-joint tracking errors in rad, ``Gamma`` the four applied (saturated)
joint torques in N m, and ``|.|`` is the **Euclidean norm over the four joints** at each
instant (``|e(t)| = sqrt(sum_i e_i(t)^2)``, the same for the torque; the definition and its
rationale are in the :mod:`veloce_mj.metrics` module docstring). J mixes rad s and N m s; with
these units the torque term (mostly the gravity-holding torque, which no gain changes)
dominates, as the thesis' weights taken literally give.

One evaluation = one closed-loop MuJoCo run of the scenario with the controller parameters
overridden (``controller.params.<name> = value``) and, optionally, a shorter duration.

* A **diverged** run (NaN, loop gap, MuJoCo warning; ``SimulationResult.status ==
  "diverged"``) costs the finite penalty ``penalty * (2 - f)``, f = the fraction of the
  duration simulated before the divergence, so ``J_div`` lies in [penalty, 2 penalty]
  (default penalty 1e6, far above any completed run: even 127 N m on every joint for 10.5 s
  gives J < 60): a particle never becomes a best by diverging, and one that diverges later
  ranks better than one that diverges at once, which steers the swarm away from instability.
* The costs are picklable module-level objects, so :class:`~veloce_mj.design.pso.
  ProcessPoolEvaluator` can ship them to worker processes. The workers register the
  controllers themselves (:func:`register_controllers`).
* **Feed-forward cache.** Model-based feed-forward (``needs_feedforward`` controllers, e.g.
  PD-FF) is the same for every particle: same trajectory, same nominal model. A run spends
  about half its time computing it (0.86 of 1.6 s for the 10.5 s PD-FF run); the engine
  memoizes it per process (:func:`veloce_mj.simulation.cached_feedforward`), so each worker
  computes it once; the result is bitwise the same as an uncached run (tested).

Search: ``method="pso"`` is the global-best PSO of thesis appendix 5 (:mod:`veloce_mj.design.
pso`, Table 5.1 defaults: 12 particles, 80 iterations, inertia 0.8, c1 1.6, c2 1.4), seeded
and resumable from a checkpoint written after each iteration. PSO is implemented in this
package rather than taken from a library because pyswarms, the usual Python PSO package, has
been unmaintained since 2021, and the ~40-line algorithm gives exact control of seeding,
batch-parallel evaluation, the divergence penalty and checkpoint/resume. ``method="cma"``
offers the maintained alternative, CMA-ES from the ``cma`` package (optional extra
``veloce-mj[cma]``), behind the same command, budget (population = particles, one generation
per iteration), evaluator, checkpoint/resume and outputs.

Outputs of :func:`tune` (folder ``out``): ``<name>_tuned.toml`` (the original scenario text,
its ``name`` suffixed ``_tuned``, with the tuned controller parameters written in and a header
comment giving J), ``convergence.png`` (best J per iteration and every evaluation),
``evaluations.csv`` (one row per evaluation), ``tune.json`` (summary) and the checkpoint.
"""

from __future__ import annotations

import copy
import csv
import json
import math
import os
import pickle
import re
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from veloce_mj import controller as ctl
from veloce_mj.design import pso
from veloce_mj.errors import DivergenceError, OutputError, ParameterError
from veloce_mj.scenario import Scenario, load

#: Base of the cost of a diverged run: J_div = DIVERGED_PENALTY * (2 - completed fraction).
DIVERGED_PENALTY = 1.0e6
#: Thesis eq 5.8 weights.
ALPHA1 = 1.0
ALPHA2 = 0.02
METHODS = ("pso", "cma")

Progress = Callable[[int, float], None]


def register_controllers() -> None:
    """Register the controllers in this process (worker processes need it too).

    Loads the ``veloce_mj.controllers`` entry points (and ``$VELOCE_PLUGINS``); the core
    never imports the plug-in package itself.
    """
    ctl.load_plugins()


def simulate_cached(scenario: Scenario, cache_feedforward: bool = True):
    """:func:`veloce_mj.simulation.simulate` in a worker: registers the controllers first.

    The engine memoizes the feed-forward per process
    (:func:`veloce_mj.simulation.cached_feedforward`); ``cache_feedforward=False`` empties
    that cache first, to check that caching changes nothing.

    Returns:
        The :class:`~veloce_mj.simulation.SimulationResult`.
    """
    from veloce_mj.simulation import clear_feedforward_cache, simulate

    register_controllers()
    if not cache_feedforward:
        clear_feedforward_cache()
    return simulate(scenario)


# --------------------------------------------------------------------------- cost


def run_cost(
    result,
    alpha1: float = ALPHA1,
    alpha2: float = ALPHA2,
    penalty: float = DIVERGED_PENALTY,
    window=None,
) -> float:
    """J (eq 5.8) of a finished run, or the divergence penalty.

    Args:
        result: a :class:`~veloce_mj.simulation.SimulationResult`.
        alpha1: weight of the joint error norm, 1/(rad s) implied (thesis: 1).
        alpha2: weight of the torque norm, 1/(N m s) implied (thesis: 0.02).
        penalty: base of the divergence penalty, ``J_div = penalty (2 - f)``.
        window: (t1, t2) s to integrate over, or None for the whole run.

    Returns:
        J (dimensionless sum of the weighted rad s and N m s terms).

    Raises:
        KeyboardInterrupt: the run was interrupted (not a cost: the search must stop).
    """
    from veloce_mj.metrics import pso_cost

    if result.status == "interrupted":
        raise KeyboardInterrupt
    duration = scenario_duration(result.scenario)
    if result.status == "completed" and len(result.t) > 1:
        J = pso_cost(result.t, result.q_d - result.q, result.torque, alpha1, alpha2, window)
        if math.isfinite(J):
            return J
    done = (
        result.stop_time
        if result.stop_time is not None
        else (float(result.t[-1]) if len(result.t) else 0.0)
    )
    frac = min(max(done / duration, 0.0), 1.0) if duration > 0 else 0.0
    return float(penalty) * (2.0 - frac)


def scenario_duration(scenario: Scenario) -> float:
    """The simulated time of a scenario, s: ``duration``, else its trajectory's length."""
    if scenario["duration"] is not None:
        return float(scenario["duration"])
    from veloce_mj.trajectory import NAMED_POINTS

    tr = scenario["trajectory"]
    if tr["name"] is not None and tr["name"] in NAMED_POINTS:
        n = len(NAMED_POINTS[tr["name"]]())
    else:
        n = len(tr["points"] or [0, 0])
    return float(tr["period"]) * (n - 1)


@dataclass(frozen=True)
class Evaluation:
    """One cost evaluation.

    Attributes:
        cost: J, or the divergence penalty.
        status: the run's status ("completed", "diverged").
        message: why it diverged ("" otherwise).
        wall_time_s: wall time of the run, s.
    """

    cost: float
    status: str
    message: str
    wall_time_s: float


class ScenarioCost:
    """Picklable cost ``x -> J``: simulate a scenario with controller parameters set to x.

    Args:
        scenario: a :class:`~veloce_mj.scenario.Scenario` or a path to its TOML file.
        params: controller parameter names, one per component of x (e.g. kp, kd).
        duration: simulated time, s (None: the scenario's).
        overrides: further scenario overrides for the evaluations (dotted keys), e.g.
            ``{"simulation.control_period": 1e-3}`` to tune at a coarser control period.
        alpha1, alpha2: eq 5.8 weights (thesis: 1, 0.02).
        penalty: base of the divergence penalty (see the module docstring).
        window: (t1, t2) s of the integral, or None for the whole run.
        cache_feedforward: reuse the feed-forward between runs of one process.
    """

    def __init__(
        self,
        scenario: Scenario | str | os.PathLike,
        params: Sequence[str],
        *,
        duration: float | None = None,
        overrides: Mapping[str, Any] | None = None,
        alpha1: float = ALPHA1,
        alpha2: float = ALPHA2,
        penalty: float = DIVERGED_PENALTY,
        window=None,
        cache_feedforward: bool = True,
    ):
        base = scenario if isinstance(scenario, Scenario) else load(scenario)
        ov = dict(overrides or {})
        if duration is not None:
            ov["duration"] = float(duration)
        if ov:
            base = base.with_overrides(ov)
        self.scenario = base
        self.params = tuple(params)
        if not self.params:
            raise ParameterError("no parameter to tune")
        if len(set(self.params)) != len(self.params):
            raise ParameterError(f"repeated parameter name in {', '.join(self.params)}")
        for name in self.params:
            if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
                raise ParameterError(f"invalid controller parameter name {name!r}")
        self.alpha1, self.alpha2 = float(alpha1), float(alpha2)
        self.penalty = float(penalty)
        if not (math.isfinite(self.penalty) and self.penalty > 0):
            raise ParameterError(f"penalty must be finite and > 0, got {penalty}")
        self.window = window
        self.cache_feedforward = cache_feedforward

    def values(self, x) -> dict[str, float]:
        """The parameter values of position x as {name: float}."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != len(self.params):
            raise ParameterError(f"expected {len(self.params)} values, got {x.size}")
        return {name: float(v) for name, v in zip(self.params, x, strict=True)}

    def scenario_at(self, x) -> Scenario:
        """The scenario with ``controller.params.<name>`` set from x."""
        return self.scenario.with_overrides(
            {f"controller.params.{k}": v for k, v in self.values(x).items()}
        )

    def check(self, x) -> None:
        """Build the controller at x (no simulation): raises on unknown names or bad values.

        Raises:
            ScenarioError: unknown controller or parameter name.
            ParameterError: a value the controller rejects.
        """
        register_controllers()
        c = self.scenario_at(x)["controller"]
        ctl.create(c["name"], c["params"])

    def evaluate(self, x) -> Evaluation:
        """Simulate at x and return J with the run's status."""
        result = simulate_cached(self.scenario_at(x), self.cache_feedforward)
        J = run_cost(result, self.alpha1, self.alpha2, self.penalty, self.window)
        return Evaluation(J, result.status, result.message, result.wall_time_s)

    def __call__(self, x) -> float:
        return self.evaluate(x).cost


# --------------------------------------------------------------------------- parsing


def parse_params(text: str) -> list[str]:
    """``"kp,kd,gamma1"`` -> ``["kp", "kd", "gamma1"]``."""
    names = [p.strip() for p in str(text).split(",") if p.strip()]
    if not names:
        raise ParameterError("--params: expected comma-separated controller parameter names")
    return names


def parse_bounds(text: str) -> list[tuple[float, float]]:
    """``"100:2000,1:40"`` -> ``[(100.0, 2000.0), (1.0, 40.0)]``."""
    out = []
    for item in str(text).split(","):
        try:
            lo, hi = (float(v) for v in item.split(":"))
        except ValueError:
            raise ParameterError(
                f"--bounds: expected lo:hi pairs separated by commas, got {item!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError(f"--bounds: need finite lo < hi, got {item!r}")
        out.append((lo, hi))
    return out


# --------------------------------------------------------------------------- tuned scenario


def _drop_none(d):
    if isinstance(d, Mapping):
        return {k: _drop_none(v) for k, v in d.items() if v is not None}
    if isinstance(d, list | tuple):
        return [_drop_none(v) for v in d]
    return d


def dump_toml(data: Mapping[str, Any]) -> str:
    """TOML text of scenario data (``tomlkit``; ``None`` values are left out)."""
    import tomlkit

    try:
        return tomlkit.dumps(_drop_none(data))
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"cannot write to TOML: {exc}") from None


def tuned_scenario_text(
    text: str, values: Mapping[str, float], *, header: str = "", suffix: str = "_tuned"
) -> str:
    """The scenario text with ``controller.params`` updated by ``values``.

    The original document is edited with ``tomlkit`` (comments and layout kept), only the
    controller parameters and the name (suffixed) change, and the result is verified by
    parsing it again; should that check fail, the file is regenerated (same content,
    comments lost).

    Args:
        text: the original scenario TOML.
        values: controller parameters to set, {name: value}.
        header: comment lines to put first ("# " is added to each).
        suffix: appended to the scenario name ("" keeps it).
    """
    import tomlkit

    raw = tomllib.loads(text)
    expected = copy.deepcopy(raw)
    ctrl = expected.setdefault("controller", {})
    merged = dict(ctrl.get("params", {}))
    merged.update({k: _plain(v) for k, v in values.items()})
    ctrl["params"] = merged
    new_name = None
    if suffix and isinstance(raw.get("name"), str):
        new_name = raw["name"] + suffix
        expected["name"] = new_name
    try:
        doc = tomlkit.parse(text)
        table = doc.get("controller")
        if table is None:
            table = doc["controller"] = tomlkit.table()
        params = table.get("params")
        if params is None:
            params = table["params"] = tomlkit.inline_table()
        for k, v in values.items():
            params[k] = _plain(v)
        if new_name is not None:
            doc["name"] = new_name
        out = tomlkit.dumps(doc)
        ok = tomllib.loads(out) == expected
    except (ValueError, TypeError, KeyError, tomllib.TOMLDecodeError):
        ok = False
    if not ok:
        out = dump_toml(expected)
    head = "".join(f"# {line}".rstrip() + "\n" for line in header.splitlines())
    return head + out


def _plain(v):
    """numpy scalars and arrays as Python numbers and lists (what TOML writers take)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    return v


# --------------------------------------------------------------------------- CMA-ES


class _Randn:
    """Picklable ``randn(*shape)`` for cma backed by a numpy Generator (exact resume)."""

    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape):
        return self.rng.standard_normal(shape)


def _cma_module():
    try:
        import cma
    except ImportError:
        raise ParameterError(
            "--method cma needs the optional extra: pip install "
            "'veloce-mj[cma]' (the 'cma' package)"
        ) from None
    return cma


def _cma_save(path: Path, state: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_bytes(pickle.dumps(state))
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write the CMA-ES checkpoint {path}: {exc}") from exc


def _cma_run(state: dict, evaluate_batch, target: int, progress, checkpoint: Path | None):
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
            _cma_save(checkpoint, state)
        if progress is not None:
            progress(state["iteration"], state["best_cost"])
    return _cma_result(state)


def _cma_result(state: dict) -> pso.PSOResult:
    x = np.asarray(state["positions"], dtype=float)
    return pso.PSOResult(
        best_position=np.asarray(state["best_position"], dtype=float).copy(),
        best_cost=float(state["best_cost"]),
        history=np.array(state["history"], dtype=float),
        n_iterations=state["iteration"],
        n_evaluations=state["n_evaluations"],
        positions=x,
        velocities=np.zeros_like(x),
        personal_best_positions=x,
        personal_best_costs=np.full(len(x), np.nan),
    )


def cma_minimize(
    evaluate_batch,
    bounds,
    *,
    config: pso.PSOConfig | None = None,
    seed=None,
    progress: Progress | None = None,
    checkpoint=None,
    sigma0: float = 0.3,
) -> pso.PSOResult:
    """CMA-ES (``cma`` package) with the PSO interface: same budget, evaluator and checkpoint.

    The search runs in the unit box (each bound mapped to [0, 1]) from its centre with step
    ``sigma0`` (fraction of the box); population = ``config.n_particles`` and one generation
    per iteration, so the evaluation budget equals the PSO's. The checkpoint is a pickle of
    the CMA-ES state (written after each generation; load only files you wrote). The
    result is a :class:`~veloce_mj.design.pso.PSOResult` (velocities and personal bests are
    not defined for CMA-ES: zeros and NaN).

    Args:
        evaluate_batch: ``positions (pop, dim) -> costs (pop,)``.
        bounds: ``[(lower, upper), ...]``.
        config: budget (``n_particles``, ``n_iterations``) and ``penalty``; PSO's
            inertia/c1/c2 are not used.
        seed: int or None.
        progress: ``progress(iteration, best_cost)``.
        checkpoint: pickle file rewritten after each generation.
        sigma0: initial step size, fraction of each bound's width.
    """
    cma = _cma_module()
    cfg = config if config is not None else pso.PSOConfig()
    lower, upper = pso._bounds(bounds)
    if cfg.n_particles < 2:
        raise ParameterError("CMA-ES needs a population of at least 2 (--particles)")
    seed_int = int(np.random.default_rng(seed).integers(1, 2**31 - 1))
    opts = {
        "bounds": [0.0, 1.0],
        "popsize": int(cfg.n_particles),
        "seed": seed_int,
        "randn": _Randn(seed_int),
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
    es = cma.CMAEvolutionStrategy(np.full(lower.size, 0.5), float(sigma0), opts)
    state = {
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
    checkpoint, evaluate_batch, *, n_iterations: int | None = None, progress: Progress | None = None
) -> pso.PSOResult:
    """Continue a :func:`cma_minimize` search from its checkpoint (same semantics as
    :func:`veloce_mj.design.pso.resume`: ``n_iterations`` is the total to reach)."""
    _cma_module()
    path = Path(checkpoint)
    try:
        state = pickle.loads(path.read_bytes())
    except (OSError, pickle.UnpicklingError, EOFError) as exc:
        raise ParameterError(f"cannot read the CMA-ES checkpoint {path}: {exc}") from exc
    if not isinstance(state, dict) or state.get("method") != "cma":
        raise ParameterError(f"{path} is not a CMA-ES checkpoint")
    target = state["config"]["n_iterations"] if n_iterations is None else int(n_iterations)
    return _cma_run(state, evaluate_batch, target, progress, path)


# --------------------------------------------------------------------------- plot


def plot_convergence(
    history: Sequence[float],
    path: str | os.PathLike,
    *,
    evaluations: Sequence[tuple[int, float]] = (),
    initial: float | None = None,
    title: str = "",
) -> Path:
    """Convergence plot: best J after each iteration, each evaluation's J as a dot.

    Args:
        history: best cost after iteration 1, 2, ...
        path: PNG file to write.
        evaluations: (iteration, J) of every evaluation (penalties are left out).
        initial: J with the scenario's own gains (dashed line), or None.
        title: figure title.
    """
    from matplotlib.ticker import MaxNLocator

    from veloce_mj.plots import pyplot

    plt = pyplot()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ev = [(i, c) for i, c in evaluations if math.isfinite(c) and c < DIVERGED_PENALTY]
    n_div = sum(1 for _, c in evaluations if not (math.isfinite(c) and c < DIVERGED_PENALTY))
    if ev:
        it, c = zip(*ev, strict=True)
        ax.plot(
            it,
            c,
            ".",
            color="0.6",
            ms=4,
            label="evaluations" + (f" ({n_div} diverged, not shown)" if n_div else ""),
        )
    h = np.asarray(history, dtype=float)
    iters = np.arange(1, h.size + 1)
    for a in (ax, bx):
        if h.size:
            a.plot(iters, h, "-o", color="C0", lw=1.8, ms=3, label="best J")
        if initial is not None and math.isfinite(initial):
            a.axhline(initial, color="C3", ls="--", lw=1, label="scenario's own values")
        a.grid(True, alpha=0.3)
        a.xaxis.set_major_locator(MaxNLocator(integer=True))
    finite = [
        v
        for v in list(h) + [c for _, c in ev] + ([initial] if initial else [])
        if math.isfinite(v) and v > 0
    ]
    if finite and max(finite) / min(finite) > 20:
        ax.set_yscale("log")
    ax.set_ylabel("J (eq 5.8)")
    bx.set_ylabel("best J (zoom)")
    bx.set_xlabel("iteration")
    ax.set_title(title)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- tune


@dataclass(frozen=True)
class TuneResult:
    """Outcome of :func:`tune`.

    Attributes:
        best: tuned parameter values {name: value}.
        best_cost: their J.
        initial_cost: J with the starting values (``initial``).
        initial: the scenario's own values {name: value} (the controller's defaults for a
            parameter the scenario does not set).
        history: best J after each iteration.
        n_iterations: iterations done in total.
        n_evaluations: cost evaluations in total (the initial one not counted).
        scenario_path: the tuned scenario file.
        plot_path: the convergence plot.
        checkpoint: the checkpoint file.
        wall_time_s: wall time of this call, s.
        method: "pso" or "cma".
        verified_cost: J of the written tuned scenario run as it is (``verify=True``), else
            None.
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

    def to_dict(self) -> dict:
        d = asdict(self)
        for k in ("scenario_path", "plot_path", "checkpoint"):
            d[k] = str(d[k])
        return d


class _Logged:
    """evaluate_batch wrapper appending each evaluation to a CSV (iteration, values, J)."""

    def __init__(self, inner, path: Path, names: Sequence[str], start_iteration: int):
        self.inner, self.path, self.names = inner, path, list(names)
        self.iteration = start_iteration
        if not path.exists() or path.stat().st_size == 0:
            with path.open("w", newline="") as f:
                csv.writer(f).writerow(["iteration", "particle", *self.names, "J"])

    def __call__(self, positions: np.ndarray) -> np.ndarray:
        costs = np.asarray(self.inner(positions), dtype=float)
        self.iteration += 1
        with self.path.open("a", newline="") as f:
            w = csv.writer(f)
            for i, (x, c) in enumerate(zip(positions, costs, strict=True)):
                w.writerow([self.iteration, i, *[repr(float(v)) for v in x], repr(float(c))])
        return costs


def _truncate_evaluations(path: Path, iterations: int) -> None:
    """Drop logged evaluations past the checkpoint (an iteration interrupted after its runs
    but before its checkpoint is evaluated again on resume)."""
    if not path.exists():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    keep = rows[:1] + [r for r in rows[1:] if r and r[0].isdigit() and int(r[0]) <= iterations]
    if len(keep) != len(rows):
        with path.open("w", newline="") as f:
            csv.writer(f).writerows(keep)


def _read_evaluations(path: Path) -> list[tuple[int, float]]:
    if not path.exists():
        return []
    out = []
    with path.open(newline="") as f:
        for row in csv.DictReader(f):
            try:
                out.append((int(row["iteration"]), float(row["J"])))
            except (KeyError, ValueError):
                continue
    return out


def _starting_values(scenario: Scenario, names: Sequence[str]) -> dict[str, float]:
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


def _meta_path(checkpoint: Path) -> Path:
    return checkpoint.with_name(checkpoint.name + ".meta.json")


def tune(
    scenario_path: str | os.PathLike,
    params: Sequence[str] | None = None,
    bounds: Sequence[Sequence[float]] | None = None,
    config: pso.PSOConfig | None = None,
    seed: int | None = None,
    checkpoint: str | os.PathLike | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    *,
    out: str | os.PathLike | None = None,
    duration: float | None = None,
    resume: bool = False,
    n_iterations: int | None = None,
    method: str = "pso",
    overrides: Mapping[str, Any] | None = None,
    verify: bool = False,
    alpha1: float = ALPHA1,
    alpha2: float = ALPHA2,
    penalty: float = DIVERGED_PENALTY,
) -> TuneResult:
    """Tune controller parameters of a scenario by minimising J (eq 5.8).

    Args:
        scenario_path: the scenario TOML file.
        params: controller parameter names (e.g. ``["kp", "kd", "gamma1", "gamma2"]``); on
            resume None takes them from the checkpoint's metadata.
        bounds: ``[(lo, hi), ...]`` per parameter (same units as the parameters); on resume
            None takes them from the checkpoint's metadata.
        config: PSO settings (default: Table 5.1); for CMA-ES only the budget and penalty.
            Ignored on resume except through ``n_iterations``.
        seed: seed of the search (int) or None.
        checkpoint: checkpoint file (default ``out/checkpoint.json``, ``.pkl`` for CMA-ES),
            rewritten after each iteration, with a ``.meta.json`` sidecar (scenario,
            parameters, bounds, duration, weights).
        workers: worker processes (None: all cores; 1: evaluate in this process).
        progress: ``progress(iteration, best_cost)`` after each iteration.
        out: output folder (default ``runs/<scenario name>_tune``).
        duration: simulated time per evaluation, s (None: the scenario's). The tuned file
            keeps the scenario's own duration.
        overrides: scenario overrides for the evaluations only (dotted keys), e.g. a coarser
            ``simulation.control_period``; the tuned file keeps the scenario's own settings.
        resume: continue from ``checkpoint`` instead of starting afresh.
        n_iterations: on resume, the total number of iterations to reach (default: the
            checkpoint's configuration).
        method: "pso" (thesis appendix 5) or "cma" (CMA-ES, needs ``veloce-mj[cma]``).
        verify: after the search, simulate the written tuned scenario as it is (its own
            duration and settings) and report its J as ``verified_cost``.
        alpha1, alpha2: eq 5.8 weights.
        penalty: base of the divergence penalty.

    Returns:
        :class:`TuneResult`.

    Raises:
        ScenarioError: bad scenario, unknown controller parameter.
        ParameterError: bad bounds or settings, or a resume that does not match its
            checkpoint.
    """
    start = time.perf_counter()
    if method not in METHODS:
        raise ParameterError(f"unknown method {method!r} (expected one of {', '.join(METHODS)})")
    base = load(scenario_path)
    out_dir = Path(out) if out is not None else Path("runs") / f"{base.name}_tune"
    default_ckpt = out_dir / ("checkpoint.pkl" if method == "cma" else "checkpoint.json")
    ckpt = Path(checkpoint) if checkpoint is not None else default_ckpt
    meta_file = _meta_path(ckpt)
    meta: dict[str, Any] | None = None
    if resume:
        if not ckpt.exists():
            raise ParameterError(f"--resume: checkpoint {ckpt} not found")
        try:
            meta = json.loads(meta_file.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ParameterError(f"--resume: cannot read {meta_file}: {exc}") from None
        if meta.get("method") != method:
            raise ParameterError(
                f"--resume: the checkpoint was made with --method "
                f"{meta.get('method')}, not {method}"
            )
        if params is None:
            params = meta["params"]
        if bounds is None:
            bounds = [tuple(b) for b in meta["bounds"]]
        if duration is None:
            duration = meta["duration"]
        if overrides is None:
            overrides = meta.get("overrides", {})
        mismatch = [
            k
            for k, mine in (
                ("params", list(params)),
                ("bounds", [list(map(float, b)) for b in bounds]),
                ("duration", duration),
                ("overrides", dict(overrides)),
                ("alpha1", alpha1),
                ("alpha2", alpha2),
            )
            if meta.get(k, {} if k == "overrides" else None) != mine
        ]
        if mismatch:
            raise ParameterError(
                f"--resume: {', '.join(mismatch)} differ from the checkpoint's ({meta_file})"
            )
    if params is None or bounds is None:
        raise ParameterError("params and bounds are required (except on --resume)")
    params = list(params)
    bounds = [tuple(float(v) for v in b) for b in bounds]
    if len(bounds) != len(params):
        raise ParameterError(
            f"{len(params)} parameters ({', '.join(params)}) but {len(bounds)} bounds"
        )
    lower, upper = pso._bounds(bounds)
    overrides = dict(overrides or {})
    cost = ScenarioCost(
        base,
        params,
        duration=duration,
        overrides=overrides,
        alpha1=alpha1,
        alpha2=alpha2,
        penalty=penalty,
    )
    for x in (lower, upper, 0.5 * (lower + upper)):  # fail fast on names and values
        cost.check(x)
    initial = _starting_values(cost.scenario, params)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {out_dir}: {exc}") from None
    eval_csv = out_dir / "evaluations.csv"
    if meta is not None and "initial_cost" in meta:
        initial_cost = float(meta["initial_cost"])
    else:
        initial_cost = cost(np.array([initial[n] for n in params]))
    if not resume:
        eval_csv.unlink(missing_ok=True)
        meta = {
            "method": method,
            "scenario": str(Path(scenario_path).resolve()),
            "params": params,
            "bounds": [list(b) for b in bounds],
            "duration": duration,
            "overrides": overrides,
            "alpha1": alpha1,
            "alpha2": alpha2,
            "seed": seed,
            "initial": initial,
            "initial_cost": initial_cost,
        }
        ckpt.parent.mkdir(parents=True, exist_ok=True)
        meta_file.write_text(json.dumps(meta, indent=2) + "\n")
    done = 0
    if resume:
        done = (
            pso.load_checkpoint(ckpt).n_iterations
            if method == "pso"
            else pickle.loads(ckpt.read_bytes())["iteration"]
        )
        _truncate_evaluations(eval_csv, done)
    catch = (DivergenceError, FloatingPointError, ParameterError)
    if workers == 1:
        evaluator = pso.SerialEvaluator(cost, catch=catch)
    else:
        evaluator = pso.ProcessPoolEvaluator(cost, workers, catch=catch)
    batch = _Logged(evaluator, eval_csv, params, done)
    try:
        if method == "pso":
            if resume:
                result = pso.resume(ckpt, batch, n_iterations=n_iterations, progress=progress)
            else:
                result = pso.minimize(
                    batch, bounds, config=config, seed=seed, progress=progress, checkpoint=ckpt
                )
        elif resume:
            result = cma_resume(ckpt, batch, n_iterations=n_iterations, progress=progress)
        else:
            result = cma_minimize(
                batch, bounds, config=config, seed=seed, progress=progress, checkpoint=ckpt
            )
    finally:
        if isinstance(evaluator, pso.ProcessPoolEvaluator):
            evaluator.close()
    best_values, best_cost = cost.values(result.best_position), float(result.best_cost)
    dur = scenario_duration(cost.scenario)
    settings = "".join(f", {k} = {v}" for k, v in overrides.items())
    header = (
        f"Tuned by `veloce tune` ({method.upper()}, {result.n_evaluations} evaluations, "
        f"seed {meta.get('seed')}) from {Path(scenario_path).name}\n"
        f"J (eq 5.8, alpha1 = {alpha1:g}, alpha2 = {alpha2:g}; evaluated over {dur:g} s"
        f"{settings}) = {best_cost:.6g}\n(with the original parameters J = "
        f"{initial_cost:.6g}): " + ", ".join(f"{k} = {v:.6g}" for k, v in best_values.items())
    )
    text = tuned_scenario_text(base.text, best_values, header=header)
    scen_path = out_dir / f"{base.name}_tuned.toml"
    try:
        scen_path.write_text(text)
    except OSError as exc:
        raise OutputError(f"cannot write {scen_path}: {exc}") from None
    tuned = load(scen_path)  # the tuned file must be a valid scenario
    verified = None
    if verify:
        verified = run_cost(simulate_cached(tuned), alpha1, alpha2, penalty)
    plot = plot_convergence(
        result.history,
        out_dir / "convergence.png",
        evaluations=_read_evaluations(eval_csv),
        initial=initial_cost,
        title=f"{base.name}: {method.upper()} on {', '.join(params)}",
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
    (out_dir / "tune.json").write_text(
        json.dumps(
            {
                **res.to_dict(),
                "params": params,
                "bounds": [list(b) for b in bounds],
                "duration_s": dur,
                "overrides": overrides,
                "alpha1": alpha1,
                "alpha2": alpha2,
                "seed": meta.get("seed"),
                "improved": best_cost < initial_cost,
            },
            indent=2,
        )
        + "\n"
    )
    return res


__all__ = [
    "ALPHA1",
    "ALPHA2",
    "DIVERGED_PENALTY",
    "Evaluation",
    "ScenarioCost",
    "TuneResult",
    "cma_minimize",
    "cma_resume",
    "dump_toml",
    "parse_bounds",
    "parse_params",
    "plot_convergence",
    "register_controllers",
    "run_cost",
    "scenario_duration",
    "simulate_cached",
    "tune",
    "tuned_scenario_text",
]
