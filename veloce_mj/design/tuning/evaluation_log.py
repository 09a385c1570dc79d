"""``evaluations.csv`` of a gain search: one row per cost evaluation, appended per iteration.

Columns: ``iteration`` (1-based), ``particle`` (index in the batch), one column per tuned
parameter (its value, in the parameter's units), ``J``. Floats are written by their shortest
round-trip repr, so the file reads back exactly. On resume the rows past the checkpoint
(an iteration interrupted after its runs but before its checkpoint) are dropped first
(:func:`truncate_evaluations`): that iteration is evaluated again.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from veloce_mj.design.tuning.pso import EvaluateBatch

FloatArray = npt.NDArray[np.float64]


class EvaluationLog:
    """An ``evaluate_batch`` that appends each evaluation to a CSV, then returns the costs.

    Parameters
    ----------
    inner : EvaluateBatch
        The evaluator, ``positions (n, dim) -> costs (n,)``.
    path : Path
        The CSV file (the header is written when it is missing or empty).
    names : Sequence[str]
        The tuned parameters, one per column of the positions.
    start_iteration : int
        Iterations already logged (the next batch is iteration ``start_iteration + 1``).
    values : callable or None, optional
        ``position (dim,) -> {name: value}``: the parameter values of a search position
        (a log-scale search moves on log10 of a value); None: the position is the values.
    """

    def __init__(
        self,
        inner: EvaluateBatch,
        path: Path,
        names: Sequence[str],
        start_iteration: int,
        values: Callable[[FloatArray], Mapping[str, float]] | None = None,
    ):
        self.inner, self.path, self.names = inner, path, list(names)
        self.values = values
        self.iteration = start_iteration
        if not path.exists() or path.stat().st_size == 0:
            with path.open("w", newline="") as f:
                csv.writer(f).writerow(["iteration", "particle", *self.names, "J"])

    def __call__(self, positions: FloatArray) -> FloatArray:
        costs = np.asarray(self.inner(positions), dtype=float)
        self.iteration += 1
        with self.path.open("a", newline="") as f:
            w = csv.writer(f)
            for i, (x, c) in enumerate(zip(positions, costs, strict=True)):
                row = x if self.values is None else list(self.values(x).values())
                w.writerow([self.iteration, i, *[repr(float(v)) for v in row], repr(float(c))])
        return costs


def truncate_evaluations(path: Path, iterations: int) -> None:
    """Drop logged evaluations past iteration ``iterations`` (the checkpoint's count)."""
    if not path.exists():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    keep = rows[:1] + [r for r in rows[1:] if r and r[0].isdigit() and int(r[0]) <= iterations]
    if len(keep) != len(rows):
        with path.open("w", newline="") as f:
            csv.writer(f).writerows(keep)


def read_evaluations(path: Path) -> list[tuple[int, float]]:
    """(iteration, J) of every logged evaluation (rows that do not parse are skipped)."""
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
