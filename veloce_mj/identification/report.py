"""The report of an identification: every parameter with its uncertainty and, for a
simulated log, its true value; the torque residuals; as JSON and as Markdown tables.

Residuals are RMSEs over the rows used (joints faster than the row threshold), in N m, on
the identification run and on a validation run. The noise floor of a run is the RMSE of the
plant's own true model (true base parameters and every friction kind the plant has) on the
same processed rows: what no identified model can beat on those signals (a simulated log's
plant is known). The *noise estimate* needs no plant: the residual's high-passed part over
the interior rows (:mod:`~veloce_mj.identification.adequacy`), with the residual's RMS over
the same rows; their ratio decides ``summary.model_adequate``, and ``summary.warnings`` says
what to try. Each parameter carries ``std`` (Gauss-Markov, white residual) and
``std_model_error`` (model error included).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from veloce_mj.dynamics.base import FloatArray

#: |true value| at or below this counts as zero (the MJCF's symmetric first moments and
#: products of inertia are 0 up to round-off, ~1e-16): no relative error is given.
TRUE_ZERO = 1e-12


def _num(v: float | None) -> float | None:
    """A JSON-safe float (None for NaN/inf/None)."""
    return float(v) if v is not None and math.isfinite(float(v)) else None


@dataclass
class ParameterRow:
    """One identified parameter (units: those of the parameter, see ``docs/identification.md``)."""

    name: str
    group: str  # "base" or a friction kind
    value: float
    std: float
    share: float
    well_excited: bool
    combination: str = ""
    true: float | None = None
    std_model_error: float | None = None
    std_jackknife: float | None = None

    @property
    def relative_std(self) -> float | None:
        return _num(self.std / abs(self.value)) if self.value else None

    @property
    def relative_std_model_error(self) -> float | None:
        if self.std_model_error is None or not self.value:
            return None
        return _num(self.std_model_error / abs(self.value))

    @property
    def relative_error(self) -> float | None:
        if self.true is None or abs(self.true) <= TRUE_ZERO:
            return None
        return abs(self.value - self.true) / abs(self.true)

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "group": self.group,
            "value": _num(self.value),
            "std": _num(self.std),
            "relative_std": self.relative_std,
            "share": _num(self.share),
            "well_excited": self.well_excited,
            "true": _num(self.true),
            "relative_error": _num(self.relative_error),
            "absolute_error": _num(abs(self.value - self.true)) if self.true is not None else None,
            "combination": self.combination,
            "std_model_error": _num(self.std_model_error),
            "relative_std_model_error": self.relative_std_model_error,
            "std_jackknife": _num(self.std_jackknife),
        }


@dataclass
class RunResidual:
    """Torque residual of one run: RMSE of the identified model and the noise floor, N m;
    the noise estimate and the residual's RMS over the interior rows, N m."""

    log: str
    rmse_nm: float
    noise_floor_nm: float | None = None
    rows: int = 0
    noise_estimate_nm: float | None = None
    rmse_interior_nm: float | None = None
    interior_rows: int = 0

    @property
    def ratio_to_noise_estimate(self) -> float | None:
        """rmse_interior / noise estimate."""
        if self.noise_estimate_nm is None or self.rmse_interior_nm is None:
            return None
        if not self.noise_estimate_nm > 0:
            return None
        return self.rmse_interior_nm / self.noise_estimate_nm

    @property
    def ratio(self) -> float | None:
        """rmse / noise floor."""
        if self.noise_floor_nm is None or not self.noise_floor_nm:
            return None
        return self.rmse_nm / self.noise_floor_nm

    def to_json(self) -> dict[str, Any]:
        return {
            "log": self.log,
            "rmse_nm": _num(self.rmse_nm),
            "noise_floor_nm": _num(self.noise_floor_nm),
            "ratio_to_noise_floor": _num(self.ratio),
            "rows": self.rows,
            "noise_estimate_nm": _num(self.noise_estimate_nm),
            "rmse_interior_nm": _num(self.rmse_interior_nm),
            "ratio_to_noise_estimate": _num(self.ratio_to_noise_estimate),
            "interior_rows": self.interior_rows,
        }


