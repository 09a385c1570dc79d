"""The league's statistics and ranking: per-task intervals, one score, ties within a margin.

Per entry and task, over the evaluation seeds that completed (:data:`METRICS`, each with its
mean and 95 % studentized interval, :func:`veloce_mj.report.statistics.mean_interval`):
RMSE of the Cartesian error (mm), its peak (mm), the control effort IAU = int |Gamma| dt
(N m s) and the time the torque command spent at its limit (s). A task on which any seed
diverged (or failed) is listed in the entry's ``diverged``.

**Score.** Per seed s, the geometric mean over the tasks of RMSE_c::

    score_s = exp( mean_tasks log RMSE_c(task, s) )      (mm)

so that every task weighs the same whatever its scale (a 2x better figure on the easy task
counts as much as a 2x better one on the hard task), and the seeds pair across entries
(seed s is the same draw of the plant for every entry).

**Ranking.** Entries that diverged on no task come first, by mean score. Walking down that
order, an entry ties with the leader of the current group unless it is worse beyond the
margin: the paired ratio of its scores to the leader's, with its interval
(:func:`~veloce_mj.report.statistics.ratio_interval`), has ``lo > 1 + margin`` (the report's
margin, :data:`~veloce_mj.report.statistics.MARGIN`); tied entries share the rank (1, 2, 2,
4). Entries that diverged follow, by the number of tasks they diverged on, then by the
geometric mean of their completed tasks' RMSE_c, each its own rank.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from veloce_mj.report.statistics import MARGIN, mean_interval, ratio_interval

#: league.json metric name -> key of a run's result (``veloce_mj.report.runner``).
METRICS = {
    "rmse_cartesian_mm": "rmse_c",
    "max_error_cartesian_mm": "max_err_c",
    "iau_nm_s": "iue",
    "saturation_time_s": "saturation_time_s",
}
#: The metric the score is made of.
SCORE_METRIC = "rmse_cartesian_mm"


@dataclass
class Standing:
    """One entry's results, and its place once ranked.

    Attributes
    ----------
    entry : str
        The entry's name.
    tasks : dict
        Task -> metric -> ``{"mean", "lo", "hi", "n"}`` over the completed seeds.
    diverged : list of str
        Tasks on which a seed diverged or failed.
    scores : dict[int, float]
        Seed -> score (mm), for the seeds that completed every task.
    rank : int
        Its rank (0 until :func:`rank_entries`).
    tied_with : str or None
        The entry it ties with (the leader of its group), or None.
    """

    entry: str
    tasks: dict[str, dict[str, dict[str, float]]]
    diverged: list[str]
    scores: dict[int, float]
    rank: int = 0
    tied_with: str | None = None

    def score(self) -> dict[str, float] | None:
        """The score's mean and interval over the seeds (None: no seed completed all)."""
        iv = mean_interval(list(self.scores.values()))
        return None if iv is None else {"mean": iv.mean, "lo": iv.lo, "hi": iv.hi, "n": iv.n}

    def mean_score(self) -> float:
        """Mean score (mm), or, for an entry that diverged, the geometric mean of its
        completed tasks' mean RMSE_c (inf when none)."""
        if not self.diverged and self.scores:
            return float(np.mean(list(self.scores.values())))
        means = [m[SCORE_METRIC]["mean"] for m in self.tasks.values() if SCORE_METRIC in m]
        return float(np.exp(np.mean(np.log(means)))) if means else math.inf


def standing(
    entry: str,
    runs: Mapping[str, Mapping[int, Mapping[str, Any]]],
) -> Standing:
    """An entry's per-task statistics and per-seed scores from its runs.

    Parameters
    ----------
    entry : str
        The entry's name.
    runs : Mapping
        Task -> seed -> a run's result (``status``, ``metrics``, ``saturation_time_s``).
    """
    tasks: dict[str, dict[str, dict[str, float]]] = {}
    diverged: list[str] = []
    per_seed: dict[int, list[float]] = {}
    for task, by_seed in runs.items():
        done = {s: r for s, r in by_seed.items() if r.get("status") == "completed"}
        if len(done) < len(by_seed):
            diverged.append(task)
        tasks[task] = _task_statistics(done.values())
        for s, r in done.items():
            per_seed.setdefault(s, []).append(_value(r, METRICS[SCORE_METRIC]))
    n_tasks = len(runs)
    scores = {
        s: float(np.exp(np.mean(np.log(v))))
        for s, v in sorted(per_seed.items())
        if len(v) == n_tasks and all(x > 0 for x in v)
    }
    return Standing(entry, tasks, diverged, scores)


def _value(result: Mapping[str, Any], key: str) -> float:
    if key in result.get("metrics", {}):
        return float(result["metrics"][key])
    return float(result[key])


def _task_statistics(results: Any) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    rows = list(results)
    for name, key in METRICS.items():
        iv = mean_interval([_value(r, key) for r in rows])
        if iv is not None:
            out[name] = {"mean": iv.mean, "lo": iv.lo, "hi": iv.hi, "n": iv.n}
    return out


def rank_entries(standings: Sequence[Standing], margin: float = MARGIN) -> list[Standing]:
    """Rank the standings in place and return them in rank order (module docstring)."""
    clean = sorted((s for s in standings if not s.diverged), key=Standing.mean_score)
    failed = sorted(
        (s for s in standings if s.diverged), key=lambda s: (len(s.diverged), s.mean_score())
    )
    leader: Standing | None = None
    for position, s in enumerate(clean, start=1):
        if leader is not None and not _worse(s, leader, margin):
            s.rank, s.tied_with = leader.rank, leader.entry
            continue
        s.rank, s.tied_with, leader = position, None, s
    for position, s in enumerate(failed, start=len(clean) + 1):
        s.rank, s.tied_with = position, None
    return [*clean, *failed]


def _worse(s: Standing, leader: Standing, margin: float) -> bool:
    """Whether ``s`` scores worse than ``leader`` beyond the margin, on their common seeds."""
    seeds = sorted(set(s.scores) & set(leader.scores))
    ratio = ratio_interval([s.scores[k] for k in seeds], [leader.scores[k] for k in seeds])
    return ratio is None or ratio.lo > 1.0 + margin
