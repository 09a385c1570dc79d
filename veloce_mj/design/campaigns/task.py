"""One campaign run in a worker: simulate its scenario, score it, return its CSV row.

The row holds ``run_id, index, variant, sample, seed``, the swept overrides, ``status,
message, J`` (eq 5.8, as in the tuning: :func:`veloce_mj.design.scoring.run_cost`), every
metric of :meth:`~veloce_mj.engine.simulation.SimulationResult.metrics` and ``wall_time_s``; the
simulation arrays stay in the worker. A diverged run keeps the metrics of its partial
record; a run that raised is recorded with status ``"error"`` and the message.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from veloce_mj.design.campaigns.spec import RunSpec
from veloce_mj.design.scenario_task import simulate_and_score
from veloce_mj.engine.scenario import Scenario
from veloce_mj.errors import VeloceError

#: Metrics of SimulationResult.metrics() that are not from metrics.tracking_metrics.
RUN_FACTS = ("saturation_time_s", "max_loop_gap_m", "duration_s", "stop_time_s")

#: One CSV row: column -> value (numbers, strings, or None for an empty cell).
Row = dict[str, Any]


def metric_columns() -> list[str]:
    """The metric columns of the CSV, in order (tracking metrics, then run facts)."""
    from veloce_mj.metrics import tracking_metrics

    z = np.zeros((2, 4))
    keys = list(tracking_metrics(np.array([0.0, 1.0]), z, z, z, z, z))
    return keys + list(RUN_FACTS)


@dataclass(frozen=True)
class Job:
    """What a worker needs for one run: its spec and its scenario (overrides applied)."""

    run: RunSpec
    scenario: Scenario


def execute(job: Job) -> Row:
    """Run one campaign run (in a worker) and return its CSV row as a dict.

    Never raises for a failing run (status ``"error"`` with the message), except
    KeyboardInterrupt.
    """
    run = job.run
    row: Row = {
        "run_id": run.run_id,
        "index": run.index,
        "variant": run.variant,
        "sample": run.sample,
        "seed": run.seed,
    }
    row.update(run.swept)
    start = time.perf_counter()
    try:
        scored = simulate_and_score(job.scenario)
        result = scored.result
        row["J"] = scored.cost
        if len(result.t) > 1:
            try:
                row.update(result.metrics(job.scenario["output"]["metrics_window"]))
            except VeloceError:  # a partial record may not reach the metrics window
                if result.status == "completed":
                    raise
                row.update(result.metrics(None))
        row["status"], row["message"] = result.status, result.message
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # one failing run must not stop the campaign: record it
        row["status"], row["message"] = "error", f"{type(exc).__name__}: {exc}"
    row["wall_time_s"] = time.perf_counter() - start
    return row