@dataclass
class IdentificationReport:
    """Everything ``veloce identify`` reports (:meth:`to_json`, :meth:`markdown`)."""

    model: str
    model_sha256: str
    n_standard: int
    n_base: int
    friction: tuple[str, ...]
    filter: str
    tolerances: dict[str, float]
    condition_number: float
    samples: int
    rows: int
    duration_s: float
    weighted: bool
    parameters: list[ParameterRow]
    identification: RunResidual
    validation: RunResidual | None = None
    plant: str | None = None
    timing_s: dict[str, float] = field(default_factory=dict)
    parameters_file: str = ""
    model_adequate: bool | None = None
    warnings: list[str] = field(default_factory=list)
    adequacy: dict[str, Any] | None = None

    def well_excited_errors(self) -> FloatArray:
        """Relative errors of the well-excited parameters with a non-zero true value."""
        errs = [
            p.relative_error
            for p in self.parameters
            if p.well_excited and p.relative_error is not None
        ]
        return np.array(errs, dtype=float)

    def summary(self) -> dict[str, Any]:
        """The headline numbers."""
        errs = self.well_excited_errors()
        fric = [p for p in self.parameters if p.group in ("viscous", "coulomb", "passive")]
        ferr = [p.relative_error for p in fric if p.relative_error is not None]
        return {
            "base_parameters": self.n_base,
            "well_excited": sum(p.well_excited for p in self.parameters if p.group == "base"),
            "not_well_excited": [
                p.name for p in self.parameters if p.group == "base" and not p.well_excited
            ],
            "max_relative_error_well_excited": _num(float(errs.max())) if errs.size else None,
            "max_relative_error_friction": _num(max(ferr)) if ferr else None,
            "condition_number": _num(self.condition_number),
            "rmse_identification_nm": _num(self.identification.rmse_nm),
            "rmse_validation_nm": _num(self.validation.rmse_nm) if self.validation else None,
            "model_adequate": self.model_adequate,
            "warnings": list(self.warnings),
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "model": self.model,
            "model_sha256": self.model_sha256,
            "plant": self.plant,
            "standard_parameters": self.n_standard,
            "base_parameters": self.n_base,
            "friction": list(self.friction),
            "filter": self.filter,
            "tolerances": self.tolerances,
            "weighted_least_squares": self.weighted,
            "samples": self.samples,
            "rows": self.rows,
            "duration_s": _num(self.duration_s),
            "summary": self.summary(),
            "identification_run": self.identification.to_json(),
            "validation_run": self.validation.to_json() if self.validation else None,
            "adequacy": self.adequacy,
            "parameters": [p.to_json() for p in self.parameters],
            "timing_s": {k: _num(v) for k, v in self.timing_s.items()},
            "parameters_file": self.parameters_file,
        }

    def markdown(self) -> str:
        """Markdown: the summary, the residuals and the parameter table."""

        def f(v: float | None, fmt: str = ".4g") -> str:
            return "" if v is None else format(v, fmt)

        s = self.summary()
        lines = [
            "# Identification",
            "",
            f"Model {self.model} ({self.n_standard} standard, {self.n_base} base parameters); "
            f"friction: {', '.join(self.friction) or 'none'}; "
            f"{'weighted' if self.weighted else 'ordinary'} least squares on {self.rows} "
            f"equations ({self.samples} samples, {self.duration_s:.3g} s).",
            "",
            f"Filter: {self.filter}.",
            "",
            "Tolerances: "
            + ", ".join(f"{k} {v:g}" for k, v in self.tolerances.items())
            + f". Condition number (normalized columns): {self.condition_number:.4g}.",
            "",
            "| run | log | torque RMSE, N m | noise floor, N m | ratio | interior RMSE, N m "
            "| noise estimate, N m | ratio |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        for label, run in (
            ("identification", self.identification),
            ("validation", self.validation),
        ):
            if run is not None:
                lines.append(
                    f"| {label} | {run.log} | {f(run.rmse_nm)} | {f(run.noise_floor_nm)} | "
                    f"{f(run.ratio, '.3g')} | {f(run.rmse_interior_nm)} | "
                    f"{f(run.noise_estimate_nm)} | {f(run.ratio_to_noise_estimate, '.3g')} |"
                )
        if self.model_adequate is not None:
            verdict = "adequate" if self.model_adequate else "**not adequate**"
            lines += ["", f"Model {verdict}: residual against the noise estimate, the rule of "
                      "docs/identification.md."]  # fmt: skip
            lines += [f"- warning: {w}" for w in self.warnings]
        lines += [
            "",
            f"Well excited (share of the torque >= 0.5 %): {s['well_excited']} of {self.n_base} "
            f"base parameters; largest relative error among them: "
            f"{f(s['max_relative_error_well_excited'], '.3g') or 'n/a (no true values)'}; "
            f"friction: {f(s['max_relative_error_friction'], '.3g') or 'n/a'}.",
            "",
            "| parameter | value | std | std (model error) | share | true | rel. error "
            "| combination |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        # well-excited base parameters by share, then friction, then the rest
        order = sorted(
            self.parameters,
            key=lambda p: (p.group != "base" and 1 or (0 if p.well_excited else 2), -p.share),
        )
        for p in order:
            mark = "" if p.well_excited else " (not well excited)"
            lines.append(
                f"| {p.name}{mark} | {p.value:.6g} | {p.std:.2g} | "
                f"{f(p.std_model_error, '.2g')} | {p.share:.2g} | "
                f"{f(p.true, '.6g')} | {f(p.relative_error, '.2g')} | {p.combination} |"
            )
        return "\n".join(lines) + "\n"
