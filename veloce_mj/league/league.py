"""``veloce league``: every controller tuned on equal terms, then ranked on the hardware plant.

:func:`run_league` puts the pieces together, in ``out``:

1. ``tasks/<task>.toml``: each task's scenario (:mod:`veloce_mj.league.tasks`), its
   controller a placeholder that each evaluation replaces by the entry's;
2. ``entries/<entry>/``: the entry's tuning scenario (the tuning task with its controller
   and fixed values) and the search (:mod:`veloce_mj.league.tuning`): the same PSO, budget,
   task and seed for every entry;
3. the evaluation: every entry on every task at the seeds 1..N, on a process pool or Ray
   (:func:`veloce_mj.report.runner.run_tasks`), each run kept in ``cells/`` as it ends
   (:mod:`veloce_mj.report.cells`: a run is reused while its scenario, the package's code and
   its controller's source are unchanged, so adding a controller runs only that one);
4. the ranking (:mod:`veloce_mj.league.ranking`) and the outputs
   (:mod:`veloce_mj.league.leaderboard`): ``league.json``, ``leaderboard.md``,
   ``tasks.png``, ``error_vs_effort.png``.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from veloce_mj import files
from veloce_mj.control import controller as ctl
from veloce_mj.errors import OutputError, ParameterError
from veloce_mj.report.cells import FOLDER as CELLS
from veloce_mj.report.cells import CellStore
from veloce_mj.report.runner import Task, TaskResult, run_tasks
from veloce_mj.report.statistics import MARGIN

from . import leaderboard
from .entries import Entry, select_entries
from .ranking import Standing, rank_entries, standing
from .tasks import LeagueTask, TaskSet, load_tasks, scenario_text
from .tuning import TunedEntry, pso_budget, tune_entry

#: The controller a task's file names before an entry's replaces it (any registered one
#: would do; a fixed one keeps the file, and so the cached runs, independent of the entries).
PLACEHOLDER = "pd_ff"
#: Seeds and budget of a full league and of ``--quick``.
FULL = {"seeds": 5, "budget": 96}
QUICK = {"seeds": 2, "budget": 24}


@dataclass(frozen=True)
class LeagueOptions:
    """What ``veloce league`` is asked for.

    Attributes
    ----------
    controllers : tuple of str or None
        Entries or registered controllers (None: every entry).
    tasks : tuple of str or None
        Tasks evaluated (None: all).
    seeds : int
        Evaluation seeds 1..seeds.
    budget : int
        Evaluations of each entry's search.
    quick : bool
        The tasks' shortened settings.
    workers : int
        Worker processes (or Ray CPUs).
    backend : {"process", "ray"}
        Where the evaluation runs.
    ray_address : str or None
        An existing Ray cluster.
    out : Path
        The league's folder.
    fresh : bool
        Forget every stored tuning and run.
    task_file : Path or None
        Another task file than the shipped one.
    search_seed : int
        Seed of the searches.
    margin : float
        Ratios within 1 +- margin tie.
    command : str
        The command line, quoted in the outputs.
    """

    controllers: tuple[str, ...] | None = None
    tasks: tuple[str, ...] | None = None
    seeds: int = FULL["seeds"]
    budget: int = FULL["budget"]
    quick: bool = False
    workers: int = 1
    backend: str = "process"
    ray_address: str | None = None
    out: Path = Path("runs") / "league"
    fresh: bool = False
    task_file: Path | None = None
    search_seed: int = 0
    margin: float = MARGIN
    command: str = "veloce league"

    def __post_init__(self) -> None:
        if self.seeds < 1:
            raise ParameterError(f"--seeds: at least 1, got {self.seeds}")
        if self.workers < 1:
            raise ParameterError(f"--workers: at least 1, got {self.workers}")
        pso_budget(self.budget)  # refuses a budget too small for a swarm


#: ``progress(stage, message)``: a line for the person watching.
Progress = Callable[[str, str], None]


def _write(path: Path, text: str) -> Path:
    files.write_atomic(path, text.encode(), "league scenario")
    return path


def _task_files(tasks: Sequence[LeagueTask], opts: LeagueOptions) -> dict[str, Path]:
    placeholder = PLACEHOLDER if PLACEHOLDER in ctl.REGISTRY else sorted(ctl.REGISTRY)[0]
    return {
        t.name: _write(
            opts.out / "tasks" / f"{t.name}.toml",
            scenario_text(t, placeholder, {}, quick=opts.quick, name=f"league_{t.name}"),
        )
        for t in tasks
    }


def _tune_all(
    entries: Sequence[Entry], taskset: TaskSet, opts: LeagueOptions, progress: Progress | None
) -> dict[str, TunedEntry]:
    task = taskset.tasks[taskset.tuning_task]
    tuned: dict[str, TunedEntry] = {}
    for k, entry in enumerate(entries, start=1):
        folder = opts.out / "entries" / entry.name
        text = scenario_text(
            task,
            entry.controller,
            entry.fixed,
            quick=opts.quick,
            name=f"{entry.name}_league",
            overrides={"seed": taskset.tuning_seed},
        )
        path = _write(folder / "tuning.toml", text)

        def said(iteration: int, best: float, name: str = entry.name, k: int = k) -> None:
            if progress:
                progress(
                    "tune", f"[{k}/{len(entries)}] {name}: iteration {iteration}, J {best:.6g}"
                )

        tuned[entry.name] = tune_entry(
            entry,
            path,
            folder,
            budget=opts.budget,
            seed=opts.search_seed,
            workers=opts.workers,
            weights=taskset.weights,
            progress=said,
        )
        if progress:
            t = tuned[entry.name]
            how = "untuned" if not t.tuned else f"J {t.cost_defaults:.6g} -> {t.cost_tuned:.6g}"
            progress("tune", f"[{k}/{len(entries)}] {entry.name}: {how}")
    return tuned


def _evaluation_tasks(
    entries: Sequence[Entry],
    tuned: dict[str, TunedEntry],
    task_files: dict[str, Path],
    seeds: Sequence[int],
) -> list[Task]:
    return [
        Task(
            key=f"{e.name}|{task}|s{seed}",
            scenario=str(path),
            overrides={"seed": seed},
            controller={"name": e.controller, "params": tuned[e.name].params},
            label=f"{e.name} on {task}, seed {seed}",
        )
        for e in entries
        for task, path in task_files.items()
        for seed in seeds
    ]


def _prepare_folder(opts: LeagueOptions) -> None:
    try:
        opts.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create the output folder {opts.out}: {exc}") from None
    if opts.fresh:
        for part in ("entries", CELLS, "tasks"):
            shutil.rmtree(opts.out / part, ignore_errors=True)


def run_league(opts: LeagueOptions, progress: Progress | None = None) -> dict[str, Any]:
    """Tune, evaluate and rank (module docstring); returns the ``league.json`` document.

    Parameters
    ----------
    opts : LeagueOptions
        What to run.
    progress : callable (stage, message), optional
        Progress lines.

    Returns
    -------
    dict
        The ``league.json`` document (also written to ``opts.out``).

    Raises
    ------
    ScenarioError
        An unknown controller or task, or a bad task file.
    ParameterError
        Bad options.
    """
    start = time.perf_counter()
    from veloce_mj.bench.runner import machine_info

    taskset = load_tasks(opts.task_file)
    tasks = taskset.select(list(opts.tasks) if opts.tasks else None)
    entries = select_entries(list(opts.controllers) if opts.controllers else None)
    _prepare_folder(opts)
    task_files = _task_files(tasks, opts)
    tuned = _tune_all(entries, taskset, opts, progress)
    seeds = list(range(1, opts.seeds + 1))
    runs = _evaluation_tasks(entries, tuned, task_files, seeds)

    def said(done: int, total: int, result: TaskResult) -> None:
        if progress:
            progress("evaluate", f"[{done}/{total}] {result.get('label')}: {result['status']}")

    results = run_tasks(
        runs,
        opts.workers,
        said,
        backend=opts.backend,
        ray_address=opts.ray_address,
        store=CellStore(opts.out, resume=True),
    )
    document = _document(opts, taskset, tasks, entries, tuned, results, seeds)
    document["machine"] = _machine(machine_info())
    document["wall_s"] = time.perf_counter() - start
    _write_outputs(document, opts.out)
    return document


def _machine(info: dict[str, Any]) -> str:
    return f"{info['cpu']}, {info['cores']} cores, Python {info['python']}"


def _document(
    opts: LeagueOptions,
    taskset: TaskSet,
    tasks: Sequence[LeagueTask],
    entries: Sequence[Entry],
    tuned: dict[str, TunedEntry],
    results: dict[str, TaskResult],
    seeds: list[int],
) -> dict[str, Any]:
    standings = []
    for e in entries:
        runs = {t.name: {s: dict(results[f"{e.name}|{t.name}|s{s}"]) for s in seeds} for t in tasks}
        standings.append(standing(e.name, runs))
    by_name = {e.name: e for e in entries}
    config = pso_budget(opts.budget)
    return {
        "command": opts.command,
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "quick": opts.quick,
        "tasks": {t.name: t.description for t in tasks},
        "seeds": seeds,
        "margin": opts.margin,
        "tuning": {
            "task": taskset.tuning_task,
            "seed": taskset.tuning_seed,
            "alpha1": taskset.weights[0],
            "alpha2": taskset.weights[1],
            "method": "pso",
            "budget": config.n_particles * config.n_iterations,
            "particles": config.n_particles,
            "iterations": config.n_iterations,
            "search_seed": opts.search_seed,
        },
        "score": "per seed, the geometric mean over the tasks of RMSE_c (mm); mean and 95 % "
        "studentized interval over the seeds",
        "entries": [
            _entry(s, by_name[s.entry], tuned[s.entry])
            for s in rank_entries(standings, opts.margin)
        ],
    }


def _entry(s: Standing, entry: Entry, tuned: TunedEntry) -> dict[str, Any]:
    return {
        "controller": entry.name,
        "registered": entry.controller,
        "rank": s.rank,
        "tied_with": s.tied_with,
        "tuned": tuned.tuned,
        "params": tuned.params,
        "tuning": {
            "cost_defaults": tuned.cost_defaults,
            "cost_tuned": tuned.cost_tuned,
            "improved": tuned.improved,
            "n_evaluations": tuned.n_evaluations,
        },
        "score": s.score(),
        "tasks": s.tasks,
        "diverged": s.diverged,
    }


def _write_outputs(document: dict[str, Any], out: Path) -> None:
    leaderboard.write_json(document, out / "league.json")
    leaderboard.write_markdown(document, out / "leaderboard.md")
    leaderboard.plot_tasks(document, out / "tasks.png")
    leaderboard.plot_error_vs_effort(document, out / "error_vs_effort.png")
