"""From a run's log to an identified model: ``veloce identify`` without the command line.

:func:`identify_log` reads the log (:mod:`~veloce_mj.identification.log_input`), processes
the signals, identifies (:class:`~veloce_mj.identification.identify.Identifier`), evaluates
the torque residual on the run and on an optional validation run, compares with the plant's
true values when the log came from a simulation (:mod:`~veloce_mj.identification.truth`),
and returns the report with the parameters to write.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

from veloce_mj.dynamics import friction
from veloce_mj.dynamics.base import FloatArray
from veloce_mj.dynamics.identified_parameters import IdentifiedParameters, file_sha256
from veloce_mj.identification import adequacy as model_adequacy
from veloce_mj.identification import base_parameters, least_squares
from veloce_mj.identification import filtering as signals
from veloce_mj.identification.identify import (
    Identification,
    IdentificationOptions,
    Identifier,
    Observation,
    rmse,
    true_prediction,
)
from veloce_mj.identification.log_input import LoggedRun, read_run
from veloce_mj.identification.report import IdentificationReport, ParameterRow, RunResidual
from veloce_mj.identification.truth import PlantTruth, plant_truth


@dataclass(frozen=True)
class LogIdentification:
    """The outcome of :func:`identify_log`: the report, the parameters to write, the fit."""

    report: IdentificationReport
    parameters: IdentifiedParameters
    identification: Identification


def _observe(
    identifier: Identifier, run: LoggedRun, options: IdentificationOptions
) -> tuple[Observation, int, float]:
    """(equations, samples, the processed samples' rate in Hz)."""
    sig = signals.process(run.t, run.q, run.torque, options.signals)
    obs = identifier.observe_signals(sig, options.friction, options.min_speed)
    return obs, len(sig.t), sig.fs / sig.stride


def _floats(values: FloatArray) -> list[float | None]:
    """JSON-safe floats (None for NaN)."""
    return [float(v) if math.isfinite(float(v)) else None for v in values]


def _truth(identifier: Identifier, run: LoggedRun) -> PlantTruth | None:
    if run.scenario is None:
        return None
    return plant_truth(identifier.regressor, run.scenario, run.payload)


def _residual(
    identifier: Identifier,
    ident: Identification,
    obs: Observation,
    run: LoggedRun,
    noise: model_adequacy.NoiseEstimate,
) -> RunResidual:
    res = obs.b - identifier.predict(ident, obs)
    truth = _truth(identifier, run)
    floor = None
    if truth is not None and truth.standard is not None:
        floor = rmse(obs.b - true_prediction(obs, truth.standard, truth.friction))
    return RunResidual(
        str(run.path),
        rmse(res),
        floor,
        len(obs.b),
        noise_estimate_nm=noise.noise_nm,
        rmse_interior_nm=noise.rmse_nm,
        interior_rows=noise.rows,
    )


def _rows(
    identifier: Identifier,
    ident: Identification,
    truth: PlantTruth | None,
    adequacy: model_adequacy.Adequacy,
) -> list[ParameterRow]:
    base = identifier.base
    names = identifier.regressor.names
    true_base: FloatArray | None = None
    if truth is not None and truth.standard is not None:
        true_base = base.base_values(truth.standard)
    true_fric = truth.friction_values(ident.kinds) if truth is not None else None
    rows = []
    groups = ["base"] * base.rank + [
        kind for kind in ident.kinds for _ in range(friction.WIDTH[kind])
    ]
    for i, name in enumerate(ident.names):
        true = None
        if i < base.rank and true_base is not None:
            true = float(true_base[i])
        elif i >= base.rank and true_fric is not None:
            true = float(true_fric[i - base.rank])
        rows.append(
            ParameterRow(
                name=name,
                group=groups[i],
                value=float(ident.fit.values[i]),
                std=float(ident.fit.std[i]),
                share=float(ident.share[i]),
                well_excited=bool(ident.well_excited[i]),
                combination=base.combination(i, names) if i < base.rank else "",
                true=true,
                std_model_error=float(adequacy.std_model_error[i]),
                std_jackknife=float(adequacy.std_jackknife[i]),
            )
        )
    return rows


def identify_log(
    log: str | Path,
    options: IdentificationOptions | None = None,
    model_path: str | Path | None = None,
    validation: str | Path | None = None,
    identifier: Identifier | None = None,
) -> LogIdentification:
    """Identify the robot's base parameters (and friction) from a run's log.

    Parameters
    ----------
    log : str or Path
        The identification run's MCAP.
    options : IdentificationOptions or None, optional
        Friction kinds, filter, weighting, row threshold.
    model_path : str or Path or None, optional
        The MJCF (default: the shipped model).
    validation : str or Path or None, optional
        Another run's MCAP, for the validation residual.
    identifier : Identifier or None, optional
        A prepared :class:`Identifier` of the model (reused).

    Raises
    ------
    LogError
        Unreadable log or missing channels.
    ParameterError
        Too short, not uniformly sampled, not identifiable (named), or a changing payload.
    """
    opts = options or IdentificationOptions()
    clock = {"start": time.perf_counter()}
    run = read_run(log, opts.positions)
    clock["read"] = time.perf_counter()
    ident_obj = identifier or Identifier(model_path)
    clock["model"] = time.perf_counter()
    obs, samples, fs = _observe(ident_obj, run, opts)
    clock["regressor"] = time.perf_counter()
    ident = ident_obj.fit(obs, opts, samples)
    clock["fit"] = time.perf_counter()
    vrun, vdata = None, None
    if validation is not None:
        vrun = read_run(validation, opts.positions)
        vobs, _, vfs = _observe(ident_obj, vrun, opts)
        vdata = (vobs, vfs, str(vrun.path))
    clock["validation"] = time.perf_counter()
    adequacy = model_adequacy.assess(ident_obj, ident, obs, opts, fs, vdata)
    clock["adequacy"] = time.perf_counter()
    own = _residual(ident_obj, ident, obs, run, adequacy.noise)
    val = None
    if vrun is not None and vdata is not None and adequacy.validation is not None:
        val = _residual(ident_obj, ident, vdata[0], vrun, adequacy.validation)
    truth = _truth(ident_obj, run)
    path = ident_obj.model_path
    sha = file_sha256(path)
    report = IdentificationReport(
        model=str(path),
        model_sha256=sha,
        n_standard=ident_obj.regressor.n_parameters,
        n_base=ident_obj.base.rank,
        friction=opts.friction,
        filter=opts.signals.describe(),
        tolerances={
            "zero_column": base_parameters.ZERO_TOLERANCE,
            "rank": base_parameters.RANK_TOLERANCE,
            "excitation": opts.excitation_tolerance,
            "min_speed_rad_s": opts.min_speed,
        },
        condition_number=ident.fit.condition,
        samples=samples,
        rows=ident.fit.rows,
        duration_s=run.duration,
        weighted=opts.weighted,
        parameters=_rows(ident_obj, ident, truth, adequacy),
        identification=own,
        validation=val,
        plant=truth.plant_model if truth is not None else None,
        model_adequate=adequacy.adequate,
        warnings=list(adequacy.warnings),
        adequacy=adequacy.to_json(),
    )
    steps = list(clock.items())
    report.timing_s = {k: t - steps[i][1] for i, (k, t) in enumerate(steps[1:])}
    report.timing_s["total"] = steps[-1][1] - steps[0][1]
    parameters = IdentifiedParameters(
        columns=ident_obj.base.columns.copy(),
        names=ident_obj.base.names,
        values=ident.base_values.copy(),
        std=ident.fit.std[: ident.n_base].copy(),
        friction_names=friction.names(ident.kinds),
        friction_values=ident.friction_values.copy(),
        friction_std=ident.fit.std[ident.n_base :].copy(),
        n_standard=ident_obj.regressor.n_parameters,
        model_sha256=sha,
        model_file=path.name,
        identification={
            "log": str(run.path),
            "filter": report.filter,
            "weighted_least_squares": opts.weighted,
            "min_speed_rad_s": opts.min_speed,
            "rmse_nm": own.rmse_nm,
            "condition_number": ident.fit.condition,
            "excitation_tolerance": least_squares.EXCITATION_TOLERANCE,
            "model_adequate": adequacy.adequate,
            "warnings": list(adequacy.warnings),
            "std_model_error": {
                "base": _floats(adequacy.std_model_error[: ident.n_base]),
                "friction": _floats(adequacy.std_model_error[ident.n_base :]),
            },
        },
    )
    return LogIdentification(report, parameters, ident)
