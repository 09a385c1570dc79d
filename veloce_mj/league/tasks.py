"""The league's tasks: scenario templates read from the package's ``data/league.toml``.

A task is data, not code: a name, a description, the scenario keys it sets on top of the
league's shared scenario (dotted keys, e.g. ``trajectory.period``), the keys ``--quick``
shortens, and optionally a generated path (``generate = {seed, points, period}``: the seeded
waypoints of :func:`veloce_mj.trajectory.generated_points`). :func:`scenario_text` writes a
task as a scenario file (TOML) with a given controller; the league writes one per task and
swaps each entry's controller in (:mod:`veloce_mj.league.league`).

The ``[tuning]`` table names the task every entry is tuned on, the seed of its scenario and
the weights of the searches' J (thesis eq 5.8: ``alpha1`` on the joint-error norm, ``alpha2``
on the torque norm; default 1 and 0, the league's choice: docs/league.md); the evaluation
runs every task at the seeds 1..N.
"""

from __future__ import annotations

import copy
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomlkit

from veloce_mj.errors import ScenarioError
from veloce_mj.resources import package_dir
from veloce_mj.trajectory import generated_points

#: The shipped task file, inside the package.
TASKS_FILE = Path("data") / "league.toml"


@dataclass(frozen=True)
class LeagueTask:
    """One task of the league.

    Attributes
    ----------
    name : str
        The task's name (the key of ``league.json``'s ``tasks``).
    description : str
        One line for the leaderboard.
    settings : dict
        Dotted scenario keys -> values, the shared scenario's first, then the task's.
    quick : dict
        Dotted keys ``--quick`` sets on top (a shorter duration, an earlier payload).
    generate : dict or None
        ``{seed, points, period}`` of a generated path, or None.
    """

    name: str
    description: str
    settings: dict[str, Any] = field(default_factory=dict)
    quick: dict[str, Any] = field(default_factory=dict)
    generate: dict[str, Any] | None = None

    def keys(self, quick: bool) -> dict[str, Any]:
        """The dotted scenario keys of this task (with the ``--quick`` ones when asked), the
        generated path's waypoints (m) included."""
        out = dict(self.settings)
        if self.generate is not None:
            gen = self.generate
            points = generated_points(int(gen["seed"]), int(gen["points"]))
            out.pop("trajectory.name", None)
            out["trajectory.points"] = points.tolist()
            out["trajectory.period"] = float(gen["period"])
        if quick:
            out.update(self.quick)
        return out


@dataclass(frozen=True)
class TaskSet:
    """The tasks of a league file and where its entries are tuned.

    Attributes
    ----------
    tasks : dict[str, LeagueTask]
        Name -> task, in the file's order.
    tuning_task : str
        The task every entry is tuned on.
    tuning_seed : int
        The seed of the tuning runs' scenario.
    source : str
        The file read.
    weights : tuple of float
        (alpha1, alpha2) of the searches' J (thesis eq 5.8): on the joint-error norm (1/rad)
        and on the torque norm (1/(N m)).
    """

    tasks: dict[str, LeagueTask]
    tuning_task: str
    tuning_seed: int
    source: str
    weights: tuple[float, float] = (1.0, 0.0)

    def select(self, names: list[str] | None) -> list[LeagueTask]:
        """The tasks named (all when None), in the file's order.

        Raises
        ------
        ScenarioError
            An unknown task name.
        """
        if names is None:
            return list(self.tasks.values())
        unknown = [n for n in names if n not in self.tasks]
        if unknown:
            raise ScenarioError(
                f"--tasks: unknown task(s) {', '.join(unknown)} (known: {', '.join(self.tasks)})"
            )
        return [self.tasks[n] for n in self.tasks if n in names]


def _fail(src: str, key: str, expected: str) -> ScenarioError:
    return ScenarioError(f"{src}: {key}: expected {expected}")


def _table(raw: Mapping[str, Any], key: str, src: str, within: str = "") -> dict[str, Any]:
    """``raw[key]`` (empty when absent), refused unless a table; ``within``: the dotted name
    of ``raw`` in the file, for the message."""
    value = raw.get(key, {})
    if not isinstance(value, Mapping):
        raise _fail(src, f"{within}.{key}" if within else key, "a table")
    return dict(value)


