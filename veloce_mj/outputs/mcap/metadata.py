"""The metadata records of a run log: scenario, parameters, run facts, result, metrics.

:func:`metadata_records` builds the string maps written before the messages (MCAP metadata
records are ``str -> str``: every value that is not text is JSON-encoded, NaN and
infinities as ``null``); :mod:`veloce_mj.outputs.mcap.reader` reads them back and
:func:`~veloce_mj.outputs.mcap.reader.result_from_log` rebuilds the result from them.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from veloce_mj.outputs.mcap.channels import SCHEMAS, as_2d
from veloce_mj.outputs.mcap.timeline import EPOCH_NS, record_period
from veloce_mj.outputs.mcap.versions import versions
from veloce_mj.robot import names

if TYPE_CHECKING:
    from veloce_mj.engine.scenario import Scenario
    from veloce_mj.engine.simulation import SimulationResult


def _jsonable(v: Any) -> Any:
    """``v`` with numpy values, tuples and paths turned into JSON types (NaN, inf: None)."""
    if isinstance(v, dict):
        return {str(k): _jsonable(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return _jsonable(v.tolist())
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, Path):
        return str(v)
    return v


def _flatten(data: Any, prefix: str = "") -> dict[str, str]:
    """Nested dicts as one map: dotted key (``plant.payload.mass``) -> JSON-encoded leaf."""
    out: dict[str, str] = {}
    if isinstance(data, dict):
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    out[prefix.rstrip(".")] = json.dumps(_jsonable(data))
    return out


def _metrics_of(result: SimulationResult) -> dict[str, Any]:
    """The run's final metrics over the scenario's ``output.metrics_window``, with its
    message and wall time; for an empty or degenerate result, the error and the status."""
    try:
        window = result.scenario["output"]["metrics_window"]
    except (KeyError, TypeError):
        window = None
    try:
        out = result.metrics(window)
    except Exception as exc:  # an empty or degenerate result has no metrics
        return {"error": f"{type(exc).__name__}: {exc}", "status": result.status}
    out["message"] = result.message
    out["wall_time_s"] = result.wall_time_s
    return out


def _result_fields(result: SimulationResult) -> dict[str, str]:
    """Every scalar field of the result (status, times, counts...), JSON-encoded by name, so a
    reader can rebuild the result; arrays travel on ``/record``."""
    out = {}
    if dataclasses.is_dataclass(result):
        for f in dataclasses.fields(result):
            v = getattr(result, f.name)
            if f.name in ("payload_events", "joint_names"):
                out[f.name] = json.dumps(_jsonable(list(v)))
            elif v is None or isinstance(v, bool | int | float | str | np.generic):
                out[f.name] = json.dumps(_jsonable(v))
    return out


def metadata_records(
    result: SimulationResult,
    n: int,
    log_every: int,
    block_rows: int,
    frames: Sequence[str],
    metrics: Mapping[str, Any] | None = None,
) -> dict[str, dict[str, str]]:
    """The metadata records written before the messages.

    Parameters
    ----------
    result : SimulationResult
        The run.
    n : int
        Rows written (the result's arrays may be longer for a truncated run).
    log_every : int
        Decimation of the per-row topics.
    block_rows : int
        Rows per ``/record`` block.
    frames : sequence of str
        Child frames of ``/tf``.
    metrics : mapping, optional
        The run's final metrics when the caller already has them (else computed here).

    Returns
    -------
    dict of str to dict of str to str
        Record name -> string map (``scenario``, ``parameters``, ``run``, ``result``,
        ``versions``, ``metrics``, ``log``).
    """
    widths = {k: as_2d(v).shape[1] for k, v in result.signals.items()}
    rp = record_period(result)
    final = _metrics_of(result) if metrics is None else metrics
    return {
        **scenario_records(result.scenario),
        "run": _run_record(result, n, rp, widths),
        "result": _result_fields(result),
        "versions": versions(),
        "metrics": {
            "json": json.dumps(_jsonable(final)),
            **{k: json.dumps(_jsonable(v)) for k, v in final.items()},
        },
        "log": {
            "epoch_ns": str(EPOCH_NS),
            "time": "log_time = epoch_ns + round(simulation time [s] * 1e9)",
            "log_every": str(log_every),
            "log_rate_hz": json.dumps(_jsonable(1.0 / (rp * log_every)) if rp > 0 else None),
            "record_block_rows": str(block_rows),
            "root_frame": names.BASE,
            "frames": json.dumps(list(frames)),
            "topics": json.dumps(SCHEMAS),
        },
    }


def scenario_records(scenario: Scenario) -> dict[str, dict[str, str]]:
    """The ``scenario`` (name, path, text, description, overrides) and ``parameters`` (the
    validated scenario as JSON, and each value by dotted key) records of a run's scenario."""
    sc = scenario
    data = _jsonable(dict(sc.data))
    return {
        "scenario": {
            "name": str(sc.data.get("name") or ""),
            "path": str(sc.path or ""),
            "text": sc.text or "",
            "description": str(sc.data.get("description", "")),
            "overrides": json.dumps(_jsonable(dict(sc.overrides))),
        },
        "parameters": {"scenario_json": json.dumps(data), **_flatten(data)},
    }


def start_record(
    scenario: Scenario,
    timestep: float,
    control_period: float,
    log_every: int,
    block_rows: int,
    flush_sim_s: float,
    flush_wall_s: float,
) -> dict[str, str]:
    """The ``log_start`` record of a log written as the run goes
    (:class:`~veloce_mj.outputs.mcap.stream.LogStream`), written before the first row.

    It holds what a reader needs to rebuild the run from a log cut short (the process was
    killed before the ``run``, ``result`` and ``metrics`` records were written at its end):
    the run's time steps, torque limit and joint names, as in the ``run`` record.

    Parameters
    ----------
    scenario : Scenario
        The run's scenario.
    timestep, control_period : float
        Physics time step and control period of the run, s.
    log_every, block_rows : int
        Decimation of the per-row topics; rows per ``/record`` block.
    flush_sim_s, flush_wall_s : float
        The log is flushed at least every ``flush_sim_s`` of simulated time and every
        ``flush_wall_s`` of wall-clock time, s.
    """
    record_every = int(scenario["simulation"]["record_every"])
    return {
        "format": "streamed",
        "flush_sim_s": json.dumps(_jsonable(flush_sim_s)),
        "flush_wall_s": json.dumps(_jsonable(flush_wall_s)),
        "seed": json.dumps(_jsonable(scenario.data.get("seed"))),
        "timestep_s": json.dumps(_jsonable(timestep)),
        "control_period_s": json.dumps(_jsonable(control_period)),
        "record_period_s": json.dumps(_jsonable(control_period * record_every)),
        "torque_limit_nm": json.dumps(_jsonable(scenario["plant"]["torque_limit"])),
        "joint_names": json.dumps(list(names.ACTUATED_JOINTS)),
        "log_every": str(log_every),
        "record_block_rows": str(block_rows),
        "started_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }


def _run_record(
    result: SimulationResult, n: int, rp: float, widths: Mapping[str, int]
) -> dict[str, str]:
    """The ``run`` record: status and facts of the run, ``rp`` its record period (s)."""
    sc = result.scenario
    return {
        "status": result.status,
        "message": result.message,
        "interrupted": json.dumps(result.status == "interrupted"),
        "stop_time_s": json.dumps(_jsonable(result.stop_time)),
        "seed": json.dumps(_jsonable(sc.data.get("seed"))),
        "wall_time_s": json.dumps(_jsonable(result.wall_time_s)),
        "physics_steps": json.dumps(int(result.physics_steps)),
        "timestep_s": json.dumps(_jsonable(result.timestep)),
        "control_period_s": json.dumps(_jsonable(result.control_period)),
        "record_period_s": json.dumps(_jsonable(rp)),
        "torque_limit_nm": json.dumps(_jsonable(result.torque_limit)),
        "joint_names": json.dumps(list(result.joint_names)),
        "payload_events": json.dumps(_jsonable([list(e) for e in result.payload_events])),
        "signals": json.dumps(dict(widths)),
        "rows": json.dumps(n),
        "written_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
