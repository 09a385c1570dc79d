"""The speed goals of ``veloce bench`` (issue 30), checked against a suite's result.

Four goals, each a bound on a figure the suite measures (:mod:`veloce_mj.bench.runner`,
:mod:`veloce_mj.bench.process`):

* **cold start**: a cold ``veloce run`` (empty caches) minus a warm one, the median over the
  pair rounds, s, per law of the whole-process table: at most :data:`COLD_START_GOAL_S`;
* **warm over the numba floor**: a warm ``veloce run`` with its plots and MCAP over the numba
  floor process (the bare process that also imports numba and loads one cached function),
  round by round (the two are timed in the same round), median and range, per law: at most
  :data:`FLOOR_GOAL`;
* **per step**: the closed loop with its metrics and MCAP over bare ``mj_step``, the worst
  median of the rows on the multibody plant (every shipped controller, the guide's and the
  hardware preset's): at most :data:`STEP_GOAL`;
* **second run in one process**: the whole ``simulate()`` called again in the same process
  over the bare steps, the worst median of the same rows: at most :data:`SECOND_RUN_GOAL`.

A goal is met when its figure is at or below the bound and no measurement fault was flagged
for it; a figure a result does not hold (an older result, a suite without the
whole-process table) gives no row.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, TypedDict

import numpy as np

from veloce_mj.bench.stats import median_spread, spread_cell
from veloce_mj.outputs import markdown

#: Cold ``veloce run`` minus warm, s, per law.
COLD_START_GOAL_S = 2.5
#: Warm ``veloce run`` (plots and MCAP) over the numba floor process, per law.
FLOOR_GOAL = 1.3
#: Closed loop (metrics and MCAP included) over bare physics, per step, every controller.
STEP_GOAL = 1.25
#: A second ``simulate()`` in one process (and its metrics) over the bare steps.
SECOND_RUN_GOAL = 1.3


class GoalRow(TypedDict):
    """One checked goal: what it bounds (``goal``), the scenario whose figure it is, the
    figure (``value``, with its range ``value_min``/``value_max``; equal when it has
    none), its ``unit`` ("s" or "x": a ratio), the ``bound`` and whether it is ``met``."""

    goal: str
    scenario: str
    value: float
    value_min: float
    value_max: float
    unit: str
    bound: float
    met: bool


def warm_over_floor(row: Mapping[str, Any]) -> tuple[float, float, float] | None:
    """A whole-process row's warm run over its numba floor: (median, min, max).

    Parameters
    ----------
    row : mapping
        A :class:`~veloce_mj.bench.process.ProcessRow`.

    Returns
    -------
    tuple of float or None
        The round-by-round ratios' median and range; the ratio of the two medians (no
        range) for a result that kept only the floor's median; None without a floor.
    """
    floor = row.get("numba_floor")
    if not floor:
        return None
    warm = row["variants"]["warm"]
    floors = floor.get("floors_s")
    if floors and len(floors) == len(warm["runs_s"]):
        return median_spread(np.divide(warm["runs_s"], floors))
    ratio = warm["run_s"] / floor["floor_s"]
    return ratio, ratio, ratio


def _row(
    goal: str, scenario: str, figure: tuple[float, float, float], unit: str, bound: float
) -> GoalRow:
    value, lo, hi = (float(x) for x in figure)
    return {
        "goal": goal,
        "scenario": scenario,
        "value": value,
        "value_min": lo,
        "value_max": hi,
        "unit": unit,
        "bound": bound,
        "met": bool(value <= bound),
    }


def _worst(
    rows: Sequence[Mapping[str, Any]], key: str
) -> tuple[str, tuple[float, float, float]] | None:
    """The multibody row with the largest median ``key`` (name, (median, min, max)); None
    when no such row holds it. A row flagged as a measurement fault counts: its figure is
    too low, never the worst."""
    held = [r for r in rows if r.get("same_physics", True) and key in r]
    if not held:
        return None
    r = max(held, key=lambda r: r[key])
    return r["name"], (r[key], r.get(f"{key}_min", r[key]), r.get(f"{key}_max", r[key]))


def speed_goals(report: Mapping[str, Any]) -> list[GoalRow]:
    """Every goal of the module docstring that ``report`` holds the figure of.

    Parameters
    ----------
    report : mapping
        :func:`veloce_mj.bench.runner.run_suite`'s result (or one read back from JSON).

    Returns
    -------
    list of GoalRow
        Every law's cold start, every law's warm run over the floor (in the order of the
        whole-process table), then the worst per-step and second-run ratios.
    """
    out: list[GoalRow] = []
    proc = report.get("process_table", {})
    faults = set(report.get("measurement_faults", []))
    laws = proc.get("rows", [])
    for r in laws:
        name, cold = r["name"], r.get("cold_minus_warm_s")
        if cold is not None:
            goal = _row("cold start over a warm run", name, (cold,) * 3, "s", COLD_START_GOAL_S)
            goal["met"] &= not {f"{name} cold (process)", f"{name} warm (process)"} & faults
            out.append(goal)
    for r in laws:
        name, ratio = r["name"], warm_over_floor(r)
        if ratio is not None:
            goal = _row("warm run (plots, MCAP) / numba floor", name, ratio, "x", FLOOR_GOAL)
            goal["met"] &= f"{name} warm (process)" not in faults
            out.append(goal)
    rows = report.get("scenarios", [])
    for key, what, bound in (
        ("ratio", "per step, closed loop / bare physics (worst row)", STEP_GOAL),
        ("second_run_ratio", "second run in one process / bare steps (worst row)", SECOND_RUN_GOAL),
    ):
        worst = _worst(rows, key)
        if worst is not None:
            out.append(_row(what, worst[0], worst[1], "x", bound))
    return out


def goals_markdown_table(report: Mapping[str, Any]) -> str:
    """:func:`speed_goals` of ``report`` in Markdown: goal, scenario, figure (median
    [range]), bound and verdict per row ("" when the result holds none of the figures)."""
    rows = speed_goals(report)
    if not rows:
        return ""
    body = []
    for g in rows:
        digits = 2 if g["unit"] == "s" else 3
        if g["value_min"] == g["value_max"]:
            figure = f"{g['value']:.{digits}f}"
        else:
            figure = spread_cell(g["value"], g["value_min"], g["value_max"], digits)
        unit = " s" if g["unit"] == "s" else ""
        bound = f"<= {g['bound']:g}{unit}"
        body.append(
            [g["goal"], g["scenario"], figure + unit, bound, "met" if g["met"] else "missed"]
        )
    return "\n".join(markdown.table(["goal", "scenario", "measured", "bound", "verdict"], body))
