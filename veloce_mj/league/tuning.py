"""Each entry tuned on equal terms: the same optimizer, budget, task, seed and cost.

:func:`tune_entry` runs :func:`veloce_mj.design.tuning.tune.tune` (global-best PSO, thesis
appendix 5; J of thesis eq 5.8 on the tuning task, with the task file's weights) over the
entry's declared tunable parameters, on their declared scales, with :func:`pso_budget`
splitting the evaluation budget into particles x iterations. The values kept are the
search's best, or the entry's defaults when the search did not beat them (J at the defaults
is evaluated first and is not counted in the budget), so tuning never makes an entry worse
on the task it was tuned on.

Seeded and resumable: the search's checkpoint lives in ``<out>/entries/<entry>/tune``, and a
league started again over the same folder resumes an interrupted search. The outcome is kept
in ``tuned.json`` with a SHA-256 of what it depends on (the tuning scenario's text, the
budget, the seed, the weights of J, the tunable ranges, the package's code and the
controller's source folder: :mod:`veloce_mj.report.cells`), so a league run again with one
more controller tunes only that one.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from veloce_mj import files
from veloce_mj.design.tuning import checkpoint as ckpt_files
from veloce_mj.design.tuning import pso
from veloce_mj.design.tuning.tune import tune
from veloce_mj.errors import ParameterError
from veloce_mj.report.cells import code_digest, controller_digest

from .entries import Entry

#: Largest swarm (thesis Table 5.1: 12 particles).
MAX_PARTICLES = 12
#: Smallest swarm.
MIN_PARTICLES = 4
#: The file in a search's folder naming the problem its checkpoint belongs to.
SEARCH_DIGEST = "search.sha256"


def pso_budget(budget: int) -> pso.PSOConfig:
    """Particles x iterations within ``budget`` evaluations: 12 particles (Table 5.1) from
    a budget of 60 on, else ``budget // 5`` (at least 4), and as many whole iterations as
    fit.

    Raises
    ------
    ParameterError
        A budget below 4 evaluations.
    """
    if budget < MIN_PARTICLES:
        raise ParameterError(f"--budget: at least {MIN_PARTICLES} evaluations, got {budget}")
    particles = min(MAX_PARTICLES, max(MIN_PARTICLES, budget // 5))
    return pso.PSOConfig(n_particles=particles, n_iterations=budget // particles)


@dataclass(frozen=True)
class TunedEntry:
    """The parameters an entry is evaluated with, and how they were found.

    Attributes
    ----------
    entry : str
        The entry's name.
    params : dict
        Its parameters: the fixed ones and the tuned values.
    tuned : bool
        Whether it had parameters to tune.
    cost_defaults : float or None
        J on the tuning task at the defaults (None: untuned).
    cost_tuned : float or None
        J of the values kept.
    improved : bool
        Whether the search beat the defaults (else the defaults are kept).
    n_evaluations : int
        Evaluations the search spent (the defaults' not counted).
    wall_s : float
        Wall time of the tuning, s (of the run that did it, when read back).
    """

    entry: str
    params: dict[str, Any]
    tuned: bool
    cost_defaults: float | None
    cost_tuned: float | None
    improved: bool
    n_evaluations: int
    wall_s: float


def _digest(
    entry: Entry, scenario_text: str, budget: int, seed: int, weights: tuple[float, float]
) -> str:
    parts = [
        scenario_text,
        budget,
        seed,
        list(weights),
        {k: [t.lo, t.hi, t.scale] for k, t in entry.tunable.items()},
        entry.fixed,
        code_digest(),
        controller_digest(entry.controller),
    ]
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _stored(path: Path, digest: str) -> TunedEntry | None:
    try:
        data = json.loads(path.read_text())
        if data.pop("digest") != digest:
            return None
        return TunedEntry(**data)
    except (OSError, ValueError, KeyError, TypeError):
        return None


def tune_entry(
    entry: Entry,
    scenario_file: Path,
    folder: Path,
    *,
    budget: int,
    seed: int,
    workers: int,
    weights: tuple[float, float] = (1.0, 0.0),
    progress: Callable[[int, float], None] | None = None,
) -> TunedEntry:
    """Tune one entry (or read back its stored outcome); module docstring.

    Parameters
    ----------
    entry : Entry
        The entry.
    scenario_file : Path
        Its tuning scenario (the tuning task with the entry's controller and fixed values).
    folder : Path
        The entry's folder (``tuned.json``, the search's files in ``tune/``).
    budget : int
        Evaluations of the search.
    seed : int
        Seed of the search.
    workers : int
        Worker processes of the search (1: this process).
    weights : tuple of float, optional
        (alpha1, alpha2) of J (eq 5.8).
    progress : callable (iteration, best J), optional
        After each iteration.

    Returns
    -------
    TunedEntry
        The values to evaluate, and how they were found.
    """
    text = scenario_file.read_text()
    digest = _digest(entry, text, budget, seed, weights)
    store = folder / "tuned.json"
    kept = _stored(store, digest)
    if kept is not None:
        return kept
    if not entry.tuned:
        out = TunedEntry(entry.name, dict(entry.fixed), False, None, None, False, 0, 0.0)
    else:
        out = _search(
            entry, scenario_file, folder / "tune", digest, budget, seed, workers, weights, progress
        )
    files.write_atomic(
        store, (json.dumps({**asdict(out), "digest": digest}, indent=2) + "\n").encode()
    )
    return out


def _search(
    entry: Entry,
    scenario_file: Path,
    folder: Path,
    digest: str,
    budget: int,
    seed: int,
    workers: int,
    weights: tuple[float, float],
    progress: Callable[[int, float], None] | None,
) -> TunedEntry:
    """The PSO search of an entry's tunable parameters, resumed from its checkpoint when
    that was made for the same problem (``digest``), else started afresh."""
    config = pso_budget(budget)
    names = list(entry.tunable)
    marker = folder / SEARCH_DIGEST
    resume = ckpt_files.default_checkpoint(folder, "pso").exists() and _read(marker) == digest
    if not resume:
        shutil.rmtree(folder, ignore_errors=True)
        files.write_atomic(marker, digest.encode(), "search digest")
    result = tune(
        scenario_file,
        names,
        [(entry.tunable[n].lo, entry.tunable[n].hi) for n in names],
        config=None if resume else config,
        seed=seed,
        workers=workers,
        progress=progress,
        out=folder,
        resume=resume,
        n_iterations=config.n_iterations if resume else None,
        scales=[entry.tunable[n].scale for n in names],
        alpha1=weights[0],
        alpha2=weights[1],
    )
    improved = result.best_cost < result.initial_cost
    values = result.best if improved else result.initial
    return TunedEntry(
        entry.name,
        {**entry.fixed, **values},
        True,
        result.initial_cost,
        min(result.best_cost, result.initial_cost),
        improved,
        result.n_evaluations,
        result.wall_time_s,
    )


def _read(path: Path) -> str | None:
    try:
        return path.read_text()
    except OSError:
        return None