def load_tasks(path: str | Path | None = None) -> TaskSet:
    """Read a league task file (default: the shipped ``data/league.toml``).

    Raises
    ------
    ScenarioError
        The file cannot be read, or a key is missing or of the wrong kind (the message names
        the file, the key and what was expected).
    """
    file = Path(path) if path is not None else package_dir() / TASKS_FILE
    src = str(file)
    try:
        raw = tomllib.loads(file.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{src}: cannot read the league's tasks: {exc}") from None
    shared = _table(raw, "scenario", src)
    tables = raw.get("task")
    if not isinstance(tables, Mapping) or not tables:
        raise _fail(src, "task", "at least one [task.NAME] table")
    tasks = {name: _task(name, body, shared, src) for name, body in tables.items()}
    tuning = _table(raw, "tuning", src)
    tuning_task = tuning.get("task")
    if tuning_task not in tasks:
        raise _fail(src, "tuning.task", f"one of the tasks ({', '.join(tasks)})")
    seed = tuning.get("seed", 0)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _fail(src, "tuning.seed", "an integer >= 0")
    weights = tuple(_weight(tuning, key, src) for key in ("alpha1", "alpha2"))
    if not any(weights):
        raise _fail(src, "tuning.alpha1", "a weight > 0 on the error or the torque")
    return TaskSet(tasks, str(tuning_task), seed, src, (weights[0], weights[1]))


def _weight(tuning: Mapping[str, Any], key: str, src: str) -> float:
    default = {"alpha1": 1.0, "alpha2": 0.0}[key]
    value = tuning.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int | float) or not value >= 0:
        raise _fail(src, f"tuning.{key}", "a number >= 0")
    return float(value)


def _task(name: str, body: Any, shared: Mapping[str, Any], src: str) -> LeagueTask:
    where = f"task.{name}"
    if not isinstance(body, Mapping):
        raise _fail(src, where, "a table")
    description = body.get("description")
    if not isinstance(description, str) or not description:
        raise _fail(src, f"{where}.description", "a non-empty string")
    generate = body.get("generate")
    if generate is not None and not (
        isinstance(generate, Mapping) and {"seed", "points", "period"} <= set(generate)
    ):
        raise _fail(src, f"{where}.generate", "a table with seed, points and period")
    unknown = sorted(set(body) - {"description", "set", "quick", "generate"})
    if unknown:
        raise _fail(src, f"{where}.{unknown[0]}", "one of description, set, quick, generate")
    settings = {**shared, **_table(body, "set", src, where)}
    quick = _table(body, "quick", src, where)
    return LeagueTask(name, description, settings, quick, dict(generate) if generate else None)


def _nested(keys: Mapping[str, Any]) -> dict[str, Any]:
    """Dotted keys -> nested tables."""
    out: dict[str, Any] = {}
    for dotted, value in keys.items():
        node = out
        *head, last = dotted.split(".")
        for part in head:
            node = node.setdefault(part, {})
        node[last] = copy.deepcopy(value)
    return out


def scenario_text(
    task: LeagueTask,
    controller: str,
    params: Mapping[str, Any],
    *,
    quick: bool,
    name: str,
    overrides: Mapping[str, Any] | None = None,
) -> str:
    """The scenario file (TOML text) of ``task`` run by ``controller`` with ``params``.

    Parameters
    ----------
    task : LeagueTask
        The task.
    controller : str
        A registered controller name.
    params : Mapping[str, Any]
        Its parameters (the rest keep their defaults).
    quick : bool
        With the task's ``--quick`` keys.
    name : str
        The scenario's ``name``.
    overrides : Mapping[str, Any] or None, optional
        Dotted keys set last (the tuning runs' seed).
    """
    data = _nested({**task.keys(quick), **(overrides or {})})
    head = {"name": name, "description": task.description}
    body = {**head, **data, "controller": {"name": controller, "params": dict(params)}}
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"veloce league task {task.name!r} (generated; do not edit)"))
    scalars_first = sorted(body.items(), key=lambda kv: isinstance(kv[1], dict))
    for key, value in scalars_first:  # a plain key after a table would belong to that table
        doc[key] = value
    return tomlkit.dumps(doc)
